"""stepcli convert: cutting, resampling, rotation orders, and the command."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.conftest import mocap_file, two_joint_bvh
from stepcli import convert
from stepcli.body import kinematics, quat
from stepcli.cli import main
from stepcli.errors import UsageError
from stepcli.io import bvh

CMU = "cmu/131_03.bvh"  # 120 fps, ZYX and ZXY joints in one file
BANDAI = "bandai/dataset-2_raise-up-both-hands_normal_001.bvh"  # 6 channels on every joint


def frame_numbers(text: str) -> np.ndarray:
    """The (F, C) numbers after the ``Frame Time:`` line, split from the text."""
    body = text.partition("Frame Time:")[2].partition("\n")[2]
    rows = [line for line in body.splitlines() if line.strip()]
    return np.array(" ".join(rows).split(), dtype=float).reshape(len(rows), -1)


def rotation_gap(a, b) -> np.ndarray:
    """Angle in radians between unit quaternions, either sign."""
    return quat.angle(quat.mul(quat.inv(a), b))


def tiny_motion(num_frames=7, fps=30.0):
    """A two-joint clip with distinct, smoothly varying rotations and root motion."""
    t = np.arange(num_frames)[:, None]
    angles = np.concatenate([10.0 * t + [0, 5, -5], -7.0 * t + [20, 0, 3]], axis=1)
    values = np.concatenate([t * [1.0, 0.5, -2.0], angles], axis=1)
    rows = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in values)
    return bvh.parse(two_joint_bvh(rows, 1.0 / fps, end_site="0 4 1"))


@pytest.mark.parametrize("text, expected", [
    ("10:20", (10, 20)), (":-5", (None, -5)), ("3:", (3, None)), (":", (None, None)), (" -4 : +2 ", (-4, 2)),
])
def test_parse_frame_range(text, expected):
    assert convert.parse_frame_range(text) == expected


@pytest.mark.parametrize("text", ["", "5", "1:2:3", "a:b", "1.5:2", "-:3"])
def test_parse_frame_range_rejects(text):
    with pytest.raises(UsageError, match="I:J"):
        convert.parse_frame_range(text)


@pytest.mark.parametrize("start, stop", [(2, 5), (None, -2), (-3, None), (0, 7), (-7, 1), (None, None)])
def test_cut_is_python_slicing(start, stop):
    motion = tiny_motion()
    frames = list(range(7))[start:stop]
    out = convert.cut(motion, start, stop)
    assert np.array_equal(out.rotations, motion.rotations[frames])
    assert np.array_equal(out.translations, motion.translations[frames])
    assert np.array_equal(bvh.channel_values(out), bvh.channel_values(motion)[frames])


@pytest.mark.parametrize("start, stop, message", [
    (8, None, "outside"), (None, 8, "outside"), (-8, None, "outside"), (5, 5, "no frames"), (6, 2, "no frames"),
])
def test_cut_out_of_range(start, stop, message):
    with pytest.raises(UsageError, match=message):
        convert.cut(tiny_motion(), start, stop)


def test_whole_fps_snaps_rounded_frame_times_only():
    assert convert.whole_fps(0.0083333) == 120.0
    assert convert.whole_fps(0.033333) == 30.0
    assert convert.whole_fps(0.041667) == 24.0
    assert convert.whole_fps(0.0345) == pytest.approx(1 / 0.0345)


def test_resample_120_to_30_is_every_fourth_frame():
    motion = bvh.read(mocap_file(CMU))
    assert motion.frame_time == 0.0083333  # as printed in the file, not 1/120
    out = convert.resample(motion, 30.0)
    every4 = motion.frames(slice(None, None, 4))
    assert out.num_frames == every4.num_frames
    assert out.frame_time == 1 / 30
    assert np.abs(out.translations - every4.translations).max() <= 1e-9
    assert rotation_gap(out.rotations, every4.rotations).max() <= 1e-9
    assert np.abs(bvh.channel_values(out) - bvh.channel_values(every4)).max() <= 1e-9


def test_resample_doubling_puts_midpoints_between_frames():
    """Measured against properties of interpolation, not against the code:
    even samples are the source frames, odd ones lie halfway in translation
    and half the rotation angle from each neighbour."""
    motion = tiny_motion(num_frames=6)
    out = convert.resample(motion, 60.0)
    assert out.num_frames == 11
    assert np.abs(out.translations[::2] - motion.translations).max() <= 1e-12
    mid = out.translations[1::2]
    assert np.abs(mid - 0.5 * (motion.translations[:-1] + motion.translations[1:])).max() <= 1e-12
    a, b = motion.rotations[:-1], motion.rotations[1:]
    half = 0.5 * rotation_gap(a, b)
    assert np.abs(rotation_gap(a, out.rotations[1::2]) - half).max() <= 1e-9
    assert np.abs(rotation_gap(out.rotations[1::2], b) - half).max() <= 1e-9


def test_resample_keeps_duration_within_one_output_frame():
    motion = tiny_motion(num_frames=31, fps=30.0)  # 1 s
    out = convert.resample(motion, 24.0)
    assert out.num_frames == 25
    assert out.duration == pytest.approx(1.0)


@pytest.mark.parametrize("fps", [0.0, -30.0, float("nan"), float("inf")])
def test_resample_rejects_bad_fps(fps):
    with pytest.raises(UsageError, match="--fps"):
        convert.resample(tiny_motion(), fps)


@pytest.mark.parametrize("order", convert.ROTATION_ORDERS)
def test_rotation_order_keeps_world_positions(order, tmp_path):
    """After writing and reading back (6-decimal angles), every joint and End
    Site is where it was, within 1e-6 file units."""
    motion = bvh.read(mocap_file(CMU))
    path = tmp_path / "out.bvh"
    bvh.write(convert.set_rotation_order(motion, order), path)
    again = bvh.read(path)
    assert {again.skeleton.rotation_order(j) for j in range(again.skeleton.num_joints)} == {order}
    _, before = kinematics.motion_forward(motion)
    _, after = kinematics.motion_forward(again)
    assert np.abs(after - before).max() < 1e-6
    ends_before, ends_after = kinematics.end_site_positions(motion), kinematics.end_site_positions(again)
    assert max(np.abs(ends_after[j] - ends_before[j]).max() for j in ends_before) < 1e-6


def test_rotation_order_keeps_position_channels_in_place():
    motion = bvh.read(mocap_file(BANDAI))
    out = convert.set_rotation_order(motion, "xyz")
    for before, after in zip(motion.skeleton.channels, out.skeleton.channels):
        assert [c for c in after if c.endswith("rotation")] == ["Xrotation", "Yrotation", "Zrotation"]
        assert [(k, c) for k, c in enumerate(after) if c.endswith("position")] == [
            (k, c) for k, c in enumerate(before) if c.endswith("position")
        ]


def test_rotation_order_unchanged_writes_the_same_angles():
    """LAFAN1-style: asking for the order a joint already has keeps its angles exactly."""
    motion = tiny_motion()
    out = convert.set_rotation_order(motion, "ZXY")
    assert np.array_equal(bvh.channel_values(out), bvh.channel_values(motion))


def test_rotation_order_rejects_unknown():
    with pytest.raises(UsageError, match="--rotation-order"):
        convert.set_rotation_order(tiny_motion(), "ZXZ")


def test_continuous_euler_matches_frame_by_frame_choice():
    """The vectorised walk equals choosing frame by frame with quat.nearest_euler,
    on a rotation that tumbles through gimbal lock several times."""
    t = np.linspace(0.0, 6.0, 400)[:, None]
    rotvec = np.concatenate([np.sin(t), 3.0 * t, np.cos(2 * t)], axis=1)
    q = Rotation.from_rotvec(rotvec).as_quat()
    cands = quat.euler_candidates("ZXY", q)
    expected = np.empty(cands.shape[1:])
    expected[0] = cands[0, 0]
    for f in range(1, len(expected)):
        expected[f] = quat.nearest_euler(cands[:, f], expected[f - 1])
    got = bvh.continuous_euler(cands)
    assert np.abs(got - expected).max() < 1e-9
    assert np.abs(np.diff(got, axis=0)).max() < 90.0  # no 180/360-degree jumps
    assert np.abs(rotation_gap(quat.from_euler("ZXY", got), q)).max() < 1e-9


def test_continuous_euler_of_many_joints_matches_frame_by_frame_choice():
    """Joints side by side (F, J, 3), random walks from slow to tumbling: the prefix-sum walk (no loop over
    frames, issue 22) chooses exactly the triples a frame-by-frame choice does."""
    rng = np.random.default_rng(7)
    for scale, frames in ((0.02, 500), (0.4, 500), (2.5, 500), (1.0, 1), (1.0, 2)):
        rotvec = np.cumsum(rng.normal(0.0, scale, (frames, 6, 3)), axis=0)
        q = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat().reshape(frames, 6, 4)
        cands = quat.euler_candidates("YXZ", q)
        expected = np.empty(cands.shape[1:])
        expected[0] = cands[0, 0]
        for f in range(1, len(expected)):
            expected[f] = quat.nearest_euler(cands[:, f], expected[f - 1])
        assert np.abs(bvh.continuous_euler(cands) - expected).max() < 1e-9


def test_cli_convert_without_options_copies_the_values(tmp_path):
    src = mocap_file(BANDAI)
    out = tmp_path / "copy.bvh"
    assert main(["convert", str(src), str(out)]) == 0
    assert np.abs(frame_numbers(out.read_text()) - frame_numbers(src.read_text())).max() <= 5e-7 + 1e-9
    second = tmp_path / "again.bvh"
    assert main(["convert", str(src), str(second)]) == 0
    assert out.read_bytes() == second.read_bytes()


def test_cli_convert_all_options(tmp_path, capsys):
    src = mocap_file(CMU)
    out = tmp_path / "cut.bvh"
    assert main(["convert", str(src), str(out), "--frames", "8:-8", "--fps", "30", "--rotation-order", "YXZ"]) == 0
    result = bvh.read(out)
    source = bvh.read(src)
    expected = source.frames(slice(8, -8)).frames(slice(None, None, 4))
    assert result.num_frames == expected.num_frames
    _, a = kinematics.motion_forward(result)
    _, b = kinematics.motion_forward(expected)
    assert np.abs(a - b).max() < 1e-6
    assert f"{result.num_frames} frames at 30 fps" in capsys.readouterr().err


@pytest.mark.parametrize("options, message", [
    (["--frames", "0:5000"], "outside"),
    (["--frames", "x"], "I:J"),
    (["--fps", "0"], "--fps"),
    (["--rotation-order", "ABC"], "--rotation-order"),
])
def test_cli_convert_usage_errors(options, message, tmp_path, capsys):
    src = mocap_file(BANDAI)
    out = tmp_path / "out.bvh"
    assert main(["convert", str(src), str(out), *options]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("stepcli: error:") and message in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
