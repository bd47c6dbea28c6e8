"""Digests of a fixed set of transitions on the shared captures, to show a refactor changes no output.

    python tools/transition_digests.py [MOCAP] > before.txt   # on the old code
    python tools/transition_digests.py [MOCAP] > after.txt    # on the new code
    diff before.txt after.txt                                   # empty: byte-identical

For every shared capture, up to two from-rest steps (body.contacts.find_steps) give a same-take
transition (A = B = the clip, I before lift-off, J after landing); each runs with the bundled
database, without one, with the paper model and as the naive blend, and one pair per source steps
across takes; one footprint sequence per source runs through ``api.steps``. Each line is a case and
the SHA-256 of its BVH text and of its JSON report. Only the public ``api`` and ``io`` are used, so
the script runs unchanged on both sides of a refactor.
"""

import functools
import glob
import hashlib
import os
import sys

from stepcli import api, io, report
from stepcli.body import contacts, kinematics
from stepcli.errors import StepcliError
from stepcli.io import bvh

VARIANTS = (
    ("db", {"db": "bundled"}),
    ("no-db", {}),
    ("paper", {"model": "paper"}),
    ("blend", {"method": "blend"}),
)


def digest(motion, rep) -> str:
    clip = hashlib.sha256(bvh.format_bvh(motion).encode()).hexdigest()[:16]
    text = hashlib.sha256(report.dumps(rep).encode()).hexdigest()[:16]
    return f"{clip} {text}"


def run(label, fn) -> str:
    try:
        return f"{label}: {digest(*fn())}"
    except StepcliError as e:
        return f"{label}: error {e}"


def cases(mocap: str):
    """(label, function returning (Motion, report)) for every case, in order."""
    bundled = api.default_database()
    for source in sorted(glob.glob(os.path.join(mocap, "*"))):
        files = sorted(glob.glob(os.path.join(source, "*.bvh")))
        loaded = []
        for path in files:
            motion = io.load(path)
            body = api.body_of(motion)
            steps = [s for s in contacts.find_steps(motion, body) if s.from_rest][:2]
            loaded.append((path, motion, body, steps))
            name = os.path.relpath(path, mocap)
            for step in steps:
                i, j = step.stance_before[1] - 1, step.stance_after[0]
                for tag, options in VARIANTS:
                    options = {**options, "db": bundled if options.get("db") else None}
                    yield f"{name}@{i}-{j} {tag}", functools.partial(
                        api.transition, motion, motion, from_frame=i, to_frame=j, stepping_foot=step.side,
                        body=body, **options)
        with_steps = [c for c in loaded if c[3]]
        if len(with_steps) >= 2:
            (pa, a, body, sa), (pb, b, _, sb) = with_steps[0], with_steps[1]
            if a.skeleton.names == b.skeleton.names:
                i, j = sa[0].stance_before[1] - 1, sb[0].stance_after[0]
                yield (f"{os.path.relpath(pa, mocap)}@{i} -> {os.path.relpath(pb, mocap)}@{j}",
                       functools.partial(api.transition, a, b, from_frame=i, to_frame=j, body=body, db=None))
        if with_steps:
            path, motion, body, found = with_steps[0]
            frame = found[0].stance_before[1] - 1
            _, pos = kinematics.forward(motion.skeleton.parents, motion.rotations[frame],
                                        motion.translations[frame])
            left, right = (body.ground(pos[body.legs[s].ankle]) for s in ("left", "right"))
            step = 0.25 * body.leg_length
            prints = f"L:{left[0] + step:.6g},{left[1]:.6g};R:{right[0] + step:.6g},{right[1]:.6g}"
            yield (f"{os.path.relpath(path, mocap)}@{frame} steps {prints}",
                   lambda motion=motion, prints=prints, frame=frame, body=body:
                   api.steps(motion, prints, from_frame=frame, body=body)[:2])


def main(mocap: str) -> int:
    for label, fn in cases(mocap):
        print(run(label, fn), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else os.path.join("..", "shared", "mocap")))
