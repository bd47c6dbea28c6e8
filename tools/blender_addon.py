"""The Blender extension against the command line, in headless Blender (tests/test_blender_addon.py, docs/blender.md).

Usage: python tools/blender_addon.py [--figure PNG]   (after make blender; prints docs/blender.md's table)

A case is two cuts of captures, imported with Blender's BVH importer into actions A and B of one
armature (tools/blender/addon_session.py prepare, which also exports them as BVH with Blender's
exporter). The command line runs on those BVH files: once to learn where B puts the stepping foot,
then with the target moved sideways from there, ``--concat``. The extension, installed from its
zip, runs the operator with the 3D cursor on that target (addon_session.py run). Measured: the
step action's bone heads against the command line's transition, the NLA track's against its
``--concat`` clip (metres, every frame and bone), and the seam check where B starts on what the
track plays (stepcli.concat.seam_check). ``--figure`` draws the first case's NLA track from the
data (docs/blender.md says why not a screenshot of Blender's editor).
"""

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from stepcli import api, concat, io  # noqa: E402
from stepcli.body import kinematics  # noqa: E402
from stepcli.body.motion import Motion, Skeleton  # noqa: E402
from stepcli.cli import main as cli_main  # noqa: E402
from stepcli.step import database  # noqa: E402
from tools import blender_extension  # noqa: E402

# Blender's python: make blender's bpy 5.0.1, or another (a venv with bpy==4.2.0) named by STEPCLI_BLENDER_PYTHON.
BLENDER_PYTHON = Path(os.environ.get("STEPCLI_BLENDER_PYTHON", ROOT / ".venv-blender" / "bin" / "python"))
SESSION = ROOT / "tools" / "blender" / "addon_session.py"
MOCAP = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap"))
DURATION = 0.8
UNAVAILABLE = 75


@dataclass(frozen=True)
class Case:
    """Two cuts (scene frames, first and last, None: all) of BVH captures, imported at ``scale``
    (metres per file unit, so Blender's units are metres), the target ``sideways_m`` to the left
    of the support foot from where B puts the stepping foot."""

    name: str
    a: Path
    a_frames: tuple | None
    b: Path
    b_frames: tuple | None
    scale: float
    sideways_m: float


# CMU 131_01 (the bundled sample; its unit is 1/0.45 inch), and a LAFAN1 slow walk cut in the
# double stances around its longest step (stepcli.research.cases: lift-off at 58, landing at 74).
SAMPLE = Case("sample_bvh/cmu_131_01 start, end", ROOT / "sample_bvh" / "cmu_131_01_start.bvh", None,
              ROOT / "sample_bvh" / "cmu_131_01_end.bvh", None, 0.05644, 0.12)
LAFAN1 = Case("lafan1/multipleActions1_subject4_slowWalk 1-57, 74-159",
              MOCAP / "lafan1" / "multipleActions1_subject4_slowWalk.bvh", (1, 57),
              MOCAP / "lafan1" / "multipleActions1_subject4_slowWalk.bvh", (74, 159), 0.01, 0.12)


def blender(*args, env=None) -> str:
    """Run addon_session.py in Blender's python; its standard output; RuntimeError with its last lines."""
    done = subprocess.run([str(BLENDER_PYTHON), str(SESSION), *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=600)
    if done.returncode:
        raise RuntimeError(f"addon_session.py {args[0]} failed: {(done.stdout + done.stderr)[-3000:]}")
    return done.stdout


def session(case: Case, work: Path, extension: Path | None = None) -> dict:
    """Everything a case gives: {"cuts", "cli" (the --concat clip's Motion, report and body),
    "target", "b_target" (where B puts the stepping foot), "blender" (addon_session.py run's dump),
    "stdout" (what Blender printed)}."""
    work.mkdir(parents=True, exist_ok=True)
    extension = Path(extension or blender_extension.build(work)).resolve()
    setup = {"a": str(case.a), "a_frames": case.a_frames, "b": str(case.b), "b_frames": case.b_frames,
             "scale": case.scale}
    (work / "setup.json").write_text(json.dumps(setup))
    cuts = json.loads(blender("prepare", work / "setup.json", work).strip().splitlines()[-1])
    target, foot, b_target = sideways_target(work / "a.bvh", work / "b.bvh", case.sideways_m)
    code = cli_main(["transition", str(work / "a.bvh"), str(work / "b.bvh"), "--foot", f"{target[0]!r},{target[1]!r}",
                     "--duration", str(DURATION), "--stepping-foot", foot, "--concat", "-o", str(work / "cli.bvh"),
                     "--report", str(work / "cli.json"), "--quiet"])
    if code:
        raise RuntimeError(f"stepcli transition failed (exit {code}) on {case.name}")
    clip = io.load(work / "cli.bvh")
    a = io.load(work / "a.bvh")
    body = api.body_of(a)
    request = {"frame_i": cuts["a"][1], "frame_j": cuts["b"][0], "duration": DURATION, "stepping_foot": foot,
               "cursor": [float(v) for v in body.from_ground(np.asarray(target), 0.0)]}
    (work / "request.json").write_text(json.dumps(request))
    user = work / "blender-user"  # a fresh Blender user folder: the extension is installed there
    user.mkdir(exist_ok=True)
    out = blender("run", work / "scene.blend", extension, work / "request.json", work / "blender.json",
                  env=dict(os.environ, BLENDER_USER_RESOURCES=str(user)))
    return {"cuts": cuts, "target": target, "b_target": b_target, "request": request, "stdout": out,
            "cli": {"clip": clip, "report": json.loads((work / "cli.json").read_text()), "body": body,
                    "b": io.load(work / "b.bvh")},
            "blender": json.loads((work / "blender.json").read_text())}


def sideways_target(a_path, b_path, sideways_m: float) -> tuple:
    """(floor target, stepping foot, where B puts it): where B puts the stepping foot (the command
    line's choice, no target given; (3,) in A's world), moved ``sideways_m`` metres along the support
    foot's left at A's last frame."""
    a, b = io.load(a_path), io.load(b_path)
    body = api.body_of(a)
    _, rep = api.transition(a, b, body=body, duration=DURATION, db=None)
    foot = rep["chosen"]["stepping_foot"]
    support = "right" if foot == "left" else "left"
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[-1], a.translations[-1])
    _, _, left = database.support_frame(body, wrot, wpos, support, a.skeleton)
    moved = np.asarray(rep["chosen"]["target"], float) + sideways_m / body.metres_per_unit * left
    return tuple(float(v) for v in body.ground(moved)), foot, rep["chosen"]["target"]


def measure(result: dict) -> dict:
    """The case's measures: the largest distance between Blender's and the command line's bone
    heads (metres): B as Blender plays it and as its BVH export reads, the step action, the NLA
    track; the frame counts, and the seam check where B starts on what the track plays."""
    cli, got = result["cli"], result["blender"]
    clip, rep, body = cli["clip"], cli["report"], cli["body"]
    order = [got["names"].index(n) for n in clip.skeleton.names]
    _, reference = kinematics.motion_forward(clip)
    first, count = rep["concat"]["transition_first_frame"], rep["concat"]["transition_frames"]
    step = np.asarray(got["step"]["heads"])[:, order]
    nla = np.asarray(got["nla"]["heads"])[:, order]
    metres = body.metres_per_unit
    window = int(round(concat.SEAM_WINDOW_S / clip.frame_time))
    own = np.asarray(got["b"]["heads"])[:, order]
    j = result["request"]["frame_j"] - got["b"]["first"]
    seam = concat.seam_check(nla, own, first + count - 1, j, window, clip.skeleton.names, metres)
    _, exported = kinematics.motion_forward(cli["b"])
    same = _in_memory(result)
    return {
        "export_m": _largest(own, exported) * metres,
        "memory_m": _largest(step, same[first:first + count]) * metres,
        "step_frames": (len(step), count), "nla_frames": (len(nla), clip.num_frames),
        "step_m": _largest(step, reference[first:first + count]) * metres,
        "nla_m": _largest(nla, reference) * metres,
        "seam": seam, "cli_seam": rep["concat"]["seams"]["b_start"],
    }


def _in_memory(result: dict) -> np.ndarray:
    """(F, J, 3) joints of the ``--concat`` clip stepcli.api makes from the very Motions the extension
    read from the actions (the command line's skeleton order), with the same request."""
    got, cli = result["blender"], result["cli"]
    motions = []
    for key in ("motion_a", "motion_b"):
        m = got[key]
        skeleton = Skeleton(tuple(m["names"]), np.array(m["parents"]), np.array(m["offsets"]),
                            tuple(tuple(c) for c in m["channels"]))
        motions.append(Motion(skeleton, np.array(m["rotations"]), np.array(m["translations"]), m["frame_time"]))
    a, b = motions
    request = result["request"]
    clip, _ = api.transition(a, b, from_frame=request["frame_i"] - result["cuts"]["a"][0],
                             to_frame=request["frame_j"] - result["cuts"]["b"][0], target=result["target"],
                             duration=DURATION, stepping_foot=request["stepping_foot"], concat=True, db=None)
    _, joints = kinematics.motion_forward(clip)
    return joints[:, [a.skeleton.names.index(n) for n in cli["clip"].skeleton.names]]


def _largest(ours, theirs) -> float:
    if ours.shape != theirs.shape:
        return float("inf")
    return float(np.linalg.norm(ours - theirs, axis=-1).max())


def table(rows) -> str:
    lines = ["| case | B exported as BVH vs B in Blender | step frames | step action vs `stepcli transition` | "
             "step action vs stepcli.api on the Motions read | NLA track vs `--concat` clip | "
             "where B starts: largest move in a frame (B's own) |",
             "|---|---|---|---|---|---|---|"]
    for name, m in rows:
        seam = m["seam"]
        lines.append(f"| {name} | {m['export_m']:.1e} m | {m['step_frames'][0]} | {m['step_m']:.1e} m | "
                     f"{m['memory_m']:.1e} m | {m['nla_m']:.1e} m | "
                     f"{seam['joint']} {seam['largest_move'] * 100:.2f} cm ({seam['own_largest_move'] * 100:.2f} cm)"
                     f"{'' if seam['within'] else ', beyond the check'} |")
    return "\n".join(lines)


def figure(result: dict, path) -> None:
    """The NLA track drawn from the data (its strips over scene frames, as Blender's NLA editor lays
    them out) above the largest bone move in each frame of what the track plays, beside B's own
    action's from its frame J on (the carried strip starts on B's frame J)."""
    from matplotlib.figure import Figure

    got = result["blender"]
    track = got["tracks"][0]
    heads = np.asarray(got["nla"]["heads"])
    frames = got["nla"]["first"] + np.arange(len(heads))
    moves = np.linalg.norm(np.diff(heads, axis=0), axis=-1).max(axis=1) * 100
    own = np.asarray(got["b"]["heads"])[result["request"]["frame_j"] - got["b"]["first"]:]
    own_moves = np.linalg.norm(np.diff(own, axis=0), axis=-1).max(axis=1) * 100
    b_start = track["strips"][-1]["frame_start"]
    text, back, panel = "#e0e0e0", "#303030", "#3d3d3d"
    fig = Figure(figsize=(9.6, 4.4), dpi=100, facecolor=back)
    grid = fig.add_gridspec(2, 1, height_ratios=(1, 2), hspace=0.1, left=0.1, right=0.98, top=0.9, bottom=0.11)
    top, bottom = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
    for k, strip in enumerate(track["strips"]):
        top.barh(0, strip["frame_end"] - strip["frame_start"], left=strip["frame_start"], height=0.6,
                 color=("#4d7aa6", "#c98f2e", "#4d9a6a")[k % 3], edgecolor=text, linewidth=0.8)
        top.text((strip["frame_start"] + strip["frame_end"]) / 2, 0,
                 f"{strip['name']}\nframes {strip['frame_start']:g}-{strip['frame_end']:g}",
                 ha="center", va="center", color="white", fontsize=8)
    top.set_yticks([0], [track["name"]], color=text, fontsize=9)
    top.set_title(f"NLA track of the armature after the operator (Blender {got['blender']}, headless), drawn from "
                  f"its strips", color=text, fontsize=10)
    bottom.plot(frames[1:], moves, color=text, lw=1.1, label="the track as Blender plays it")
    bottom.plot(b_start + np.arange(1, len(own)), own_moves, color="#e06060", lw=1.0, ls="--",
                label="B's own action, from its frame J")
    bottom.set_ylabel("largest bone move\nin a frame (cm)", color=text, fontsize=9)
    for strip in track["strips"][1:]:
        for ax in (top, bottom):
            ax.axvline(strip["frame_start"], color="white", lw=0.6, ls=":")
    for ax in (top, bottom):
        ax.set_facecolor(panel)
        ax.tick_params(colors=text, labelsize=8)
        ax.set_xlim(frames[0], frames[-1])
        for spine in ax.spines.values():
            spine.set_color("#808080")
    top.set_xticks([])
    bottom.set_xlabel("scene frame", color=text, fontsize=9)
    bottom.legend(loc="upper right", fontsize=8, facecolor=panel, labelcolor=text, edgecolor="#808080")
    fig.savefig(path, format="png", facecolor=back, metadata={"Software": None})


def main(argv) -> int:
    figure_path = argv[argv.index("--figure") + 1] if "--figure" in argv else None
    if not BLENDER_PYTHON.exists():
        print(f"Blender is not set up ({BLENDER_PYTHON} missing; run make blender)", file=sys.stderr)
        return UNAVAILABLE
    cases = [SAMPLE] + ([LAFAN1] if LAFAN1.a.exists() else [])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        extension = blender_extension.build(tmp)
        for k, case in enumerate(cases):
            result = session(case, Path(tmp) / f"case{k}", extension)
            rows.append((case.name, measure(result)))
            if k == 0 and figure_path is not None:
                figure(result, figure_path)
        exact = conversion(extension, Path(tmp) / "conversion")
    print(table(rows))
    print()
    print(f"Pose bones to Motion and back (addon_session.py conversion: bone rolls up to 170 degrees, a "
          f"quaternion, Euler and axis-angle bone, location keys on the root and on a loose bone): the Motion's "
          f"joints {exact['read_m']:.1e} m from Blender's bone heads, and Blender's heads playing the action "
          f"written from a changed Motion {exact['write_m']:.1e} m from its joints (Blender keeps key values in "
          f"float32).")
    return 0


def conversion(extension: Path, work: Path) -> dict:
    """addon_session.py conversion's measures, the extension installed in a fresh user folder under ``work``."""
    (work / "blender-user").mkdir(parents=True)
    blender("conversion", Path(extension).resolve(), work / "conversion.json",
            env=dict(os.environ, BLENDER_USER_RESOURCES=str(work / "blender-user")))
    return json.loads((work / "conversion.json").read_text())


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
