"""FBX in and out: the node-tree codec, the writer's scene, and round trips through ufbx and Blender.

Round trips write FBX only to temporary folders (LAFAN1-derived files must
not be kept). Tests that need pufbx (the ``fbx`` extra) or Blender (``make
blender``: bpy in .venv-blender) skip saying so when they are missing.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import ROOT, mocap_file
from stepcli.body import kinematics, quat
from stepcli.errors import StepcliError
from stepcli.io import bvh, fbx, fbx_reader, fbx_tree, fbx_writer, load, save

FIXTURE = ROOT / "tests" / "data" / "fbx" / "cmu_131_01_60f_blender.fbx"
BLENDER_PYTHON = ROOT / ".venv-blender" / "bin" / "python"
BLENDER_TOOLS = ROOT / "tools" / "blender"
CM_PER_UNIT = {"lafan1": 1.0, "bandai": 1.0, "cmu": 5.644}
TOLERANCE_CM = 1e-3


def _needs_pufbx():
    pytest.importorskip("pufbx", reason="pufbx not installed (make fbx, or pip install 'stepcli[fbx]')")


def _needs_blender():
    if not BLENDER_PYTHON.exists():
        pytest.skip(f"Blender not set up ({BLENDER_PYTHON} missing; run make blender)")


def _world(motion):
    return kinematics.motion_forward(motion)[1]


def _small_motion(num_frames=5, frame_time=1 / 30):
    """A 3-joint chain with a moving root and turning joints, in cm."""
    from stepcli.body.motion import Motion, Skeleton

    sk = Skeleton(
        names=("Hips", "Spine", "Head"),
        parents=np.array([-1, 0, 1]),
        offsets=np.array([[0.0, 90.0, 0.0], [0.0, 10.0, 1.0], [0.0, 30.0, 0.0]]),
        channels=(("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
                  ("Zrotation", "Yrotation", "Xrotation"), ("Yrotation", "Xrotation", "Zrotation")),
        end_sites=(None, None, np.array([0.0, 12.0, 0.0])),
    )
    rng = np.random.default_rng(7)
    angles = rng.uniform(-80, 80, (num_frames, 3, 3))
    rot = np.stack([quat.from_euler(sk.rotation_order(j), angles[:, j]) for j in range(3)], axis=1)
    trans = np.tile(sk.offsets, (num_frames, 1, 1))
    trans[:, 0] = rng.uniform(-50, 50, (num_frames, 3))
    return Motion(sk, rot, trans, frame_time)


# ----------------------------------------------------------------------------- node tree codec


def test_binary_tree_round_trip_keeps_every_type():
    arrays = [np.arange(50, dtype=np.float32) / 3, np.linspace(0, 1, 7), np.arange(40, dtype=np.int32),
              np.arange(3, dtype=np.int64) * 10**12, np.array([True, False])]
    tree = [fbx_tree.Node("A", [True, fbx_tree.I32(-5), 2**40, 0.25, "Name\x00\x01Model", b"\x01\x02", *arrays],
                          [fbx_tree.Node("B", [], []), fbx_tree.Node("C", ["x"])])]
    back = fbx_tree.parse(fbx_tree.encode(tree)).children
    a = back[0]
    assert a.props[:6] == [True, -5, 2**40, 0.25, "Name\x00\x01Model", b"\x01\x02"]
    for got, want in zip(a.props[6:], arrays):
        assert got.dtype.kind == want.dtype.kind and np.array_equal(got, want)
    assert [(c.name, c.props, c.children) for c in a.children] == [("B", [], []), ("C", ["x"], None)]


def test_binary_footer_is_aligned_and_corrupt_files_are_rejected():
    data = fbx_tree.encode([fbx_tree.Node("X", [1])])
    assert data.startswith(b"Kaydara FBX Binary  \x00\x1a\x00") and data.endswith(fbx_tree.FOOTER_MAGIC)
    assert (len(data) - 120 - 16 - 4) % 16 == 0
    with pytest.raises(fbx_tree.FBXFormatError):
        fbx_tree.parse(data[:40])


def test_ascii_tree_parses_properties_and_arrays():
    text = b"""; FBX 7.4.0 project file
GlobalSettings:  {
    Version: 1000
    Properties70:  {
        P: "UpAxis", "int", "Integer", "",2
        P: "UnitScaleFactor", "double", "Number", "",100
        P: "CustomFrameRate", "double", "Number", "",-1.5e1
    }
}
Objects:  {
    AnimationCurve: 42, "AnimCurve::", "" {
        KeyTime: *3 {
            a: 0,1539538600,3079077200
        }
        Shading: Y
    }
}
"""
    root = fbx_tree.parse(text)
    props = fbx_tree.properties70(root.find("GlobalSettings"))
    assert props == {"UpAxis": [2], "UnitScaleFactor": [100], "CustomFrameRate": [-15.0]}
    curve = root.find("Objects").find("AnimationCurve")
    assert curve.props == [42, "AnimCurve::", ""]
    assert np.array_equal(curve.find("KeyTime").props[0], [0, 1539538600, 3079077200])
    assert curve.find("Shading").props == ["Y"]


# ----------------------------------------------------------------------------- writer


@pytest.mark.parametrize("frame_time, fps, mode", [
    (0.033333, 30.0, 6), (0.0333333, 30.0, 6), (1 / 30, 30.0, 6), (0.0083333, 120.0, 1),
    (1 / 24, 24.0, 11), (0.041666, 24.0, 11), (0.0123, 1 / 0.0123, 14),
])
def test_frame_rate_snaps_rounded_bvh_frame_times(frame_time, fps, mode):
    assert fbx_writer.frame_rate(frame_time) == (fps, mode)


def test_written_scene_carries_settings_times_and_bvh_angles(tmp_path):
    motion = _small_motion()
    path = tmp_path / "clip.fbx"
    fbx.write(motion, path, unit_scale=5.644)
    root = fbx_tree.parse(path.read_bytes())
    info = fbx_reader.settings(root)
    assert info["fps"] == 30.0 and info["unit_scale"] == 5.644 and np.array_equal(info["axes"], np.eye(3))
    objects = root.find("Objects")
    models = {fbx_reader._model_name(m.props[1]): m for m in objects.find_all("Model")}
    assert sorted(models) == ["Head", "Head_end", "Hips", "Spine"]
    hips = fbx_tree.properties70(models["Hips"])
    assert hips["RotationOrder"] == [3]  # BVH ZXY = Rz Rx Ry: Y applied first, FBX "YXZ"
    assert hips["BVHChannels"] == [" ".join(motion.skeleton.channels[0])]
    assert hips["Lcl Translation"] == [0.0, 90.0, 0.0]
    assert fbx_tree.properties70(models["Head_end"])["Lcl Translation"] == [0.0, 12.0, 0.0]
    curves = objects.find_all("AnimationCurve")
    assert len(curves) == 3 * 4  # Hips T and R, Spine R, Head R
    assert np.array_equal(curves[0].find("KeyTime").props[0], np.arange(5) * 1_539_538_600)
    # The Euler curves are the BVH channel values: the Hips X rotation curve is its Xrotation channel.
    values = bvh.channel_values(motion)
    assert np.allclose(curves[3].find("KeyValueFloat").props[0], values[:, 4], atol=1e-4)


def test_writing_is_deterministic_and_needs_no_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pufbx", None)
    motion = _small_motion()
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    fbx.write(motion, tmp_path / "a" / "clip.fbx")
    save(motion, tmp_path / "b" / "clip.fbx")
    assert (tmp_path / "a" / "clip.fbx").read_bytes() == (tmp_path / "b" / "clip.fbx").read_bytes()


def test_reading_without_the_extra_names_it(tmp_path, monkeypatch):
    fbx.write(_small_motion(), tmp_path / "clip.fbx")
    monkeypatch.setitem(sys.modules, "pufbx", None)
    with pytest.raises(StepcliError, match=r"clip\.fbx: reading FBX needs the fbx extra: pip install 'stepcli\[fbx\]'"):
        load(tmp_path / "clip.fbx")


def test_bad_files_give_one_line_errors(tmp_path):
    bad = tmp_path / "bad.fbx"
    bad.write_bytes(b"Kaydara FBX Binary  \x00\x1a\x00\xe8\x1c\x00\x00\xff\xff\xff\x7f")
    with pytest.raises(StepcliError, match=r"bad\.fbx: not a readable FBX file"):
        fbx.read(bad)
    with pytest.raises(StepcliError, match=r"missing\.fbx: cannot read file"):
        fbx.read(tmp_path / "missing.fbx")


# ----------------------------------------------------------------------------- reading through ufbx


def test_small_motion_round_trip_is_exact_to_float32(tmp_path):
    _needs_pufbx()
    motion = _small_motion()
    fbx.write(motion, tmp_path / "clip.fbx")
    back = fbx.read(tmp_path / "clip.fbx")
    assert back.skeleton.names == motion.skeleton.names
    assert back.skeleton.channels == motion.skeleton.channels
    assert np.allclose(back.skeleton.end_sites[2], [0, 12, 0]) and back.skeleton.end_sites[0] is None
    assert np.allclose(back.skeleton.offsets, motion.skeleton.offsets, atol=1e-12)
    assert np.abs(_world(back) - _world(motion)).max() < 1e-4


def test_z_up_file_is_turned_to_y_up(tmp_path):
    _needs_pufbx()
    motion = _small_motion()
    tree = fbx_writer.build(motion)
    settings = next(n for n in tree if n.name == "GlobalSettings").find("Properties70")
    for p in settings.children:
        if p.props[0] in ("UpAxis", "FrontAxis", "FrontAxisSign"):
            p.props[4] = fbx_tree.I32({"UpAxis": 2, "FrontAxis": 1, "FrontAxisSign": -1}[p.props[0]])
    (tmp_path / "zup.fbx").write_bytes(fbx_tree.encode(tree))
    back = fbx.read(tmp_path / "zup.fbx")
    # File (x, y, z) with Z up and -Y front is (x, z, -y) in Y-up, front +Z.
    p = _world(motion)
    assert np.abs(_world(back) - np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)).max() < 1e-4


@pytest.mark.parametrize("relative", ["lafan1/push1_subject2.bvh", "bandai/dataset-1_bow_active_001.bvh",
                                      "cmu/131_01.bvh"])
def test_bvh_fbx_bvh_round_trip_on_real_captures(relative, tmp_path):
    _needs_pufbx()
    source = bvh.read(mocap_file(relative))
    fbx.write(source, tmp_path / "clip.fbx", unit_scale=CM_PER_UNIT[relative.split("/")[0]])
    save(load(tmp_path / "clip.fbx"), tmp_path / "again.bvh")
    again = bvh.read(tmp_path / "again.bvh")
    assert again.num_frames == source.num_frames
    assert again.fps == fbx_writer.frame_rate(source.frame_time)[0]  # 0.033333 s is 30 fps exactly
    assert abs(again.fps * source.frame_time - 1.0) < fbx_writer.RATE_TOLERANCE
    assert again.skeleton.names == source.skeleton.names
    assert again.skeleton.channels == source.skeleton.channels
    assert np.allclose(again.skeleton.offsets, source.skeleton.offsets, atol=1e-6)
    for a, b in zip(again.skeleton.end_sites, source.skeleton.end_sites):
        assert (a is None) == (b is None) and (a is None or np.allclose(a, b, atol=1e-6))
    error_cm = np.abs(_world(again) - _world(source)).max() * CM_PER_UNIT[relative.split("/")[0]]
    assert error_cm < TOLERANCE_CM
    # The same Euler triples as the source, not merely equivalent ones (no 360-degree jumps).
    assert np.abs(bvh.channel_values(again) - bvh.channel_values(source)).max() < 1e-3


def test_fbx_made_by_blender_is_read_correctly():
    """A Blender export (armature node with a -90 degree X turn, re-oriented bones, first key at 1/fps)."""
    _needs_pufbx()
    motion = fbx.read(FIXTURE)
    assert motion.num_frames == 60 and motion.fps == 120.0 and motion.skeleton.num_joints == 31
    assert motion.skeleton.names[0] == "Hips" and motion.skeleton.has_position(0)
    source = bvh.read(mocap_file("cmu/131_01.bvh")).frames(slice(0, 60))
    order = [source.skeleton.names.index(n) for n in motion.skeleton.names]
    # Blender took one BVH unit for a metre and wrote metres (UnitScaleFactor 100): file units stay BVH units.
    error_cm = np.abs(_world(motion) - _world(source)[:, order]).max() * CM_PER_UNIT["cmu"]
    assert error_cm < TOLERANCE_CM


# ----------------------------------------------------------------------------- Blender


def _blender(script, *args):
    run = subprocess.run([str(BLENDER_PYTHON), str(BLENDER_TOOLS / script), *map(str, args)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]


def test_blender_reads_stepcli_fbx_like_stepcli_forward_kinematics(tmp_path):
    _needs_blender()
    source = bvh.read(mocap_file("cmu/131_03.bvh")).frames(slice(0, 240))
    fbx.write(source, tmp_path / "clip.fbx", unit_scale=CM_PER_UNIT["cmu"])
    _blender("dump_fbx.py", tmp_path / "clip.fbx", tmp_path / "dump.json")
    dump = json.loads((tmp_path / "dump.json").read_text())
    assert dump["fps"] == 120.0 and dump["frame_end"] - dump["frame_start"] + 1 == source.num_frames
    names = source.skeleton.names
    keep = [i for i, n in enumerate(dump["names"]) if n in names]
    assert len(keep) == len(names)  # the others are the End Site leaves
    p = np.array(dump["positions"])[:, keep]
    # Blender: Z-up metres; back to the file's Y-up, then to file units (UnitScaleFactor cm each).
    file_units = np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1) * 100.0 / CM_PER_UNIT["cmu"]
    order = [names.index(dump["names"][i]) for i in keep]
    error_cm = np.abs(file_units - _world(source)[:, order]).max() * CM_PER_UNIT["cmu"]
    assert error_cm < TOLERANCE_CM


def test_fbx_exported_by_blender_now_is_read_correctly(tmp_path):
    _needs_blender()
    _needs_pufbx()
    source = bvh.read(mocap_file("cmu/131_02.bvh")).frames(slice(100, 340))
    bvh.write(source, tmp_path / "clip.bvh")
    _blender("bvh_to_fbx.py", tmp_path / "clip.bvh", tmp_path / "clip.fbx")
    motion = fbx.read(tmp_path / "clip.fbx")
    assert motion.num_frames == source.num_frames and motion.fps == 120.0
    order = [source.skeleton.names.index(n) for n in motion.skeleton.names]
    error_cm = np.abs(_world(motion) - _world(source)[:, order]).max() * CM_PER_UNIT["cmu"]
    assert error_cm < TOLERANCE_CM

