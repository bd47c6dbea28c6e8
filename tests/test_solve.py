"""The batched pelvis solve (section 6) on the inputs real transitions give it: COM on its path,
ankles on their targets, the legs-only forward kinematics exact, frames independent, and frames
beyond the tolerance reported."""

import numpy as np
import pytest

from stepcli import api, io
from stepcli.body import kinematics, quat
from stepcli.body.motion import Motion, Skeleton
from stepcli.step import solve
from stepcli.step import transition as step_transition
from tests.conftest import SAMPLES, mocap_file


def _recorded(monkeypatch, a, b, **options):
    """[(inputs, Solution)] of every solve a transition from a to b makes."""
    calls = []
    real = solve.solve

    def spy(**kw):
        out = real(**kw)
        calls.append((kw, out))
        return out

    monkeypatch.setattr(solve, "solve", spy)
    api.transition(a, b, **options)
    monkeypatch.setattr(solve, "solve", real)
    assert calls
    return calls


def _with_thigh_twist(motion):
    """The motion with one more joint, turning, under the left hip (a twist helper some rigs
    have): off the hip-knee-ankle chain, so only forward kinematics places it."""
    sk = motion.skeleton
    hip = sk.index("LeftHip")
    skeleton = Skeleton(sk.names + ("LeftHipTwist",), np.append(sk.parents, hip),
                        np.vstack([sk.offsets, [0.0, -3.0, 0.5]]),
                        sk.channels + (("Zrotation", "Xrotation", "Yrotation"),), sk.end_sites + ((0.0, -1.0, 0.0),))
    frames = motion.num_frames
    turn = quat.from_euler("ZXY", np.linspace([0.0, 0.0, 0.0], [40.0, 10.0, -20.0], frames))
    offset = np.broadcast_to(skeleton.offsets[-1], (frames, 1, 3))
    return Motion(skeleton, np.concatenate([motion.rotations, turn[:, None]], axis=1),
                  np.concatenate([motion.translations, offset], axis=1), motion.frame_time)


def _cases():
    cmu = [io.load(SAMPLES / f"cmu_131_01_{end}.bvh") for end in ("start", "end")]
    yield "cmu", cmu[0], cmu[1], {"duration": 0.8}
    yield "cmu db", cmu[0], cmu[1], {"duration": 0.8, "db": api.default_database()}
    yield "cmu twist", _with_thigh_twist(cmu[0]), _with_thigh_twist(cmu[1]), {"duration": 0.8, "db": None}
    clip = io.load(mocap_file("lafan1/pushAndFall1_subject4_stand.bvh"))
    yield "lafan1", clip, clip, {"from_frame": 120, "to_frame": 127, "stepping_foot": "left"}


@pytest.mark.parametrize("case", ["cmu", "cmu db", "cmu twist", "lafan1"])
def test_solution_meets_the_com_path_with_the_ankles_on_target(monkeypatch, case):
    _, a, b, options = next(c for c in _cases() if c[0] == case)
    for kw, out in _recorded(monkeypatch, a, b, **options):
        leg = kw["body"].leg_length
        assert out.converged and out.unconverged == ()
        # Where the ankles reach their targets the COM is on its path to rounding (a straight
        # leg's IK is rough at about 1e-6 file units, and the last frame may be a shallow minimum).
        reached = out.reach_error < 1e-9 * leg
        assert reached.mean() > 0.8
        assert out.com_error[reached].max() < 1e-9 * leg
        assert out.com_error.max() < 1e-3 * out.tolerance
        ground = kw["body"].ground(kw["com_fn"](out.world_pos, out.world_rot))
        assert np.allclose(np.linalg.norm(ground - kw["com_targets"], axis=-1), out.com_error, atol=1e-12 * leg)
        for side, target in kw["targets"].items():
            assert np.abs(out.world_pos[:, kw["body"].legs[side].ankle] - target).max() < 1e-5 * leg
        # Only the legs are posed by forward kinematics, the rest shifted rigidly: exactly what
        # full forward kinematics of the local pose gives.
        world_rot, world_pos = kinematics.forward(kw["parents"], out.rotations, out.translations)
        assert np.abs(world_pos - out.world_pos).max() < 1e-9 * leg
        assert np.abs(world_rot - out.world_rot).max() < 1e-9
        assert 0 < out.iterations <= solve.MAX_ITERATIONS and out.evaluations >= 3


def test_frames_are_solved_independently(monkeypatch):
    _, a, b, options = next(_cases())
    kw, out = _recorded(monkeypatch, a, b, **options)[0]
    for frame in (0, 10, len(out.offset) // 2, len(out.offset) - 1):
        one = {**kw, "rotations": kw["rotations"][frame:frame + 1],
               "translations": kw["translations"][frame:frame + 1],
               "com_targets": kw["com_targets"][frame:frame + 1],
               "targets": {side: t[frame:frame + 1] for side, t in kw["targets"].items()},
               "orientations": {side: o[frame:frame + 1] for side, o in kw["orientations"].items()},
               "base": tuple(world[frame:frame + 1] for world in kw["base"])}
        alone = solve.solve(**one)
        assert np.abs(alone.offset[0] - out.offset[frame]).max() < 1e-9 * kw["body"].leg_length
        assert np.abs(alone.world_pos[0] - out.world_pos[frame]).max() < 1e-9 * kw["body"].leg_length


def test_frames_beyond_the_tolerance_are_listed_and_warned_about(monkeypatch):
    a, b = (io.load(SAMPLES / f"cmu_131_01_{end}.bvh") for end in ("start", "end"))
    # A tolerance of a femtometre: frames left with any error at all count as missed.
    monkeypatch.setattr(step_transition, "COM_TOLERANCE_M", 1e-15)
    calls = _recorded(monkeypatch, a, b, duration=0.8)
    kw, out = calls[0]
    missed = np.flatnonzero(out.com_error > kw["tolerance"])
    assert missed.size and out.unconverged == tuple(missed.tolist()) and not out.converged
    _, rep = api.transition(a, b, duration=0.8)
    assert rep["summary"]["com_converged"] is False
    assert rep["summary"]["com_unconverged_frames"] == missed.tolist()
    warning = [w for w in rep["warnings"] if w.startswith("the COM misses its path")]
    assert len(warning) == 1 and f"frame(s) {missed[0]}" in warning[0]
    monkeypatch.undo()
    _, rep = api.transition(a, b, duration=0.8)
    assert rep["summary"]["com_converged"] is True and rep["summary"]["com_unconverged_frames"] == []
    assert not [w for w in rep["warnings"] if w.startswith("the COM misses its path")]


def test_an_iteration_limit_keeps_the_best_offset_found(monkeypatch):
    _, a, b, options = next(_cases())
    kw, out = _recorded(monkeypatch, a, b, **options)[0]
    short = solve.solve(**kw, max_iterations=1)
    # One step from the blend-error start: most of the way, and never worse than the start (but
    # for a last step too small to check, worth at most its own size).
    assert short.iterations == 1 and short.evaluations < out.evaluations
    start = solve.solve(**kw, max_iterations=0)
    assert np.all(short.com_error <= start.com_error + solve.XTOL * kw["body"].leg_length)
    assert np.median(short.com_error) < 0.1 * np.median(start.com_error)
