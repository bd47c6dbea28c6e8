"""This checkout's output and pelvis solve against an earlier commit's, on the shared captures.

    python tools/compare_solvers.py REV [MOCAP]

For every case of tools/transition_digests.py, two comparisons, in file units:

- end to end: the world joint positions of the output clip as REV's whole stepcli makes them
  (``git archive REV stepcli``, run in a child process) and as this checkout makes them;
- same inputs: REV's stepcli/step/solve.py (``git show``, loaded as a temporary module behind
  today's call interface) run on the very inputs of each of this checkout's solves, and the largest
  world position difference from this checkout's solution; with both solvers' batched evaluations
  and the largest projected COM error either left on a frame.

Then the largest differences over all cases and the evaluations in all.
"""

import json
import os
import subprocess
import sys
import tarfile
import tempfile
import types

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import transition_digests  # noqa: E402

from stepcli.body import kinematics  # noqa: E402
from stepcli.errors import StepcliError  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Today's keyword arguments of solve.solve and solve.pose_with_offset, in the old positional order.
SOLVE_ARGS = ("parents", "rotations", "translations", "body", "mover", "targets", "orientations", "com_targets",
              "com_fn", "hinges", "tolerance", "max_len")
POSE_ARGS = ("parents", "rotations", "translations", "offset", "body", "mover", "targets", "orientations",
             "max_len", "hinges", "base")


def outputs(mocap: str, spy=None):
    """{label: world joint positions of the case's output clip, or the error it raised}."""
    out = {}
    for label, fn in transition_digests.cases(mocap):
        try:
            out[label] = kinematics.motion_forward(fn()[0])[1]
        except StepcliError as e:
            out[label] = f"error: {e}"
        if spy is not None:
            spy.finish(label)
    return out


def outputs_at(rev: str, mocap: str) -> dict:
    """:func:`outputs` as REV's stepcli makes them, in a child process."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", rev, "stepcli"], cwd=ROOT, check=True, capture_output=True)
        with tarfile.open(fileobj=__import__("io").BytesIO(archive.stdout)) as tar:
            tar.extractall(tmp, filter="data")
        dump = os.path.join(tmp, "positions.npz")
        subprocess.run([sys.executable, os.path.abspath(__file__), "--dump", dump, mocap], check=True,
                       env={**os.environ, "PYTHONPATH": tmp})
        with np.load(dump) as data:
            labels = json.loads(str(data["labels"]))
            return {label: str(data[f"e{i}"]) if f"e{i}" in data else data[f"p{i}"]
                    for i, label in enumerate(labels)}


def dump(path: str, mocap: str) -> None:
    found = outputs(mocap)
    arrays = {"labels": np.array(json.dumps(list(found)))}
    for i, value in enumerate(found.values()):
        arrays[f"e{i}" if isinstance(value, str) else f"p{i}"] = np.array(value)
    np.savez(path, **arrays)


def solve_at(rev: str) -> types.ModuleType:
    """stepcli/step/solve.py as it was at ``rev``, as a module of the stepcli.step package."""
    source = subprocess.run(["git", "show", f"{rev}:stepcli/step/solve.py"], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout
    module = types.ModuleType("stepcli.step.solve_at_rev")
    module.__package__ = "stepcli.step"
    exec(compile(source, f"{rev}:stepcli/step/solve.py", "exec"), module.__dict__)
    return module


class Spy:
    """Wraps today's solve.solve: each solve's inputs are given to REV's solve too; per case,
    the largest world position difference, both evaluation counts and COM errors left."""

    def __init__(self, solve, old):
        self.solve, self.old, self.real = solve, old, solve.solve
        self.case = self.zero()
        self.cases = {}

    @staticmethod
    def zero():
        return {"difference": 0.0, "evaluations": [0, 0], "com_error": [0.0, 0.0]}

    def __call__(self, **kw):
        new = self.real(**kw)
        old = self.old.solve(*(kw[name] for name in SOLVE_ARGS))
        c = self.case
        c["difference"] = max(c["difference"], float(np.abs(new.world_pos - old["world_pos"]).max()))
        c["evaluations"] = [c["evaluations"][0] + old["evaluations"], c["evaluations"][1] + new.evaluations]
        c["com_error"] = [max(c["com_error"][0], float(old["com_error"].max())),
                          max(c["com_error"][1], float(new.com_error.max()))]
        return new

    def finish(self, label):
        self.cases[label], self.case = self.case, self.zero()


def main(rev: str, mocap: str) -> int:
    from stepcli.step import solve

    before = outputs_at(rev, mocap)
    spy = Spy(solve, solve_at(rev))
    solve.solve = spy
    try:
        after = outputs(mocap, spy)
    finally:
        solve.solve = spy.real
    worst = {"end to end": (0.0, None), "same inputs": (0.0, None)}
    evaluations = [0, 0]
    for label, new in after.items():
        old = before.get(label)
        if isinstance(new, str) or isinstance(old, str):
            print(f"{label}: {'same error' if new == old else 'DIFFERENT OUTCOME'}: {old} | {new}")
            if new != old:
                worst["end to end"] = (float("inf"), label)
            continue
        end_to_end = float(np.abs(new - old).max()) if new.shape == old.shape else float("inf")
        c = spy.cases[label]
        evaluations = [evaluations[0] + c["evaluations"][0], evaluations[1] + c["evaluations"][1]]
        print(f"{label}: end to end {end_to_end:.3g}; same inputs {c['difference']:.3g}; evaluations "
              f"{c['evaluations'][0]} -> {c['evaluations'][1]}; largest COM error left "
              f"{c['com_error'][0]:.3g} -> {c['com_error'][1]:.3g}", flush=True)
        for key, value in zip(worst, (end_to_end, c["difference"])):
            if value > worst[key][0]:
                worst[key] = (value, label)
    for key, (value, label) in worst.items():
        print(f"largest difference, {key}: {value:.3g} file units ({label})")
    print(f"solver evaluations in all: {evaluations[0]} ({rev}) -> {evaluations[1]} (this checkout)")
    return 0


if __name__ == "__main__":
    mocap_default = os.path.join(ROOT, "..", "shared", "mocap")
    if len(sys.argv) >= 3 and sys.argv[1] == "--dump":
        dump(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else mocap_default)
        sys.exit(0)
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else mocap_default))
