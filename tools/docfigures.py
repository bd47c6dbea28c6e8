"""The figures of docs/*.md that no other command prints: one generated block's body each.

    .venv/bin/python tools/docfigures.py NAME      # print block NAME's body (docs/*.md names the command)
    .venv/bin/python tools/docfigures.py           # list the names

Figures about the shared captures read ../shared/mocap (or $STEPCLI_MOCAP)
and, without them, end as unavailable (tests/test_docs.py then skips the
block, saying so). Nothing derived from a capture is written anywhere but a
temporary folder. Most are quick and deterministic (tests/test_docs.py runs
them again); the slow ones (bvh-roundtrip, bvhio-fk, fbx-roundtrip) are
hash-checked blocks, stored runs rewritten with ``python tools/docblocks.py
write NAME``.
"""

import contextlib
import io as text_io
import json
import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from stepcli import api, io  # noqa: E402
from stepcli.body import com, contacts, kinematics  # noqa: E402
from stepcli.io import bvh  # noqa: E402
from tools.docblocks import unavailable  # noqa: E402

MOCAP = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap"))
SAMPLES = ROOT / "sample_bvh"
CMU_A, CMU_B = SAMPLES / "cmu_131_01_start.bvh", SAMPLES / "cmu_131_01_end.bvh"
# Four steps forward from the end of the CMU sample (docs/viewing.md; tests/test_view.py takes the same).
FOUR_STEPS = "L:4.21,-28.89;R:0.89,-25.90;L:2.12,-20.64;R:-0.15,-21.77"
# The clips whose steps were read off by hand (tests/test_contacts.py holds those frames).
HAND_CHECKED = ("lafan1/obstacles4_subject4_smallSteps.bvh", "lafan1/pushAndStumble1_subject5_side.bvh",
                "lafan1/fallAndGetUp1_subject5_sidesteps.bvh", "bandai/dataset-1_guide_active_001.bvh",
                "cmu/131_01.bvh")
# Quiet standing, one or two clips per source (docs/com.md; tests/test_com.py checks the same clips).
STANDING = ("lafan1/pushAndFall1_subject4_stand.bvh", "lafan1/pushAndStumble1_subject5_side.bvh",
            "bandai/dataset-1_guide_active_001.bvh", "cmu/131_01.bvh", "reactidle/013_acted.bvh")
# de Leva's mean male stature over his hip-to-ankle length (1741 / (422.2 + 440.3) mm):
# a stature estimate for skeletons whose head joint is not the top of the head.
STATURE_PER_LEG = 1741.0 / (422.2 + 440.3)
# The smallest clip of each source (bvhio's hierarchy reader takes about a second per megabyte).
ONE_PER_SOURCE = ("lafan1/fallAndGetUp1_subject5_sidesteps.bvh", "bandai/dataset-2_raise-up-both-hands_normal_001.bvh",
                  "cmu/131_01.bvh", "reactidle/003_genuine.bvh")
BVHIO_FRAMES = 12
FBX_ROUND_TRIPS = ("lafan1/push1_subject2.bvh", "bandai/dataset-1_bow_active_001.bvh", "cmu/131_01.bvh")
FBX_FIXTURE = ROOT / "tests" / "data" / "fbx" / "cmu_131_01_60f_blender.fbx"
CM_PER_UNIT = {"lafan1": 1.0, "bandai": 1.0, "cmu": 5.644}  # the unit_scale an FBX of each source is written with

FIGURES = {}


def figure(name):
    """Register a function printing nothing and returning block ``name``'s body."""
    def register(fn):
        FIGURES[name] = fn
        return fn
    return register


def capture(relative: str) -> Path:
    path = MOCAP / relative
    if not path.exists():
        unavailable(f"shared captures not found ({path}); set STEPCLI_MOCAP or add ../shared/mocap")
    return path


def captures() -> list:
    found = sorted(MOCAP.glob("*/*.bvh")) if MOCAP.exists() else []
    if not found:
        unavailable(f"shared captures not found at {MOCAP}")
    return found


def cli(argv, cwd=None) -> tuple:
    """``stepcli ARGV`` run in this process from ``cwd``: (exit code, stdout, stderr)."""
    from stepcli.cli import main

    out, err, saved = text_io.StringIO(), text_io.StringIO(), os.getcwd()
    try:
        os.chdir(cwd or saved)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([str(a) for a in argv])
    finally:
        os.chdir(saved)
    return code, out.getvalue(), err.getvalue()


def succeed(argv, cwd=None) -> str:
    """What ``stepcli ARGV`` prints on stdout; it must end with exit 0 or 1 (a diff that differs)."""
    code, out, err = cli(argv, cwd)
    if code not in (0, 1):
        raise RuntimeError(f"stepcli {' '.join(map(str, argv))}: exit {code}: {err.strip()}")
    return out


def table(header, rows) -> list:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c) for c in row) + " |" for row in rows)]


# ---- docs/viewing.md ---------------------------------------------------------------------------

@figure("viewing-sizes")
def viewing_sizes() -> str:
    from stepcli import view

    def kb10(n_bytes):  # to the nearest 10 KB, so a footprint more or less does not change the docs
        return f"{int(round(n_bytes / 1024 / 10)) * 10} KB"

    def frames(page):
        data = json.loads(re.search(r'<script id="stepcli-data" type="application/json">(.*?)</script>', page, re.S)[1])
        return " + ".join(str(c["frames"]) for c in data["clips"])

    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        succeed(["transition", CMU_A, CMU_B, "--duration", "0.8", "-o", t / "t.bvh", "--report", t / "t.json",
             "--view", t / "t.html", "--quiet"])
        succeed(["steps", CMU_A, "--footprints", FOUR_STEPS, "-o", t / "s.bvh", "--report", t / "s.json",
             "--view", t / "s.html", "--quiet"])
        pages = [(t / name).read_text(encoding="utf-8") for name in ("t.html", "s.html")]
    size = [len(p.encode("utf-8")) for p in pages]
    library = len(json.dumps(view.import_map()).encode("utf-8"))
    return "\n".join(table(("page", "frames", "size"), [
        ("`transition --view`, CMU sample, 0.8 s, with the naive blend", frames(pages[0]), kb10(size[0])),
        ("`steps --view`, four steps, with the naive blend", frames(pages[1]), kb10(size[1])),
        ("of which three.js and OrbitControls (base64 in the import map)", "", kb10(library))]))


# ---- docs/com.md --------------------------------------------------------------------------------

@figure("com-table")
def com_table() -> str:
    def pct(x):
        return f"{100 * x:.2f} %"

    names = {"trunk": "trunk (whole)", "trunk_sjc": "trunk (whole)"}
    rows = []
    for seg, row in com.DE_LEVA.items():
        first, second = row["landmarks"].split(" - ")
        mass = [f"{m:.2f}" for m in row["mass"]] if "mass" in row else ["-", "-"]
        if "com_from_vertex" in row:
            at = [f"{pct(1 - row['com_from_vertex'][0])} ({pct(row['com_from_vertex'][0])} from vertex)",
                  pct(1 - row["com_from_vertex"][1])]
        else:
            at = [pct(c) for c in row["com"]] if "com" in row else ["-", "-"]
        length = " / ".join(f"{v:.1f}" for v in row["length"]) if "length" in row else ""
        rows.append((names.get(seg, seg.replace("_", " ")), f"{first} - {second}", *mass, *at, length))
    lines = table(("segment", "landmarks (first - second)", "mass % male", "mass % female", "COM from first, male",
                   "female", "length mm m / f"), rows)
    parts = ["head", "trunk"] + [s for s in ("upper_arm", "forearm", "hand", "thigh", "shank", "foot") for _ in (0, 1)]
    totals = [sum(com.table(sex)[p]["mass"] for p in parts) for sex in ("male", "female")]
    return "\n".join(lines + ["", f"Masses sum to {totals[0]:.2f} % (male) and {totals[1]:.2f} % (female); the model "
                                  "divides by the sum."])


def standing_com(motion, body) -> tuple:
    """Quiet standing in ``motion``: (frames in double stance with both feet still, the share of
    them whose COM floor projection lies in the feet's support polygon, and per frame the COM's
    height over the floor divided by a stature estimate of STATURE_PER_LEG leg lengths)."""
    from scipy.spatial import Delaunay

    rot, pos = kinematics.motion_forward(motion)
    sites = kinematics.end_site_positions(motion, rot, pos)
    foot = []  # each foot's ankle, toe joint and any End Site of the two
    for leg in body.legs.values():
        foot.append(pos[:, leg.ankle])
        for j in (leg.ankle, leg.toe):
            if j is not None:
                foot.append(pos[:, j])
                if j in sites:
                    foot.append(sites[j])
    foot = np.stack(foot, axis=1)
    points = contacts.foot_points(motion, body)
    both = contacts.double_stance(contacts.foot_contacts(motion, body, points))
    still = np.all([np.all(contacts.speeds(p, motion.frame_time) < 0.1 * body.leg_length, axis=1)
                    for p in points.values()], axis=0)
    frames = np.flatnonzero(both & still)
    c = com.positions(motion, body)
    inside = [Delaunay(body.ground(foot[i])).find_simplex(body.ground(c[i])) >= 0 for i in frames]
    floor = np.percentile(foot[..., body.up_axis], 2)
    ratio = (c[frames, body.up_axis] - floor) / (STATURE_PER_LEG * body.leg_length)
    return frames, float(np.mean(inside)), ratio


@figure("com-standing")
def com_standing() -> str:
    rows = []
    for relative in STANDING:
        motion = io.load(capture(relative))
        frames, inside, ratio = standing_com(motion, api.body_of(motion))
        rows.append((relative, len(frames), f"{100 * inside:.0f} %", f"{ratio.min():.2f}-{ratio.max():.2f}"))
    return "\n".join(table(("clip", "still double-stance frames", "COM over the support polygon",
                            "COM height / (2.02 leg lengths)"), rows))


# The sample transitions of `make demo` (CMU: a long step out of a walk, also given more time;
# ReActIdle: a small weight-shift step), with --duration (None: the default).
DEMO_STEPS = (("CMU sample", CMU_A, CMU_B, None), ("CMU sample", CMU_A, CMU_B, 1.2),
              ("CMU sample", CMU_A, CMU_B, 1.6), ("CMU sample", CMU_A, CMU_B, 2.0),
              ("ReActIdle sample", SAMPLES / "reactidle_000_a.bvh", SAMPLES / "reactidle_000_b.bvh", None))


@figure("pendulum-cop")
def pendulum_cop() -> str:
    rows = []
    for name, a_path, b_path, duration in DEMO_STEPS:
        _, rep = api.transition(io.load(a_path), io.load(b_path), db=None, duration=duration)
        chosen, scale = rep["chosen"], rep["units"]["metres_per_unit"]
        up = "xyz".index(rep["units"]["up_axis"])
        support = np.delete(np.asarray(chosen["support_position"], float), up)
        time = np.asarray(rep["per_frame"]["time"])
        swing = (time >= chosen["timings"]["t1"]) & (time <= chosen["timings"]["t2"])
        model = chosen["com_model"]
        far = [float(np.linalg.norm(np.asarray(model[key], float)[swing] - support, axis=-1).max()) * scale
               for key in ("cop", "cop_plan")]
        com = np.asarray(rep["per_frame"]["desired_com"], float) * scale
        rows.append((name, f"{chosen['foot_model']['distance'] * scale:.2f} m", f"{chosen['duration']:.2f} s",
                     f"{chosen['timings']['t2'] - chosen['timings']['t1']:.2f} s",
                     f"{np.linalg.norm(com[-1] - com[0]):.2f} m", f"{far[1]:.2f} m", f"{far[0]:.2f} m"))
    return "\n".join(table(("transition", "step", "duration", "swing", "COM travel",
                            "schedule's CoP from the support ankle, swing", "CoP the path needs, swing"), rows))


# ---- docs/concat.md -----------------------------------------------------------------------------

SIDEWAYS_M = 0.12  # the target moved this far across the support foot, out and in (tests/test_concat.py)


def _joined_seam(a, b, body, side, target, model) -> tuple:
    """(largest excess of a joint's move in a frame over 1.5 x B's own + 5 mm, metres; the stepping
    ankle's largest stray from the target beyond B's own drift while B keeps it down, metres), for the
    --concat clip and for B joined as placed (the join before issue 21): two pairs."""
    from stepcli import concat
    from stepcli.step import stages

    motion, rep = api.transition(a, b, body=body, stepping_foot=side, target=tuple(target), model=model, db=None)
    joined = api.joined(a, b, motion, rep, body)
    p = rep["chosen"]["placement"]
    placed = stages.place(b, body, np.radians(p["yaw_deg"]), np.asarray(p["pivot"]),
                                   np.asarray(p["destination"]))
    old = concat.concatenate(a, a.num_frames - 1, motion, placed.frames(slice(1, None)))
    last, second = a.num_frames - 1 + motion.num_frames - 1, int(round(1.0 / b.frame_time))
    _, own = kinematics.motion_forward(b)
    moves = lambda pos: np.linalg.norm(np.diff(pos[:second + 1], axis=0), axis=-1).max(axis=0)  # noqa: E731
    allowed = 1.5 * moves(own) + 0.005 / body.metres_per_unit
    down = contacts.foot_contacts(b, body, heel_strikes=True)[side]
    held = int(np.argmin(down)) if not down.all() else len(down)
    ankle = body.legs[side].ankle
    drift = np.linalg.norm(own[:held, ankle] - own[0, ankle], axis=-1)
    out = []
    for clip in (joined, old):
        _, pos = kinematics.forward(a.skeleton.parents, clip.rotations[last:], clip.translations[last:])
        away = np.linalg.norm(pos[:held, ankle] - pos[0, ankle], axis=-1)
        out.append((float((moves(pos) - allowed).max()) * body.metres_per_unit,
                    float((away - drift).max(initial=0.0)) * body.metres_per_unit))
    return out


@figure("concat-carry")
def concat_carry() -> str:
    from stepcli.errors import StepcliError
    from stepcli.research import cases as case_set
    from stepcli.research import fit
    from stepcli.step import database

    clips = case_set.load(p for p in captures() if p.parent.name in ("lafan1", "reactidle", "cmu"))
    steps = case_set.all_cases(clips)
    models = {"lafan1": "fitted",  # the shipped parameters: fitted on CMU and ReActIdle
              "reactidle": fit.held_out("reactidle", steps)}  # fitted on every other source
    rows = []
    groups = [("lafan1", [c for c in clips if c.source.startswith("lafan1/")])] + [
        (c.source, [c]) for c in clips if c.source.startswith("reactidle/") and case_set.cases_of(c)]
    for name, members in groups:
        model = models[name.split("/")[0]]
        results = []
        for clip in members:
            for case in case_set.cases_of(clip):
                i, j = case_set.window(case, "b")
                a, b = clip.motion.frames(slice(0, i + 1)), clip.motion.frames(slice(j, None))
                _, rep = api.transition(a, b, body=clip.body, stepping_foot=case.side, model=model, db=None)
                wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[-1], a.translations[-1])
                _, _, left = database.support_frame(clip.body, wrot, wpos, case.support, a.skeleton)
                out = 1.0 if case.side == "left" else -1.0
                for way in (1.0, -1.0):
                    target = clip.body.ground(np.asarray(rep["chosen"]["target"], float)
                                              + way * out * SIDEWAYS_M / clip.body.metres_per_unit * left)
                    try:
                        results.append((clip.source, *_joined_seam(a, b, clip.body, case.side, target, model)))
                    except StepcliError:  # the moved target lies beyond one step: several are planned
                        continue
        for label, k in (("carried (--concat)", 1), ("joined as placed (before)", 2)):
            within = [r for r in results if r[k][0] <= 0.0]
            rows.append((name, label, len(results), f"{len(within)} ({100 * len(within) / len(results):.0f} %)",
                         f"{100 * max(r[k][0] for r in results):.1f} cm",
                         f"{100 * max(r[k][1] for r in results):.1f} cm"))
    return "\n".join(table(("held-out steps", "B", "transitions", "no joint beyond 1.5 x B's own + 5 mm",
                            "worst excess", "stepping foot's worst stray beyond B's drift"), rows))


# ---- docs/contacts.md ---------------------------------------------------------------------------

@figure("contacts-steps")
def contacts_steps() -> str:
    rows = []
    for relative in HAND_CHECKED:
        motion = io.load(capture(relative))
        body = api.body_of(motion)
        cm = 100 * body.metres_per_unit
        for heel, kind in ((True, "heel strikes"), (False, "settled")):
            steps = contacts.find_steps(motion, body, heel_strikes=heel)
            rows.append((relative, f"{motion.fps:.0f}", kind, len(steps), ", ".join(
                f"{s.side[0].upper()} {s.lift_off}-{s.landing} ({s.distance * cm:.0f} cm"
                f"{', from rest' if s.from_rest else ''})" for s in steps)))
    return "\n".join(table(("clip", "fps", "landings", "steps", "foot, lift-off-landing frames (distance)"), rows))


CORPUS = MOCAP.parent / "corpus" / "bvh"  # real files from other tools (read only; tests/test_contacts.py)
# Walks and a run: the shared captures' and two of the corpus's (PyMO's, Blender-exported jogging).
WALKS = (MOCAP / "bandai/dataset-2_walk_normal_001.bvh", MOCAP / "lafan1/push1_subject2_walk.bvh",
         MOCAP / "cmu/131_02.bvh", CORPUS / "pymo_AV_8Walk_Meredith_xyz.bvh", CORPUS / "beeveeh_0005_Jogging001_crlf.bvh")


@figure("contacts-walks")
def contacts_walks() -> str:
    rows = []
    for path in WALKS:
        if not path.exists():
            unavailable(f"{path} not found; set STEPCLI_MOCAP or add ../shared")
        motion = io.load(path)
        body = api.body_of(motion)
        feet = contacts.foot_contacts(motion, body, heel_strikes=True)
        steps = contacts.find_steps(motion, body, feet)
        span = slice(steps[0].stance_before[0], steps[-1].stance_after[1]) if steps else slice(0, motion.num_frames)
        flights = len(contacts.runs(~(feet["left"] | feet["right"])[span]))
        rows.append((f"{path.parent.name}/{path.name}", f"{motion.fps:.0f}",
                     f"{100 * np.mean(contacts.double_stance(feet)):.0f} %", len(steps), flights))
    return "\n".join(table(("clip", "fps", "double stance", "steps", "flights"), rows))


@figure("contacts-from-rest")
def contacts_from_rest() -> str:
    counts = {}
    for path in captures():
        motion = io.load(path)
        body = api.body_of(motion)
        steps = contacts.find_steps(motion, body)
        c = counts.setdefault(path.parent.name, [0, 0, 0, 0])
        c[0] += 1
        c[1] += len(steps)
        c[2] += sum(s.from_rest for s in steps)
        c[3] += sum(s.from_rest and s.distance * body.metres_per_unit >= 0.1 for s in steps)
    return "\n".join(table(("source", "steps", "from rest", "from rest, >= 10 cm"),
                           [(f"{source} ({c[0]} clips)", *c[1:]) for source, c in sorted(counts.items())]))


# ---- docs/skeletons.md --------------------------------------------------------------------------

@figure("capture-units")
def capture_units() -> str:
    rows = []
    for source in sorted({p.parent.name for p in captures()}):
        first = sorted((MOCAP / source).glob("*.bvh"))[0]
        body = api.body_of(io.load(first))
        rows.append((source, f"`{first.name}`", body.unit, f"{body.metres_per_unit:.4g}", "XYZ"[body.up_axis],
                     f"{body.leg_length * body.metres_per_unit:.3f} m"))
    return "\n".join(table(("source", "first clip", "unit found", "metres per unit", "up", "leg (hip to ankle)"), rows))


# ---- docs/diff.md -------------------------------------------------------------------------------

@figure("diff-example")
def diff_example() -> str:
    from dataclasses import replace

    from stepcli.body import quat

    old = bvh.read(CMU_B).frames(slice(0, 120))
    j = old.skeleton.index("LeftKnee")
    hint = old.euler_hint.copy()
    hint[:, j, 0] += 0.5  # the first angle of the knee's rotation order: a turn of exactly 0.5 degrees
    rotations = old.rotations.copy()
    rotations[:, j] = quat.from_euler(old.skeleton.rotation_order(j), hint[:, j])
    new = replace(old, rotations=rotations, euler_hint=hint)
    with tempfile.TemporaryDirectory() as tmp:
        bvh.write(old, Path(tmp) / "old.bvh")
        bvh.write(new, Path(tmp) / "new.bvh")
        out = succeed(["diff", "old.bvh", "new.bvh", "--tol-rot", "0.1"], cwd=tmp)
    return "\n".join(["```", "$ stepcli diff old.bvh new.bvh --tol-rot 0.1      # the first 120 frames of the CMU sample B, "
                      "LeftKnee turned by 0.5 degrees in new.bvh", out.rstrip("\n"), "```"])


@figure("diff-rewrite")
def diff_rewrite() -> str:
    from stepcli import diff

    rows = []
    for source in sorted({p.parent.name for p in captures()}):
        first = sorted((MOCAP / source).glob("*.bvh"))[0]
        motion = bvh.read(first)
        result = diff.compare(motion, bvh.parse(bvh.format_bvh(motion), "again"))
        rows.append((f"{source}/{first.name}", motion.num_frames, f"{result['position']['max']:.3g}",
                     f"{result['rotation']['max']:.3g}"))
    return "\n".join(table(("clip, read, written and read again", "frames", "position max (file units)",
                            "rotation max (degrees)"), rows))


# ---- docs/reliability.md ----------------------------------------------------------------------

@figure("reach-miss")
def reach_miss() -> str:
    a, b = "pushAndStumble1_subject5_stumble.bvh", "fallAndGetUp2_subject2.bvh"
    argv = ["transition", a, b, "--from-frame", "771", "--to-frame", "3794", "--stepping-foot", "left",
            "--duration", "1.082", "--model", "paper", "--no-db", "--foot", "176.5977,-265.6478", "-o", "out.bvh"]
    with tempfile.TemporaryDirectory() as tmp:  # the clips linked in, so the output could only land here
        for name in (a, b):
            (Path(tmp) / name).symlink_to(capture(f"lafan1/{name}"))
        code, _, err = cli(argv, cwd=tmp)
        written = sorted(p.name for p in Path(tmp).iterdir() if p.name not in (a, b))
    command = " ".join(["$ stepcli", *argv[:7]]) + " \\\n    " + " ".join(argv[7:])
    return "\n".join(["```", command, err.rstrip("\n"), "$ echo $?; ls out.bvh", str(code),
                      "out.bvh" if written else "ls: cannot access 'out.bvh': No such file or directory", "```"])


# ---- docs/bvh.md (hash-checked: seconds of work) ------------------------------------------------

@figure("bvh-roundtrip")
def bvh_roundtrip() -> str:
    clips = frames = 0
    channel = offset = 0.0
    same = True
    for path in captures():
        motion = bvh.read(path)
        again = bvh.parse(bvh.format_bvh(motion), "again")
        a, b = motion.skeleton, again.skeleton
        clips, frames = clips + 1, frames + motion.num_frames
        channel = max(channel, float(np.abs(bvh.channel_values(again) - bvh.channel_values(motion)).max()))
        offset = max(offset, float(np.abs(a.offsets - b.offsets).max()))
        for e, f in zip(a.end_sites, b.end_sites):
            same &= (e is None) == (f is None)
            offset = offset if e is None or f is None else max(offset, float(np.abs(e - f).max()))
        same &= (a.names == b.names and a.channels == b.channels and np.array_equal(a.parents, b.parents)
                 and again.frame_time == motion.frame_time)
    return (f"Measured on all {clips} shared captures ({frames:,} frames): read → write → read changes no channel "
            f"value by more than {channel:.2g} and no offset or End Site by more than {offset:.2g}; frame times, "
            f"names, parents, channel layouts and End Sites are {'identical' if same else 'NOT all identical'}.")


@figure("bvhio-fk")
def bvhio_fk() -> str:
    import bvhio
    from importlib.metadata import version

    rows = []
    for relative in ONE_PER_SOURCE:
        path = capture(relative)
        motion = bvh.read(path)
        body = api.body_of(motion)
        _, ours = kinematics.motion_forward(motion)
        root = bvhio.readAsHierarchy(str(path))
        joints = [j for j, _, _ in root.layout()]
        worst = 0.0
        for f in np.linspace(0, motion.num_frames - 1, BVHIO_FRAMES).round().astype(int):
            root.loadPose(int(f))
            worst = max(worst, float(np.abs(np.array([tuple(j.PositionWorld) for j in joints]) - ours[f]).max()))
        rows.append((relative, body.unit, f"{worst:.2g}", f"{worst * body.metres_per_unit * 100:.2g}"))
    return "\n".join([f"bvhio {version('bvhio')}, {BVHIO_FRAMES} frames of each clip, evenly spread:", "",
                      *table(("clip", "file unit", "largest world-position difference, file units", "in cm"), rows)])


# ---- docs/fbx.md (hash-checked: needs the fbx extra, seconds of work) ---------------------------

@figure("fbx-roundtrip")
def fbx_roundtrip() -> str:
    import importlib.util

    if importlib.util.find_spec("pufbx") is None:
        unavailable("pufbx not installed (make fbx): FBX files cannot be read")
    from stepcli.io import fbx, fbx_writer

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for relative in FBX_ROUND_TRIPS:
            source = bvh.read(capture(relative))
            cm = CM_PER_UNIT[relative.split("/")[0]]
            fbx.write(source, Path(tmp) / "clip.fbx", unit_scale=cm)
            io.save(io.load(Path(tmp) / "clip.fbx"), Path(tmp) / "again.bvh")
            again = bvh.read(Path(tmp) / "again.bvh")
            same = (again.num_frames == source.num_frames and again.skeleton.names == source.skeleton.names
                    and again.skeleton.channels == source.skeleton.channels)
            world = float(np.abs(kinematics.motion_forward(again)[1] - kinematics.motion_forward(source)[1]).max())
            values = float(np.abs(bvh.channel_values(again) - bvh.channel_values(source)).max())
            rows.append((f"{relative} ({source.num_frames:,} frames, {source.frame_time:g} s)",
                         f"{fbx_writer.frame_rate(source.frame_time)[0]:g} fps, {'same' if same else 'DIFFERENT'}",
                         f"{world * cm:.2g} cm ({world:.2g} units)", f"{values:.2g}"))
    motion = fbx.read(FBX_FIXTURE)
    source = bvh.read(capture("cmu/131_01.bvh")).frames(slice(0, motion.num_frames))
    order = [source.skeleton.names.index(n) for n in motion.skeleton.names]
    world = float(np.abs(kinematics.motion_forward(motion)[1] - kinematics.motion_forward(source)[1][:, order]).max())
    rows.append((f"Blender's FBX of cmu/131_01 (`{FBX_FIXTURE.name}`, read)", f"{motion.fps:g} fps",
                 f"{world * CM_PER_UNIT['cmu']:.2g} cm ({world:.2g} units)", ""))
    return "\n".join(table(("BVH → FBX → BVH through ufbx", "rate; frames, names, channels",
                            "world joint positions, largest difference", "BVH channel values, largest difference"),
                           rows))


# ---- docs/database.md ---------------------------------------------------------------------------

@figure("database-bundled")
def database_bundled() -> str:
    folder = api.default_database()
    size = sum(f.stat().st_size for f in Path(folder).iterdir() if f.is_file())
    return "\n".join(["```", f"$ stepcli db stats    # the bundled database, {size / 1e6:.2f} MB",
                      succeed(["db", "stats"]).rstrip().replace(str(folder), "stepcli/data/steps"), "```"])


@figure("database-all")
def database_all() -> str:
    sources = sorted({path.parent for path in captures()})
    with tempfile.TemporaryDirectory() as tmp:
        succeed(["db", "build", *sources, "-o", Path(tmp) / "all", "--mirror", "--quiet"])
        stats = succeed(["db", "stats", Path(tmp) / "all"]).rstrip().replace(str(Path(tmp) / "all"), "out/db_all")
    return "\n".join(["```", "$ stepcli db build ../shared/mocap/* -o out/db_all --mirror && stepcli db stats out/db_all",
                      stats, "```"])


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] not in FIGURES:
        print("tools/docfigures.py NAME, NAME one of: " + ", ".join(FIGURES), file=sys.stderr)
        sys.exit(2)
    print(FIGURES[sys.argv[1]]())
