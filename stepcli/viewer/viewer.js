// The stepcli viewer: plays the clips embedded in this page (stepcli/view.py writes it).
//
// Everything is in the view frame of stepcli/scene.py: metres, Y up, the floor at y = 0.
// The timeline counts the first clip's frames (from 0, as in the reports); every other
// clip shows its frame nearest below the same time. URL fragment #frame=N opens paused at N.
// window.stepcliViewer is a small hook for tests (and the curious): frame, projections, readiness.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const DATA = JSON.parse(document.getElementById('stepcli-data').textContent);
const hook = { ready: false, failed: null };
window.stepcliViewer = hook;

const BONE_RADIUS = 0.022;   // m
const HEAD_RADIUS = 0.09;    // m, the ball drawn for the head
const LIFT = 0.003;          // m above the floor, so floor drawings do not flicker with the grid
const SPEEDS = [0.25, 0.5, 1, 1.5, 2];
const $ = (id) => document.getElementById(id);

function floats(packed) {
  // A float32 array packed by stepcli/view.py: {"shape": [...], "b64": little-endian bytes}.
  if (packed === null) return null;
  const text = atob(packed.b64);
  const bytes = new Uint8Array(text.length);
  for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
  const view = new DataView(bytes.buffer);
  const out = new Float32Array(bytes.length / 4);
  for (let i = 0; i < out.length; i++) out[i] = view.getFloat32(4 * i, true);
  return out;
}

function vec(array, index) {
  return new THREE.Vector3(array[3 * index], array[3 * index + 1], array[3 * index + 2]);
}

// ---- the timeline -------------------------------------------------------------------------

const clipsData = DATA.clips;
const dt = clipsData[0].frameTime;
const endTime = Math.max(...clipsData.map((c) => (c.frames - 1) * c.frameTime));
const lastFrame = Math.round(endTime / dt);
const state = { time: 0, frame: 0, playing: true, speed: 1, loop: true, layout: DATA.layout };
// Frame numbers shown (and in #frame=N) are the first clip's file's: a page of part of a clip
// (a --concat clip's transition) starts at its frame firstFrame; a clip the page's bound cut to
// every k-th frame has frameStep k.
const offset = clipsData[0].firstFrame;
const step = clipsData[0].frameStep;
const fileFrame = (clip, f) => clip.firstFrame + f * clip.frameStep;

function clipFrame(clip, time) {
  return Math.min(Math.max(Math.floor(time / clip.frameTime + 1e-3), 0), clip.frames - 1);
}

// ---- the 3-D scene ------------------------------------------------------------------------

function softwareWebGL() {
  // True where WebGL runs on the CPU (SwiftShader, llvmpipe: no GPU): antialiasing is
  // then left off, the largest part of a frame's cost there.
  const gl = document.createElement('canvas').getContext('webgl2');
  const info = gl && gl.getExtension('WEBGL_debug_renderer_info');
  const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : '';
  gl?.getExtension('WEBGL_lose_context')?.loseContext();
  return /swiftshader|llvmpipe|software/i.test(name);
}

let renderer;
const software = softwareWebGL();
try {
  renderer = new THREE.WebGLRenderer({ antialias: !software });
} catch (error) {
  fail(`This page needs WebGL, which this browser did not give (${error.message}).`);
  throw error;
}
renderer.setPixelRatio(window.devicePixelRatio);
$('view').appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(DATA.style.background);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(2, 5, 3);
scene.add(sun);

const camera = new THREE.PerspectiveCamera(40, 1, 0.02, 500);
const controls = new OrbitControls(camera, renderer.domElement);
controls.addEventListener('change', () => requestRender());

const clips = clipsData.map(buildClip);
const floor = new THREE.Group();
scene.add(floor);

function material(colour) {
  // Lambert shading: cheap enough for software WebGL (no GPU), which also runs the tests.
  return new THREE.MeshLambertMaterial({ color: colour });
}

function flat(colour, opacity) {
  return new THREE.MeshBasicMaterial({ color: colour, transparent: true, opacity, depthWrite: false,
                                       side: THREE.DoubleSide });
}

function onFloor(mesh, x, z, heading) {
  // A flat shape drawn in its own x-y plane laid on the floor at (x, z), its +x along heading.
  mesh.rotation.order = 'YXZ';
  mesh.rotation.x = -Math.PI / 2;
  mesh.rotation.y = heading ? Math.atan2(-heading[1], heading[0]) : 0;
  mesh.position.set(x, LIFT, z);
  return mesh;
}

function footprintShape(length, width) {
  const r = width / 2, half = length / 2 - r;
  const shape = new THREE.Shape();
  shape.absarc(half, 0, r, -Math.PI / 2, Math.PI / 2, false);
  shape.absarc(-half, 0, r, Math.PI / 2, 3 * Math.PI / 2, false);
  return new THREE.ShapeGeometry(shape, 8);
}

function path(points, colour, radius) {
  // A tube through view-frame points (Float32Array of xyz), or null for fewer than two.
  const list = [];
  for (let i = 0; i < points.length / 3; i++) list.push(vec(points, i));
  if (list.length < 2) return null;
  const curve = new THREE.CatmullRomCurve3(list);
  return new THREE.Mesh(new THREE.TubeGeometry(curve, Math.min(4 * list.length, 800), radius, 6),
                        material(colour));
}

function dots(points, colour, radius) {
  // One small sphere per frame: a dotted path (the desired ones).
  const count = points.length / 3;
  const mesh = new THREE.InstancedMesh(new THREE.SphereGeometry(radius, 8, 6), material(colour), count);
  const m = new THREE.Matrix4();
  for (let i = 0; i < count; i++) mesh.setMatrixAt(i, m.makeTranslation(vec(points, i)));
  return mesh;
}

function ring(colour, inner, outer, opacity = 0.9) {
  return new THREE.Mesh(new THREE.RingGeometry(inner, outer, 40), flat(colour, opacity));
}

function buildClip(data) {
  const group = new THREE.Group();
  scene.add(group);
  const points = floats(data.points);
  const count = data.points.shape[1];
  const skin = material(data.colour);
  const skeleton = new THREE.Group();
  group.add(skeleton);
  // Bones are cylinders with a ball at each joint (capsules); the head is one ball on its bone
  // to its End Site (or on the head joint when it has none).
  const unitCylinder = new THREE.CylinderGeometry(1, 1, 1, 12);
  const headBall = new THREE.SphereGeometry(HEAD_RADIUS, 20, 14);
  const headBones = data.bones.filter(([parent]) => parent === data.head);
  const bones = data.bones.map(([parent, child]) => {
    const head = parent === data.head && headBones.length === 1;
    const mesh = new THREE.Mesh(head ? headBall : unitCylinder, skin);
    mesh.userData = { parent, child, head };
    skeleton.add(mesh);
    return mesh;
  });
  const ball = new THREE.SphereGeometry(BONE_RADIUS, 12, 8);
  const joints = [...new Set(data.bones.flat())].map((j) => {
    const alone = j === data.head && headBones.length !== 1;
    const mesh = new THREE.Mesh(alone ? headBall : ball, skin);
    mesh.userData = { point: j };
    skeleton.add(mesh);
    return mesh;
  });

  const footprints = new THREE.Group();
  group.add(footprints);
  for (const fp of data.footprints) {
    const geometry = fp.heading ? footprintShape(fp.length, fp.width) : new THREE.CircleGeometry(fp.length / 2, 24);
    const mesh = onFloor(new THREE.Mesh(geometry, flat(data.colour, 0.25)), fp.centre[0], fp.centre[1], fp.heading);
    mesh.userData = fp;
    footprints.add(mesh);
  }

  // This clip's overlays in its own colours (clips overlaid in one world would mix up otherwise);
  // its rings a little wider than the clip's before, so rings in one place all show.
  const colours = data.overlays;
  const wider = 0.022 * clipsData.indexOf(data);
  const com = new THREE.Group();
  group.add(com);
  const comPoints = floats(data.com);
  const comDisc = onFloor(new THREE.Mesh(new THREE.CircleGeometry(0.035, 24), flat(colours.com, 0.95)), 0, 0);
  comDisc.position.y = 2 * LIFT;
  if (comPoints) com.add(comDisc);

  const report = new THREE.Group();
  group.add(report);
  const parts = data.report.map((part) => {
    const desiredCom = floats(part.desiredCom), achievedCom = floats(part.achievedCom);
    const desiredFoot = floats(part.desiredFoot), achievedFoot = floats(part.achievedFoot);
    const lift = (array) => { const out = array.slice(); for (let i = 1; i < out.length; i += 3) out[i] += LIFT; return out; };
    const add = (object) => { if (object) report.add(object); return object; };
    add(path(lift(achievedCom), colours.com, 0.006));
    if (desiredCom) add(dots(lift(desiredCom), colours.com, 0.009));
    add(path(achievedFoot, colours.foot, 0.006));
    if (desiredFoot) add(dots(desiredFoot, colours.foot, 0.009));
    const target = add(onFloor(ring(colours.foot, 0.055 + wider, 0.075 + wider), part.target[0], part.target[2]));
    for (const diagonal of [[1, 1], [1, -1]]) {
      add(onFloor(new THREE.Mesh(new THREE.PlaneGeometry(0.11, 0.012), flat(colours.foot, 0.9)),
                  part.target[0], part.target[2], diagonal));
    }
    add(onFloor(ring(colours.foot, 0.045 + wider, 0.055 + wider, 0.5), part.startFoot[0], part.startFoot[2]));
    const support = add(onFloor(ring(colours.support, 0.055 + wider, 0.075 + wider), part.support[0], part.support[2]));
    const desiredNow = add(onFloor(ring(colours.com, 0.04 + wider, 0.052 + wider, 1.0), 0, 0));
    desiredNow.position.y = 3 * LIFT;
    return { ...part, desiredCom, achievedCom, target, support, desiredNow, frames: achievedCom.length / 3 };
  });

  return { data, group, points, count, bones, joints, footprints, com, comPoints, comDisc, report, parts,
           skeleton };
}

function poseClip(clip, time) {
  const f = clipFrame(clip.data, time);
  const base = f * clip.count;
  const at = (j) => vec(clip.points, base + j);
  const up = new THREE.Vector3(0, 1, 0);
  for (const bone of clip.bones) {
    const a = at(bone.userData.parent), b = at(bone.userData.child);
    const along = b.clone().sub(a);
    const length = along.length();
    bone.position.copy(a).add(b).multiplyScalar(0.5);
    if (bone.userData.head) continue;
    bone.quaternion.setFromUnitVectors(up, along.divideScalar(length || 1));
    bone.scale.set(BONE_RADIUS, length, BONE_RADIUS);
  }
  for (const joint of clip.joints) joint.position.copy(at(joint.userData.point));
  for (const print of clip.footprints.children) {
    const on = print.userData.first <= f && f <= print.userData.last;
    print.material.opacity = on ? 0.8 : 0.22;
  }
  if (clip.comPoints) {
    const c = vec(clip.comPoints, f);
    clip.comDisc.position.set(c.x, 2 * LIFT, c.z);
  }
  for (const part of clip.parts) {
    const k = f - part.first;
    const inside = part.desiredCom !== null && k >= 0 && k < part.frames;
    part.desiredNow.visible = inside;
    if (inside) {
      const c = vec(part.desiredCom, k);
      part.desiredNow.position.set(c.x, 3 * LIFT, c.z);
    }
  }
  return f;
}

// ---- layout, floor and camera -----------------------------------------------------------------

function applyLayout() {
  clips.forEach((clip) => {
    const offset = state.layout === 'side' ? clip.data.sideOffset : [0, 0];
    clip.group.position.set(offset[0], 0, offset[1]);
  });
  buildFloor();
  resetCamera();
}

function bounds() {
  // The floor-plane box of every point of every clip over all frames, as laid out now.
  const box = new THREE.Box3();
  for (const clip of clips) {
    const p = clip.points, o = clip.group.position;
    for (let i = 0; i < p.length; i += 3) box.expandByPoint(new THREE.Vector3(p[i] + o.x, p[i + 1], p[i + 2] + o.z));
  }
  return box;
}

function buildFloor() {
  floor.clear();
  const box = bounds();
  const centre = box.getCenter(new THREE.Vector3());
  const size = Math.ceil(Math.max(box.max.x - box.min.x, box.max.z - box.min.z) + 4);
  const half = Math.ceil(size / 2);
  const x = Math.round(centre.x), z = Math.round(centre.z);
  const minor = new THREE.GridHelper(2 * half, 4 * half, DATA.style.gridMinor, DATA.style.gridMinor);
  const major = new THREE.GridHelper(2 * half, 2 * half, DATA.style.gridMajor, DATA.style.gridMajor);
  minor.position.set(x, 0, z);
  major.position.set(x, 0.0005, z);
  floor.add(minor, major);
}

function resetCamera() {
  const box = bounds();
  const centre = box.getCenter(new THREE.Vector3());
  const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1.1);
  const facing = clipsData.find((c) => c.facing !== null)?.facing ?? [0, 1];
  // From in front of the body and to its right (35 degrees), a little above.
  const angle = state.layout === 'side' ? 0 : -35 * Math.PI / 180;
  const fx = facing[0] * Math.cos(angle) - facing[1] * Math.sin(angle);
  const fz = facing[0] * Math.sin(angle) + facing[1] * Math.cos(angle);
  const distance = 0.8 * radius / Math.sin((camera.fov / 2) * Math.PI / 180);
  controls.target.set(centre.x, Math.min(centre.y, 1.0), centre.z);
  camera.position.set(centre.x + fx * distance, centre.y + 0.45 * distance, centre.z + fz * distance);
  camera.near = distance / 100;
  camera.far = distance * 20;
  camera.updateProjectionMatrix();
  controls.update();
  requestRender();
}

// ---- the controls -------------------------------------------------------------------------

const scrubber = $('scrubber');
scrubber.max = String(lastFrame);

function showFrame() {
  state.frame = Math.min(Math.floor(state.time / dt + 1e-3), lastFrame);
  clips.forEach((clip) => {
    const f = poseClip(clip, state.time);
    clip.counter.textContent = `frame ${fileFrame(clip.data, f)} / ${fileFrame(clip.data, clip.data.frames - 1)}`;
  });
  $('frame-counter').textContent = `frame ${state.frame * step + offset} / ${lastFrame * step + offset}`;
  $('time').textContent = `${state.time.toFixed(3)} s`;
  scrubber.value = String(state.frame);
  $('play').textContent = state.playing ? 'pause' : 'play';
  requestRender();
}

function setFrame(n) {
  state.playing = false;
  state.time = Math.min(Math.max(Math.round(n), 0), lastFrame) * dt;
  showFrame();
  rememberFrame();
}

function rememberFrame() {
  // The URL of a paused page names its frame, so a review comment can link to it.
  try {
    const layout = clips.length > 1 && state.layout !== DATA.layout ? `&layout=${state.layout}` : '';
    history.replaceState(null, '', `#frame=${state.frame * step + offset}${layout}`);
  } catch (error) { /* some browsers refuse history edits on file:// pages; the page works without */ }
}

function play() {
  if (state.frame >= lastFrame && !state.loop) state.time = 0;
  state.playing = true;
  showFrame();
}

function pause() {
  state.playing = false;
  showFrame();
  rememberFrame();
}

function advance(seconds) {
  // Looping shows the last frame for one frame time, then frame 0 again.
  state.time += seconds * state.speed;
  if (state.loop) {
    const period = endTime + dt;
    if (state.time >= period) state.time %= period;
  } else if (state.time > endTime) {
    state.time = endTime;
    state.playing = false;
    rememberFrame();
  }
  showFrame();
}

function fromHash() {
  // #frame=N opens paused at frame N; &layout=side or overlay sets the layout too.
  const layout = /(?:^#|&)layout=(overlay|side)\b/.exec(location.hash);
  if (layout && layout[1] !== state.layout && clips.length > 1) {
    state.layout = layout[1];
    $('layout').value = state.layout;
    applyLayout();
  }
  const match = /(?:^#|&)frame=(\d+)(?=&|$)/.exec(location.hash);  // a whole frame number only
  if (match) setFrame((Number(match[1]) - offset) / step);
}

function buildHud() {
  $('title').textContent = DATA.title;
  const list = $('clips');
  for (const clip of clips) {
    const item = document.createElement('li');
    const swatch = document.createElement('span');
    swatch.className = 'swatch';
    swatch.style.background = clip.data.colour;
    const name = document.createElement('b');
    name.textContent = clip.data.name;
    clip.counter = document.createElement('span');
    clip.counter.className = 'counter';
    const info = document.createElement('div');
    info.className = 'info';
    info.textContent = `${clip.data.frames} frames at ${(1 / clip.data.frameTime).toFixed(2).replace(/\.?0+$/, '')} fps; ` +
      `file units ${clip.data.units}; shown in metres` + (clip.data.note ? `; ${clip.data.note}` : '');
    item.append(swatch, name, ' ', clip.counter, info);
    list.appendChild(item);
  }
  const anyReport = clips.some((c) => c.parts.length > 0);
  $('legend-report').hidden = !anyReport;
  $('show-report').parentElement.hidden = !anyReport;
  // Which colours are whose: a row per clip, its report's kinds only where it has a report.
  for (const clip of clips) {
    const row = document.createElement('div');
    row.className = 'what legend-clip';
    const key = (colour, text, kind) => {
      const swatch = document.createElement('span');
      swatch.className = 'key';
      swatch.dataset.kind = kind;
      swatch.style.background = colour;
      row.append(swatch, text, ' ');
    };
    key(clip.data.colour, `${clip.data.name}:`, 'clip');
    if (clip.parts.length > 0) key(clip.data.overlays.foot, 'stepping foot', 'foot');
    key(clip.data.overlays.com, 'COM', 'com');
    if (clip.parts.length > 0) key(clip.data.overlays.support, 'support', 'support');
    $('legend-clips').appendChild(row);
  }
  for (const s of SPEEDS) {
    const option = document.createElement('option');
    option.value = String(s);
    option.textContent = `${s}x`;
    option.selected = s === 1;
    $('speed').appendChild(option);
  }
  $('layout').value = state.layout;
  $('layout').parentElement.hidden = clips.length < 2;
}

function wireControls() {
  $('play').addEventListener('click', () => (state.playing ? pause() : play()));
  $('step-back').addEventListener('click', () => setFrame(state.frame - 1));
  $('step-forward').addEventListener('click', () => setFrame(state.frame + 1));
  $('first').addEventListener('click', () => setFrame(0));
  $('last').addEventListener('click', () => setFrame(lastFrame));
  scrubber.addEventListener('input', () => setFrame(Number(scrubber.value)));
  $('speed').addEventListener('change', () => { state.speed = Number($('speed').value); });
  $('loop').addEventListener('change', () => { state.loop = $('loop').checked; });
  $('layout').addEventListener('change', () => { state.layout = $('layout').value; applyLayout(); showFrame(); });
  $('reset-camera').addEventListener('click', resetCamera);
  const toggle = (id, key) => $(id).addEventListener('change', () => {
    for (const clip of clips) clip[key].visible = $(id).checked;
    requestRender();
  });
  toggle('show-footprints', 'footprints');
  toggle('show-com', 'com');
  toggle('show-report', 'report');
  window.addEventListener('keydown', (event) => {
    if (event.target instanceof HTMLSelectElement || event.target instanceof HTMLInputElement && event.target.type !== 'range') return;
    const keys = { ' ': () => (state.playing ? pause() : play()), ArrowLeft: () => setFrame(state.frame - 1),
                   ArrowRight: () => setFrame(state.frame + 1), Home: () => setFrame(0), End: () => setFrame(lastFrame) };
    if (keys[event.key]) { keys[event.key](); event.preventDefault(); }
  });
  window.addEventListener('hashchange', fromHash);
  window.addEventListener('resize', resize);
}

// ---- drawing ------------------------------------------------------------------------------

let renderWanted = true;
let renders = 0;
let lastTick = null;

function requestRender() { renderWanted = true; }

function resize() {
  const box = $('view').getBoundingClientRect();
  renderer.setSize(box.width, box.height);
  camera.aspect = box.width / Math.max(box.height, 1);
  camera.updateProjectionMatrix();
  requestRender();
}

function tick(now) {
  if (state.playing && lastTick !== null) advance(Math.min((now - lastTick) / 1000, 0.25));
  lastTick = now;
  if (renderWanted) {
    renderer.render(scene, camera);
    renderWanted = false;
    renders += 1;
    hook.renderedFrame = state.frame;
  }
  requestAnimationFrame(tick);
}

function pixel(world) {
  // CSS pixel (viewport) where a world point is drawn now.
  scene.updateMatrixWorld();
  const ndc = world.clone().project(camera);
  const box = renderer.domElement.getBoundingClientRect();
  return { x: box.left + (ndc.x + 1) / 2 * box.width, y: box.top + (1 - ndc.y) / 2 * box.height,
           visible: Math.abs(ndc.x) <= 1 && Math.abs(ndc.y) <= 1 && ndc.z <= 1 };
}

function fail(message) {
  hook.failed = message;
  $('message').textContent = message;
  $('message').hidden = false;
  console.error(`stepcli viewer: ${message}`);
}

Object.assign(hook, {
  three: THREE.REVISION,
  softwareWebGL: software,
  frames: lastFrame + 1,
  frame: () => state.frame,
  firstFrame: offset,
  // The colours each clip's overlays are drawn in (from the materials): [{foot, com, support}].
  overlayColours: () => clips.map((clip) => {
    const part = clip.parts[0];
    return { com: `#${clip.comDisc.material.color.getHexString()}`,
             foot: part ? `#${part.target.material.color.getHexString()}` : null,
             support: part ? `#${part.support.material.color.getHexString()}` : null };
  }),
  time: () => state.time,
  playing: () => state.playing,
  speed: () => state.speed,
  layout: () => state.layout,
  renders: () => renders,
  setFrame, play, pause,
  clipFrames: () => clips.map((clip) => clipFrame(clip.data, state.time)),
  // Where clip c's point (its root by default) is drawn at the current frame.
  pointPixel: (c, point) => {
    const clip = clips[c];
    const f = clipFrame(clip.data, state.time);
    return pixel(vec(clip.points, f * clip.count + (point ?? clip.data.root)).add(clip.group.position));
  },
  // Where clip c's report part k puts the stepping foot's target; ring: a point on its ring instead.
  targetPixel: (c, k = 0, ring = false) => {
    const target = clips[c].parts[k].target;
    const at = target.getWorldPosition(new THREE.Vector3());
    if (ring) at.x += (target.geometry.parameters.innerRadius + target.geometry.parameters.outerRadius) / 2;
    return pixel(at);
  },
  reportObjects: () => clips.map((clip) => clip.report.children.length),
  footprints: () => clips.map((clip) => clip.footprints.children.length),
  // For tests: hide the skeletons, so the background behind them can be compared.
  setSkeletonsVisible: (visible) => { for (const clip of clips) clip.skeleton.visible = visible; requestRender(); },
  redraw: () => requestRender(),
});

try {
  buildHud();
  wireControls();
  resize();
  applyLayout();
  state.playing = DATA.autoplay;
  showFrame();
  fromHash();
  hook.ready = true;
  hook.readyMs = performance.now();
  requestAnimationFrame(tick);
} catch (error) {
  fail(`could not start: ${error.message}`);
  throw error;
}
