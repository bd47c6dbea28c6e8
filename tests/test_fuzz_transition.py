"""Fuzzing ``transition`` on real captures of the four skeletons (LAFAN1, Bandai,
CMU, ReActIdle): every request either succeeds with a sound clip or fails
with a StepcliError (on the command line: one line, non-zero exit), nothing
in between.

Requests: A and B from one source (same skeleton), frames I and J among the
clips' double-stance frames (stepcli.body.contacts) and the clip ends (0, -1);
targets all around either foot from 0 to 1.6 leg lengths (one step reaches
1.3); durations from under one frame to 10 s; both feet or auto; models
paper/fitted; methods step/blend; with a small database built from Bandai
and ReActIdle steps, or none; with and without --concat.

A success must be finite everywhere (the clip, the BVH text written and read
back, the JSON report); no joint's local rotation may turn by more than 90
degrees from one frame to the next inside the transition or across its
junctions with A and B (with --concat B is carried on from the transition,
stepcli/concat.py, so with a --foot target too), unless the transition has too few
frames to go from its first pose to its last at all (then the limit is what
that pose change needs); with method=step the support ankle (each step's, for
a multi-step plan) stays within 1 mm of where it started in the floor plane,
and within 1 mm of the range between its first and last heights (the height
blends from A's to B's by design).

``make test`` runs a quick, derandomised pass; ``make fuzz`` sets
``STEPCLI_FUZZ_TRANSITIONS`` (default 300) for a long random one. Counts of each outcome are
printed at the end of the module (``pytest -s``) and, when
``STEPCLI_FUZZ_STATS`` names a file, appended there as JSON.
"""

import contextlib
import io as text_io
import json
import math
import os
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stepcli import api, report
from stepcli.body import contacts, kinematics, quat
from stepcli.cli import main
from stepcli.errors import StepcliError
from stepcli.io import bvh
from stepcli.step import database
from stepcli.step import stages
from tests.conftest import MOCAP, cpu_time_bound, report_fuzz_counts

LONG_RUN = "STEPCLI_FUZZ_TRANSITIONS" in os.environ
EXAMPLES = int(os.environ.get("STEPCLI_FUZZ_TRANSITIONS", "24"))
CLI_EXAMPLES = max(4, EXAMPLES // 4)
# A case using more CPU time than this counts as a hang (a 10 s CMU step takes about 1.5 s). CPU time
# of this process, not wall-clock time: other work on a shared machine does not add to it.
CASE_SECONDS = 120.0
MAX_TURN_DEG = 90.0
SUPPORT_MM = 1.0
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,  # no wall-clock deadline (machine load varies): the CPU-time bound below instead
    derandomize=not LONG_RUN,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.function_scoped_fixture],
)

# Two clips per source, A and B drawn among them (same skeleton).
CLIPS = {
    "lafan1": ["pushAndFall1_subject4_stand.bvh", "obstacles4_subject2_turning.bvh"],
    "bandai": ["dataset-1_guide_active_001.bvh", "dataset-1_call_normal_002.bvh"],
    "cmu": ["131_01.bvh", "131_03.bvh"],
    "reactidle": ["000_genuine.bvh", "013_acted.bvh"],
}
DB_SOURCES = ["bandai/dataset-1_guide_giant_001.bvh", "reactidle/010_genuine.bvh"]
STANDING_SAMPLES = 12  # double-stance frames kept per clip, evenly spread
HAVE_MOCAP = all((MOCAP / source / name).exists() for source, names in CLIPS.items() for name in names)
needs_mocap = pytest.mark.skipif(not HAVE_MOCAP, reason=f"shared captures not found at {MOCAP}")

COUNTS = Counter()



_loaded = {}


def clip(source, name):
    """(Motion, Body, standing frames) of a shared capture, read once per session."""
    key = (source, name)
    if key not in _loaded:
        motion = bvh.read(MOCAP / source / name)
        body = api.body_of(motion)
        standing = np.flatnonzero(contacts.double_stance(contacts.foot_contacts(motion, body)))
        picks = standing[np.linspace(0, len(standing) - 1, min(STANDING_SAMPLES, len(standing))).astype(int)]
        _loaded[key] = (motion, body, sorted(set(int(f) for f in picks)))
    return _loaded[key]


@pytest.fixture(scope="module")
def small_db(tmp_path_factory):
    """A step database from two captures (Bandai and ReActIdle, mirrored), in a temp dir."""
    out = tmp_path_factory.mktemp("fuzzdb") / "steps"
    db = api.build_database([str(MOCAP / s) for s in DB_SOURCES], str(out), mirror=True, progress=False)
    assert db.examples, "the fuzz database has no examples"
    return str(out)  # a path (api.load_database keeps it loaded): short in hypothesis's reports


@pytest.fixture(scope="module", autouse=True)
def counts():
    yield COUNTS
    report_fuzz_counts("test_fuzz_transition", EXAMPLES, COUNTS)


@st.composite
def requests(draw):
    """One transition request, as plain data (printed by hypothesis on failure)."""
    source = draw(st.sampled_from(sorted(CLIPS)))
    a_name = draw(st.sampled_from(CLIPS[source]))
    b_name = draw(st.sampled_from(CLIPS[source]))
    _, _, a_standing = clip(source, a_name)
    _, _, b_standing = clip(source, b_name)
    from_frame = draw(st.one_of(st.sampled_from(a_standing), st.sampled_from([0, -1, None])))
    to_frame = draw(st.one_of(st.sampled_from(b_standing), st.sampled_from([0, -1, None])))
    stepping = draw(st.sampled_from(["auto", "left", "right"]))
    target = draw(st.one_of(
        st.none(),
        st.tuples(st.sampled_from(["left", "right"]),  # the foot the target is placed around
                  st.one_of(st.floats(0.0, 1.6), st.sampled_from([0.0, 1e-6, 1.3 - 1e-6, 1.3 + 1e-6, 1.6, 3.0, 6.0])),
                  st.floats(-math.pi, math.pi)),
    ))
    duration = draw(st.one_of(
        st.none(),
        st.tuples(st.just("frames"), st.sampled_from([0.4, 0.5, 0.6, 1.0, 1.5, 2.0, 3.0])),
        st.tuples(st.just("seconds"), st.floats(0.0, 10.0)),
        st.tuples(st.just("seconds"), st.sampled_from([10.0, -1.0, 0.0])),
    ))
    return {
        "source": source, "a": a_name, "b": b_name, "from_frame": from_frame, "to_frame": to_frame,
        "stepping_foot": stepping, "target": target, "duration": duration,
        "model": draw(st.sampled_from(["fitted", "paper"])),
        "method": draw(st.sampled_from(["step", "step", "blend"])),
        "db": draw(st.booleans()), "concat": draw(st.booleans()),
    }


def resolve(case):
    """(A, B, body, api.transition keywords without db) of a drawn request."""
    a, body, _ = clip(case["source"], case["a"])
    b, _, _ = clip(case["source"], case["b"])
    target = None
    if case["target"] is not None:
        side, legs, angle = case["target"]
        frame = -1 if case["from_frame"] is None else case["from_frame"]
        _, pos = kinematics.forward(a.skeleton.parents, a.rotations[frame], a.translations[frame])
        centre = body.ground(pos[body.legs[side].ankle])
        target = tuple(float(v) for v in centre + legs * body.leg_length * np.array([math.cos(angle), math.sin(angle)]))
    duration = None
    if case["duration"] is not None:
        kind, value = case["duration"]
        duration = float(value * a.frame_time if kind == "frames" else value)
    options = {"from_frame": case["from_frame"], "to_frame": case["to_frame"], "target": target,
               "duration": duration, "stepping_foot": case["stepping_foot"], "method": case["method"],
               "model": case["model"], "concat": case["concat"]}
    return a, b, body, options


def turn_deg(q):
    """(F-1, J) angle in degrees each joint's rotation turns between consecutive frames."""
    d = np.abs(np.sum(q[1:] * q[:-1], axis=-1))
    return np.degrees(2.0 * np.arccos(np.clip(d, 0.0, 1.0)))


def check_success(motion, rep, a, b, body, options):
    """The properties every successful transition must have (assertions)."""
    assert np.isfinite(motion.rotations).all() and np.isfinite(motion.translations).all()
    text = bvh.format_bvh(motion)
    low = text.lower()
    assert "nan" not in low and "inf" not in low
    written = bvh.parse(text, "fuzz-out.bvh")
    assert written.num_frames == motion.num_frames
    assert np.isfinite(written.rotations).all() and np.isfinite(written.translations).all()

    def refuse(token):
        raise AssertionError(f"report has {token}")
    json.loads(report.dumps(rep), parse_constant=refuse)  # dumps itself refuses NaN (allow_nan=False)

    first = rep["concat"]["transition_first_frame"] if "concat" in rep else 0
    count = rep["chosen"]["frames"]["count"]
    # The transition plus one frame either side where the clip goes on into A or B.
    lo = max(first - 1, 0)
    hi = min(first + count + 1, written.num_frames)
    q = written.rotations[lo:hi]
    turns = turn_deg(q)
    # A transition of n frames must still turn each joint from its first pose
    # (A's) to its last (B's, adjusted): the easing's steepest step is under
    # twice the mean one.
    ends = written.rotations[[first, first + count - 1]]
    needed = turn_deg(ends)[0]
    allowed = np.broadcast_to(np.maximum(MAX_TURN_DEG, 2.0 * needed / max(count - 1, 1) + 1.0), turns.shape).copy()
    # Into A and on into B the step is the clip's own (a capture's flip there is A's or B's).
    i = stages.check_frame(a, options["from_frame"], a.num_frames - 1, "--from-frame", "A")
    j = stages.check_frame(b, options["to_frame"], 0, "--to-frame", "B")
    if lo < first and i > 0:
        allowed[0] = np.maximum(allowed[0], turn_deg(a.rotations[[i - 1, i]])[0] + 1.0)
    if hi > first + count and j + 1 < b.num_frames:
        allowed[-1] = np.maximum(allowed[-1], turn_deg(b.rotations[[j, j + 1]])[0] + 1.0)
    worst = int(np.argmax((turns - allowed).max(axis=0)))
    assert (turns <= allowed).all(), (
        f"joint {written.skeleton.names[worst]} turns {turns[:, worst].max():.1f} deg in one frame "
        f"(allowed {allowed[:, worst].min():.1f})")
    COUNTS["max_turn_deg_x10"] = max(COUNTS["max_turn_deg_x10"], int(10 * turns.max()))

    if options["method"] == "step":
        # One support foot per step: a multi-step report ("kind": "steps") has a
        # section per step and the seam frames between them.
        if rep.get("kind") == "steps":
            seams = rep["plan"]["seam_frames"]
            steps = [(first + lo, first + hi + 1, s) for lo, hi, s in zip(seams[:-1], seams[1:], rep["steps"])]
            COUNTS["multistep_ok"] += 1
        else:
            steps = [(first, first + count, rep)]
        wrot, wpos = kinematics.motion_forward(written)
        for lo, hi, side, pivot in (span for step in steps for span in support_pivots(*step, wrot, wpos, body)):
            slide_mm, height_mm = support_drift_mm(pivot, body)
            assert slide_mm < SUPPORT_MM, f"{side} (support) foot's pivot slides {slide_mm:.3f} mm in frames {lo}-{hi - 1}"
            assert height_mm < SUPPORT_MM, (f"{side} (support) foot's pivot leaves the heights of its ends by "
                                            f"{height_mm:.3f} mm in frames {lo}-{hi - 1}")
            COUNTS["max_support_um"] = max(COUNTS["max_support_um"], int(1000 * max(slide_mm, height_mm)))


def support_pivots(lo: int, hi: int, rep, wrot, wpos, body):
    """(first frame, end frame, support side, (n, 3) world path) of each point the support
    foot of a transition's frames lo..hi-1 pivots on (its ankle, or the ball of the foot; a
    rolling foot's first point, then its second from the frame it comes down), from the report."""
    side = rep["chosen"]["support_foot"]
    ankle = body.legs[side].ankle
    model = rep["chosen"].get("support_model") or {}
    phases = [(0, model.get("pivot_offset", np.zeros(3)))]
    if model.get("roll"):
        phases.append((model["roll"]["frame"], model["roll"]["offset"]))
    for (begin, offset), (end, _) in zip(phases, phases[1:] + [(hi - lo, None)]):
        a, b = lo + begin, lo + end
        offset = np.broadcast_to(np.asarray(offset, float), (b - a, 3))
        yield a, b, side, wpos[a:b, ankle] + quat.rotate(wrot[a:b, ankle], offset)


def support_drift_mm(ankle, body):
    """(floor-plane slide from the first frame, height outside the range between
    the first and last frames' heights), mm. The support ankle's height blends
    from A's to B's by design (e6ac91c: B is placed in the floor plane only), so
    only a height outside that range counts."""
    mm = body.metres_per_unit * 1000.0
    slide = np.linalg.norm(body.ground(ankle - ankle[0]), axis=-1).max() * mm
    h = ankle[:, body.up_axis]
    lo, hi = min(h[0], h[-1]), max(h[0], h[-1])
    outside = np.maximum(np.maximum(lo - h, h - hi), 0.0).max() * mm
    return float(slide), float(outside)


@needs_mocap
@FUZZ
@given(case=requests())
def test_transition_succeeds_soundly_or_fails_cleanly(case, small_db):
    a, b, body, options = resolve(case)
    with cpu_time_bound(CASE_SECONDS):
        try:
            motion, rep = api.transition(a, b, body=body, db=small_db if case["db"] else None, **options)
        except StepcliError as e:
            message = str(e)
            assert message and "\n" not in message
            COUNTS["api_error"] += 1
            COUNTS["api_error: " + _kind(message)] += 1
            return
        COUNTS["api_ok"] += 1
        check_success(motion, rep, a, b, body, options)


def _kind(message):
    """A short class of an error message, for the counts."""
    for words in ("out of range", "one step reaches", "shorter than one frame", "must be positive",
                  "different skeletons"):
        if words in message:
            return words
    return message[:60]


@needs_mocap
@settings(FUZZ, max_examples=CLI_EXAMPLES)
@given(case=requests())
def test_cli_transition_succeeds_soundly_or_fails_in_one_line(case, small_db, tmp_path_factory):
    a, b, body, options = resolve(case)
    out = tmp_path_factory.mktemp("cli")
    argv = ["transition", str(MOCAP / case["source"] / case["a"]), str(MOCAP / case["source"] / case["b"]),
            "-o", str(out / "t.bvh"), "--report", str(out / "t.json"),
            "--stepping-foot", options["stepping_foot"], "--method", options["method"], "--model", options["model"]]
    for flag, key in (("--from-frame", "from_frame"), ("--to-frame", "to_frame"), ("--duration", "duration")):
        if options[key] is not None:
            argv.append(f"{flag}={options[key]!r}")
    if options["target"] is not None:
        argv.append("--foot={!r},{!r}".format(*options["target"]))
    argv += ["--db", small_db] if case["db"] else ["--no-db"]
    if options["concat"]:
        argv.append("--concat")
    err = text_io.StringIO()
    with cpu_time_bound(CASE_SECONDS), contextlib.redirect_stderr(err):
        code = main(argv)
    lines = err.getvalue().splitlines()
    assert not any("internal error" in line or "Traceback" in line for line in lines), err.getvalue()
    if code != 0:
        COUNTS["cli_error"] += 1
        assert len(lines) == 1 and lines[0].startswith("stepcli: error: "), err.getvalue()
        assert not any(out.iterdir()), "a failed transition left files"
        return
    COUNTS["cli_ok"] += 1
    assert sorted(p.name for p in out.iterdir()) == ["t.bvh", "t.json"]
    motion = bvh.read(out / "t.bvh")
    rep = report.read(out / "t.json")
    check_success(motion, rep, a, b, body, options)


# ---------------------------------------------------------------- regressions found by the fuzzer

@needs_mocap
def test_regression_support_ankle_stays_between_actors_of_different_proportions():
    """ReActIdle 000 (legs 0.62 m) into 013 (0.73 m), same joint names: the blend's
    legs are shorter than the longest end pose's, and the pelvis was lowered for
    the longer leg, so the support ankle rose 4.4 mm off its spot (the report's
    floor-plane slide said 0.75 mm). Now the lowering uses each frame's leg. (The foot
    rolls from its ball onto its heel: each point stays put while it is the pivot.)"""
    a, body, _ = clip("reactidle", "000_genuine.bvh")
    b, _, _ = clip("reactidle", "013_acted.bvh")
    motion, rep = api.transition(a, b, body=body, from_frame=0, to_frame=6, stepping_foot="left")
    wrot, wpos = kinematics.motion_forward(motion)
    for *_, pivot in support_pivots(0, motion.num_frames, rep, wrot, wpos, body):
        slide_mm, height_mm = support_drift_mm(pivot, body)
        assert slide_mm < SUPPORT_MM and height_mm < SUPPORT_MM
    assert rep["summary"]["max_leg_reach_error"] * body.metres_per_unit * 1000.0 < SUPPORT_MM

@needs_mocap
def test_regression_legs_that_cannot_reach_the_paths_are_refused():
    """Found by a long random run: LAFAN1 subject 4 standing (frame 76) into subject 2's
    turning take at frame 0, whose support foot is off the floor, over 2 s: the stepping
    foot was 726 mm off its path mid-step, the pelvis lowered to 6 cm above the floor and
    then jumping 46 cm in one frame, the support foot turning 175 degrees. Now refused."""
    a, body, _ = clip("lafan1", "pushAndFall1_subject4_stand.bvh")
    b, _, _ = clip("lafan1", "obstacles4_subject2_turning.bvh")
    with pytest.raises(StepcliError, match=r"cannot reach the feet.s paths .*: a foot is \d{3} mm off its path"):
        api.transition(a, b, body=body, from_frame=76, to_frame=0, duration=2.0)


@needs_mocap
def test_mirrored_bandai_example_keeps_the_body_upright():
    """Found by the fuzzer: Bandai guide_active_001 frame 0 into itself, left foot,
    the bundled database: its nearest left-foot example is the mirror of
    guide_giant_001-00126-right, and the output's pelvis sinks from 93 cm to
    -66 cm (below the floor) while the right hip turns 151 degrees in one frame.
    Every Bandai left step with the bundled database picks a mirrored Bandai
    example and did this. Fixed then by lending a joint's rotation only where its local frame
    agreed with ours; examples now lend no joint angles at all (docs/database.md)."""
    a, body, _ = clip("bandai", "dataset-1_guide_active_001.bvh")
    motion, rep = api.transition(a, a, body=body, from_frame=0, to_frame=0, stepping_foot="left",
                                 db=api.default_database())
    _, wpos = kinematics.motion_forward(motion)
    assert rep["chosen"]["example"]["mirrored"]
    assert wpos[:, body.pelvis, body.up_axis].min() > 0.5 * body.leg_length
    assert turn_deg(motion.rotations).max() < MAX_TURN_DEG


# Found by long random runs (tools/fuzz_runs.py transition; docs/reliability.md, "Open"), not fixed
# yet: strict xfails, so each turns into a failure to remove from here once the synthesis is fixed.
# The ReActIdle ones are a hyperextended support knee unlocking through straight (ik.reach,
# ik.UNLOCK): the leg is up to a millimetre and a half longer than asked meanwhile, so the pinned
# foot's pivot dips or slides by that; without the unlock the knee flipped forward by twice its angle
# in one frame instead. The LAFAN1 one asks for feet farther apart than the legs allow: the pelvis is
# lowered (the report warns) but not moved toward the support foot, whose leg then stays about 4 mm
# short of it on the floor, so the pivot slides by nearly 2 mm.
OPEN = [
    pytest.param({"source": "reactidle", "a": "013_acted.bvh", "b": "013_acted.bvh", "from_frame": 6,
                  "to_frame": 330, "stepping_foot": "auto", "target": None, "duration": None, "model": "fitted",
                  "method": "step", "db": False, "concat": False}, id="reactidle-support-leaves-its-heights"),
    pytest.param({"source": "reactidle", "a": "013_acted.bvh", "b": "013_acted.bvh", "from_frame": 965,
                  "to_frame": 965, "stepping_foot": "auto", "target": ("left", 1.25, 1.5), "duration": None,
                  "model": "fitted", "method": "step", "db": True, "concat": False}, id="reactidle-support-slides"),
    pytest.param({"source": "reactidle", "a": "000_genuine.bvh", "b": "013_acted.bvh", "from_frame": 156,
                  "to_frame": -1, "stepping_foot": "left", "target": ("right", 0.0, 0.0), "duration": None,
                  "model": "fitted", "method": "step", "db": True, "concat": False},
                 id="reactidle-support-leaves-its-heights-between-actors"),
    pytest.param({"source": "lafan1", "a": "pushAndFall1_subject4_stand.bvh", "b": "obstacles4_subject2_turning.bvh",
                  "from_frame": 10, "to_frame": 24, "stepping_foot": "left", "target": ("left", 1.25, 1.0),
                  "duration": None, "model": "fitted", "method": "step", "db": False, "concat": False},
                 id="lafan1-support-leg-short-of-its-foot"),
]

# Found by long random runs and fixed: each must now pass.
FIXED = [
    # A's RThumb turns 173 degrees between its last two frames (a capture flip), which the seam
    # velocity carried on: seam.FLIP_RAD.
    pytest.param({"source": "cmu", "a": "131_03.bvh", "b": "131_01.bvh", "from_frame": 237, "to_frame": 33,
                  "stepping_foot": "auto", "target": None, "duration": None, "model": "fitted", "method": "step",
                  "db": False, "concat": False}, id="cmu-thumb-turns-in-one-frame"),
    # With --concat the check looked at A's own last step into the transition, where A's thumb flips.
    pytest.param({"source": "cmu", "a": "131_03.bvh", "b": "131_01.bvh", "from_frame": 237, "to_frame": 33,
                  "stepping_foot": "auto", "target": None, "duration": None, "model": "fitted", "method": "step",
                  "db": False, "concat": True}, id="cmu-thumb-flips-in-a-with-concat"),
]


@needs_mocap
@pytest.mark.parametrize("case", FIXED)
def test_fixed_cases_found_by_long_runs(case, small_db):
    a, b, body, options = resolve(case)
    motion, rep = api.transition(a, b, body=body, db=small_db if case["db"] else None, **options)
    check_success(motion, rep, a, b, body, options)


@needs_mocap
@pytest.mark.xfail(strict=True, raises=AssertionError, reason="open: found by a long random run, not fixed yet")
@pytest.mark.parametrize("case", OPEN)
def test_open_cases_found_by_long_runs(case, small_db):
    a, b, body, options = resolve(case)
    motion, rep = api.transition(a, b, body=body, db=small_db if case["db"] else None, **options)
    check_success(motion, rep, a, b, body, options)
