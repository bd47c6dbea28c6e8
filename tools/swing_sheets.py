"""Contact sheets of held-out steps: each captured step above stepcli's and the naive blend's, legs view.

    .venv/bin/python tools/swing_sheets.py [GROUP] [-o PNG] [--steps N] [--protocol a|b]

GROUP is a group of the shared captures (default ``reactidle``, whose licence lets the picture
sit in docs/; LAFAN1's and Bandai's may be drawn locally, ``-o out/...``, never committed).
The model is fitted on every other group (the evaluation's fold, docs/results.md) and the
steps are the group's captured steps between stances at N evenly spaced places in their
order (not chosen by looking): for each, the capture's window (protocol b by default), the
transition stepcli makes between the same A and B with the same duration, and the naive
blend, drawn by ``stepcli sheet --view legs``, three steps a sheet; it prints which steps
they are. ``make docs`` writes docs/results_swing_1.png and _2.png. Exits 75 without the captures.
"""

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
MOCAP = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap"))
UNAVAILABLE = 75
STEPS_PER_SHEET = 3


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("group", nargs="?", default="reactidle")
    parser.add_argument("-o", "--output", default=str(ROOT / "docs" / "results_swing.png"),
                        help="PNG path: the sheets get _1, _2, ... before the extension")
    parser.add_argument("--steps", type=int, default=6)
    parser.add_argument("--protocol", choices=("a", "b"), default="b")
    args = parser.parse_args(argv)
    paths = sorted(MOCAP.glob("*/*.bvh"))
    if not paths:
        print(f"swing_sheets: no shared captures in {MOCAP}", file=sys.stderr)
        return UNAVAILABLE

    from stepcli import api, io
    from stepcli.research import baselines, cases as case_set, fit

    clips = case_set.load(paths)
    cases = case_set.all_cases(clips)
    held = [c for c in cases if c.clip.group == args.group]
    if not held:
        print(f"swing_sheets: no captured steps in group {args.group!r}", file=sys.stderr)
        return 2
    model = fit.held_out(args.group, cases)
    chosen = [held[k] for k in np.unique(np.linspace(0, len(held) - 1, args.steps).round().astype(int))]
    stem, ext = os.path.splitext(args.output)
    with tempfile.TemporaryDirectory() as work:
        for sheet, first in enumerate(range(0, len(chosen), STEPS_PER_SHEET)):
            files = []
            for k, case in enumerate(chosen[first:first + STEPS_PER_SHEET], start=first + 1):
                motion, body = case.clip.motion, case.clip.body
                i, j = case_set.window(case, args.protocol)
                a, b = motion.frames(slice(0, i + 1)), motion.frames(slice(j, None))
                ours, _ = api.transition(a, b, duration=(j - i) * motion.frame_time, model=model, body=body)
                naive, window = baselines.naive_in_place(a, b, j - i + 1)
                name = f"step{k}"
                print(f"step {k}: {case.name} ({case.side} foot, {case.distance:.2f} leg lengths)")
                for label, clip in (("capture", motion.frames(slice(i, j + 1))), ("stepcli", ours),
                                    ("naive", naive.frames(slice(window[0], window[1] + 1)))):
                    files.append(os.path.join(work, f"{name}_{label}.bvh"))
                    io.save(clip, files[-1])
            output = f"{stem}_{sheet + 1}{ext}"
            api.sheet_files(files, output, frames=10, view="legs",
                            title=f"held-out {args.group} steps (model fitted without it), protocol ({args.protocol}): "
                                  "the capture, stepcli, the naive blend")
            print(f"{output}: {len(files) // 3} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
