"""An FBX scene as a Motion: ufbx (through pufbx) evaluates, stepcli maps.

ufbx composes each node's full FBX transform (translation, rotation offset
and pivot, pre-rotation, Euler rotation in its RotationOrder, post-rotation,
scaling pivots) and bakes the first animation stack at the file's frame rate.
From the nodes' world transforms this module keeps the skeleton (the nodes
ufbx calls bones: LimbNode, Limb, Root) and expresses each joint relative to
its nearest skeleton ancestor, so whatever lies between (Blender's armature
node with its -90 degree X rotation and scale 100, a MotionBuilder reference
null) is folded into the roots, and pre/post-rotations into the local
rotations. World joint positions are therefore exactly ufbx's.

Conventions of the result: Y-up right-handed (a Z-up file is turned about X
at the roots); translations in the FBX file's own unit (its UnitScaleFactor
says how many centimetres that is, see :func:`settings`); frame time
1 / the file's frame rate (TimeMode, or CustomFrameRate in custom mode). The
Motion carries the declared unit and up axis (``declared_metres_per_unit``,
``declared_up`` = Y) for the skeleton search, which checks them against the legs.

pufbx does not expose GlobalSettings, so frame rate, unit and axes come from
:mod:`stepcli.io.fbx_tree`'s own parse of the file, as does the
``BVHChannels`` property that stepcli's writer leaves on each model.
"""

import math
import warnings

import numpy as np

from .. import limits
from ..body import quat
from ..body.motion import POSITION_CHANNELS, ROTATION_CHANNELS, Motion, Skeleton
from ..errors import StepcliError, quoted
from . import fbx_tree, inputs
from .fbx_writer import END_SUFFIX, TIME_MODES

EXTRA_HINT = "reading FBX needs the fbx extra: pip install 'stepcli[fbx]'"
# Time modes beyond the writer's: 7 = 30 drop-frame, 8 = 29.97 drop-frame, 12 = 1000.
_RATES = {mode: rate for rate, mode in TIME_MODES.items()} | {7: 30.0, 8: 30.0 / 1.001, 12: 1000.0}
DEFAULT_FPS = 30.0  # FBX's "default" time mode (0) means the application's; 30 is the SDK's
SCALE_TOLERANCE = 1e-4  # relative spread of a joint's world scale axes still taken as uniform
STILL_TOLERANCE = 1e-6  # translation change (relative to the skeleton's size) still taken as constant


def settings(tree: fbx_tree.Node) -> dict:
    """Frame rate, unit and axes from an FBX tree's GlobalSettings.

    Returns ``fps``, ``unit_scale`` (centimetres per file unit) and ``axes``,
    the (3, 3) matrix taking file coordinates to Y-up, front +Z, right-handed
    ones (rows: the file's coord, up and front axes).
    """
    p = fbx_tree.properties70(tree.find("GlobalSettings"))

    def value(name, default):
        v = p.get(name)
        v = v[0] if v else default
        try:
            finite = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
        except OverflowError:  # an integer of hundreds of digits
            finite = False
        if not finite:
            raise ValueError(f"GlobalSettings {name} is not a finite number but {_kind(v)}")
        return v

    mode = int(value("TimeMode", 0))
    custom = float(value("CustomFrameRate", -1.0))
    fps = _RATES.get(mode) or (custom if custom > 0 else DEFAULT_FPS)  # custom mode (14) is not in _RATES
    problem = limits.check_frame_time(1.0 / fps)
    if problem:
        raise ValueError(f"GlobalSettings frame rate {fps:g} per second (a frame time of {problem})")
    unit_scale = float(value("UnitScaleFactor", 1.0))
    if not unit_scale > 0:
        raise ValueError(f"GlobalSettings UnitScaleFactor is {unit_scale:g}, not positive")
    axes = np.zeros((3, 3))
    for row, (axis, sign, default) in enumerate((("CoordAxis", "CoordAxisSign", 0),
                                                 ("UpAxis", "UpAxisSign", 1),
                                                 ("FrontAxis", "FrontAxisSign", 2))):
        k = int(value(axis, default))
        if k not in (0, 1, 2):
            raise ValueError(f"GlobalSettings {axis} is {k}, not 0, 1 or 2")
        axes[row, k] = 1.0 if float(value(sign, 1)) >= 0 else -1.0
    return {"fps": float(fps), "unit_scale": unit_scale, "axes": axes}


def _kind(v) -> str:
    """What a property value is, for a message."""
    if isinstance(v, np.ndarray):
        return f"an array of {v.size}"
    if isinstance(v, (str, bytes)):
        return f"the text {quoted(v, 40)}"
    return quoted(repr(v), 40)


def read(path) -> Motion:
    """Read an FBX file's skeleton and first animation into a Motion (see the module docstring)."""
    data = inputs.read_bytes(path)
    try:
        tree = fbx_tree.parse(data)
        info = settings(tree)
    except (fbx_tree.FBXFormatError, ValueError) as e:
        raise StepcliError(f"{path}: not a readable FBX file ({e})") from None
    if np.linalg.det(info["axes"]) < 0:
        raise StepcliError(f"{path}: left-handed axis system (GlobalSettings) is not supported")
    scene = _load(path)
    nodes, parents = _scene_nodes(scene)
    local_static = _static_trs(nodes)
    local_anim = _baked_trs(scene, nodes, local_static, info["fps"], path)
    joints = [i for i, n in enumerate(nodes) if str(n.attrib_type).endswith("BONE")]
    if not joints:
        raise StepcliError(f"{path}: no skeleton (no LimbNode, Limb or Root nodes)")
    if len(joints) > limits.JOINTS.value():
        raise StepcliError(f"{path}: " + limits.JOINTS.exceeded(f"the skeleton has {len(joints):,} joints"))
    names = [nodes[i].name for i in joints]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise StepcliError(f"{path}: two skeleton nodes are both called {quoted(dup)}")
    joint_parents = _joint_parents(joints, parents)
    _, rest_t = _joint_locals(path, names, joints, joint_parents, parents, local_static, info["axes"])
    rot, trans = _joint_locals(path, names, joints, joint_parents, parents, local_anim, info["axes"])
    channels = _model_channels(tree)
    motion = _motion(names, joint_parents, [nodes[i] for i in joints], channels, rest_t[0], rot, trans,
                     1.0 / info["fps"])
    if all(n in channels for n in motion.skeleton.names):
        motion.euler_hint = _euler_hint(tree, motion)
    # What GlobalSettings say, for the skeleton search to check against the legs.
    motion.declared_metres_per_unit = info["unit_scale"] / 100.0
    motion.declared_up = 1
    _check_values(path, motion)
    return motion


def _check_values(path, motion) -> None:
    """StepcliError for positions beyond physical sense (as the BVH reader's, on file units)."""
    for name, values in (("offset", motion.skeleton.offsets), ("position", motion.translations)):
        bad = ~(np.abs(values) <= limits.MAX_VALUE)
        if bad.any():
            joint = motion.skeleton.names[np.argwhere(bad)[0][-2]]
            raise StepcliError(f"{path}: joint {quoted(joint)} has a {name} beyond +-1e9 "
                               "(no capture has positions that large: 1e9 mm is 1e6 m)")


def _load(path):
    try:
        import pufbx
    except ImportError:
        raise StepcliError(f"{path}: {EXTRA_HINT}") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pufbx warns about its own enum wrappers
            return pufbx.load_fbx(str(path))
    except Exception as e:  # pufbx raises several types for unreadable files
        raise StepcliError(f"{path}: ufbx cannot load it ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None


def _scene_nodes(scene):
    """Nodes below the scene root, depth first (parents first), and their parent indices (-1: scene root)."""
    nodes, parents = [], []
    stack = [(c, -1) for c in reversed(scene.root_node.children)]
    while stack:
        node, parent = stack.pop()
        nodes.append(node)
        parents.append(parent)
        me = len(nodes) - 1
        stack.extend((c, me) for c in reversed(node.children))
    return nodes, np.array(parents, dtype=int)


def _static_trs(nodes) -> tuple:
    """Rest-pose local (translations (1, N, 3), quaternions (1, N, 4), scales (1, N, 3))."""
    t = np.array([[*n.local_transform.translation] for n in nodes], dtype=float)
    q = np.array([[*n.local_transform.rotation] for n in nodes], dtype=float)
    s = np.array([[*n.local_transform.scale] for n in nodes], dtype=float)
    return t[None], quat.normalize(q)[None], s[None]


def _baked_trs(scene, nodes, static, fps, path) -> tuple:
    """Per-frame local TRS of every node, (F, N, ...), sampled at ``fps`` over the first stack's keys."""
    stacks = scene.anim_stacks
    if len(stacks) == 0:
        return static
    from pufbx.animation.bake_anim import bake_anim

    try:
        baked = bake_anim(scene, stacks[0].anim, resample_rate=fps)
    except Exception as e:
        raise StepcliError(f"{path}: ufbx cannot evaluate its animation ({e})") from None
    index = {n.typed_id: i for i, n in enumerate(nodes)}
    tracks = [(index[b.typed_id], b) for b in baked.modified_nodes if b.typed_id in index]
    times = [b.rotation_keys["time"] for _, b in tracks] + [b.translation_keys["time"] for _, b in tracks]
    times = [t for t in times if len(t)]
    if not times:
        return static
    start = min(t[0] for t in times)
    stop = max(t[-1] for t in times)
    if not np.isfinite([start, stop]).all():
        raise StepcliError(f"{path}: animation keys at non-finite times")
    num_frames = round((stop - start) * fps) + 1
    if num_frames > limits.FRAMES.value():
        raise StepcliError(f"{path}: " + limits.FRAMES.exceeded(
            f"the animation is {limits.number(num_frames)} frames at {fps:g} per second"))
    grid = start + np.arange(num_frames) / fps
    t, q, s = (np.repeat(a, num_frames, axis=0) for a in static)
    for i, b in tracks:
        t[:, i] = _sample(b.translation_keys, "xyz", grid, t[0, i])
        q[:, i] = quat.normalize(_sample(b.rotation_keys, "xyzw", grid, q[0, i]))
        s[:, i] = _sample(b.scale_keys, "xyz", grid, s[0, i])
    return t, q, s


def _sample(keys, fields, grid, default):
    """Baked keys at the frame times (exact where keys are on frames; channels ufbx kept constant have few)."""
    if len(keys) == 0:
        return np.broadcast_to(default, (len(grid), len(fields)))
    times = keys["time"]
    return np.stack([np.interp(grid, times, keys["value"][c]) for c in fields], axis=-1)


def _world(parents, local) -> np.ndarray:
    """World 4x4 matrices (F, N, 4, 4) from local TRS, parents first."""
    t, q, s = local
    m = np.zeros(t.shape[:2] + (4, 4))
    m[..., :3, :3] = quat.to_matrix(q) * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    world = np.empty_like(m)
    for i, p in enumerate(parents):
        world[:, i] = m[:, i] if p < 0 else world[:, p] @ m[:, i]
    return world


def _joint_parents(joints, parents) -> np.ndarray:
    """For each joint, the index (among joints) of its nearest joint ancestor, or -1."""
    position = {node: k for k, node in enumerate(joints)}
    out = []
    for node in joints:
        p = parents[node]
        while p >= 0 and p not in position:
            p = parents[p]
        out.append(position.get(p, -1))
    return np.array(out, dtype=int)


def _joint_locals(path, names, joints, joint_parents, parents, local, axes):
    """Joint rotations (F, J, 4) and translations (F, J, 3) relative to their joint parents, Y-up."""
    world = _world(parents, local)[:, joints]
    world[..., :3, :] = np.einsum("ab,fjbc->fjac", axes, world[..., :3, :])
    basis = world[..., :3, :3]
    norms = np.linalg.norm(basis, axis=-2)  # length of each column = scale along that axis
    spread = (norms.max(axis=-1) - norms.min(axis=-1)) / norms.max(axis=-1)
    bad = np.argwhere(spread > SCALE_TOLERANCE)
    if bad.size:
        raise StepcliError(f"{path}: joint {quoted(names[bad[0][1]])} is scaled unevenly (frame {bad[0][0]}), "
                           "which a BVH-style skeleton cannot hold")
    rot = quat.from_matrix(basis / norms[..., None, :])
    pos = world[..., :3, 3]
    local_rot, local_pos = rot.copy(), pos.copy()
    for j, p in enumerate(joint_parents):
        if p >= 0:
            inv = quat.inv(rot[:, p])
            local_rot[:, j] = quat.mul(inv, rot[:, j])
            local_pos[:, j] = quat.rotate(inv, pos[:, j] - pos[:, p])
    return quat.canonical(local_rot), local_pos


def _model_channels(tree) -> dict:
    """Model name -> BVH channel tuple, from the ``BVHChannels`` user property stepcli writes."""
    objects = tree.find("Objects")
    out = {}
    for model in objects.find_all("Model") if objects is not None else ():
        words = fbx_tree.properties70(model).get("BVHChannels")
        if not words or len(model.props) < 2 or not isinstance(model.props[1], str):
            continue
        chans = tuple(str(words[0]).split())
        if all(c in POSITION_CHANNELS + ROTATION_CHANNELS for c in chans):
            out[_model_name(model.props[1])] = chans
    return out


def _euler_hint(tree, motion) -> np.ndarray | None:
    """The Euler angles stepcli wrote, (F, J, 3) in each joint's BVH channel order, or None.

    Only for files stepcli wrote (every joint's channels in ``BVHChannels``
    and rotation curves keyed on every frame): there the curves are the BVH
    angles, so a BVH written again picks the same of the equivalent Euler
    triples as its source. The hint only chooses among triples of the
    rotation read, so float32 keys are precise enough.
    """
    objects, links = tree.find("Objects"), tree.find("Connections")
    if objects is None or links is None:
        return None
    names = {m.props[0]: _model_name(m.props[1]) for m in objects.find_all("Model") if len(m.props) > 1}
    values = {c.props[0]: c.find("KeyValueFloat") for c in objects.find_all("AnimationCurve")}
    rotation_nodes, axes = {}, {}
    for c in links.find_all("C"):
        if len(c.props) == 4 and c.props[0] == "OP":
            child, parent, prop = c.props[1:]
            if prop == "Lcl Rotation" and parent in names:
                rotation_nodes[child] = names[parent]
            elif prop in ("d|X", "d|Y", "d|Z") and values.get(child) is not None:
                axes.setdefault(parent, {})[prop[-1]] = values[child].props[0]
    curves = {rotation_nodes[n]: a for n, a in axes.items() if n in rotation_nodes}
    sk = motion.skeleton
    hint = np.zeros((motion.num_frames, sk.num_joints, 3))
    for j, name in enumerate(sk.names):
        order = sk.rotation_order(j)
        if not order:
            continue
        if name not in curves or any(len(curves[name].get(a, ())) != motion.num_frames for a in "XYZ"):
            return None
        hint[:, j] = np.stack([curves[name][a] for a in order], axis=-1)
    return hint


def _model_name(raw: str) -> str:
    """A model's name without the class: binary ``Name\\x00\\x01Model``, ASCII ``Model::Name``."""
    if "\x00\x01" in raw:
        return raw.split("\x00\x01")[0]
    return raw.split("::", 1)[1] if "::" in raw else raw


def _motion(names, parents, nodes, channels, rest_t, rot, trans, frame_time) -> Motion:
    """Assemble the Motion: channels, End Sites (``<joint>_end`` leaves), offsets."""
    scale = max(float(np.abs(trans).max()), 1e-12)
    still = np.abs(trans - trans[:1]).max(axis=0).max(axis=-1) <= STILL_TOLERANCE * scale
    turning = np.abs(quat.angle(quat.inv_mul(rot[:1], rot))).max(axis=0) > 1e-9
    children = [np.flatnonzero(parents == j) for j in range(len(names))]
    is_end = [
        p >= 0 and len(children[j]) == 0 and still[j] and not turning[j]
        and names[j].rstrip("_") == names[p] + END_SUFFIX and names[j] not in channels
        for j, p in enumerate(parents)
    ]
    keep = [j for j in range(len(names)) if not is_end[j]]
    new_index = {j: k for k, j in enumerate(keep)}
    end_sites = [None] * len(keep)
    for j in range(len(names)):
        if is_end[j] and end_sites[new_index[parents[j]]] is None:
            end_sites[new_index[parents[j]]] = trans[0, j].copy()
    chans, offsets = [], []
    for j in keep:
        c = channels.get(names[j])
        if c is None:
            order = _bvh_order(nodes[j])
            moves = parents[j] < 0 or not still[j]
            c = (POSITION_CHANNELS if moves else ()) + tuple(a + "rotation" for a in order)
        chans.append(c)
        offsets.append(rest_t[j] if any(x in POSITION_CHANNELS for x in c) else trans[0, j])
    skeleton = Skeleton(
        names=tuple(names[j] for j in keep),
        parents=np.array([new_index[parents[j]] if parents[j] >= 0 else -1 for j in keep], dtype=int),
        offsets=np.array(offsets, dtype=float).reshape(-1, 3),
        channels=tuple(chans),
        end_sites=tuple(end_sites),
    )
    translations = trans[:, keep].copy()
    for k in range(len(keep)):
        if not skeleton.has_position(k):
            translations[:, k] = skeleton.offsets[k]
    return Motion(skeleton, rot[:, keep].copy(), translations, float(frame_time))


def _bvh_order(node) -> str:
    """The BVH channel order matching a node's FBX RotationOrder (FBX names apply-first first)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pufbx warns about its own enum wrappers
        name = str(node.rotation_order).rsplit("_", 1)[-1]
    return name[::-1] if name in ("XYZ", "XZY", "YZX", "YXZ", "ZXY", "ZYX") else "ZYX"
