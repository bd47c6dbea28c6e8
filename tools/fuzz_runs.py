"""A long random fuzzing run, as the Markdown of docs/reliability.md's hash-checked blocks.

    .venv/bin/python tools/fuzz_runs.py bvh [EXAMPLES]          # tests/test_fuzz_bvh.py, default 20,000 per strategy
    .venv/bin/python tools/fuzz_runs.py transition [EXAMPLES]   # tests/test_fuzz_transition.py, default 300 api cases
    .venv/bin/python tools/fuzz_runs.py jobs [EXAMPLES]         # tests/test_fuzz_jobs.py, default 3,000 jobs files

Runs the fuzzer's module with pytest in a child process, as ``make fuzz`` does
(the variable that makes the run long and random set to EXAMPLES), collects the
outcome counts each module reports (tests/conftest.py ``report_fuzz_counts``,
through ``$STEPCLI_FUZZ_STATS``) and prints them with pytest's result line (with the run's wall time), the
machine and the commit. Minutes of work: the docs keep its output as a stored
run (python tools/docblocks.py write fuzz-bvh, ...).
"""

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tools.docblocks import provenance  # noqa: E402

# name: (test module, variable, default examples, what one example is)
FUZZERS = {
    "bvh": ("tests/test_fuzz_bvh.py", "STEPCLI_FUZZ_EXAMPLES", 20_000, "examples per strategy"),
    "transition": ("tests/test_fuzz_transition.py", "STEPCLI_FUZZ_TRANSITIONS", 300, "api cases"),
    "jobs": ("tests/test_fuzz_jobs.py", "STEPCLI_FUZZ_JOBS", 3_000, "jobs files"),
}
# Counts that are maxima in small units, shown converted: key -> (label, divisor, unit).
MAXIMA = {"max_turn_deg_x10": ("largest one-frame joint turn", 10, "degrees"),
          "max_support_um": ("largest support-ankle drift (floor plane or height)", 1000, "mm")}


def failures(output: str) -> list:
    """What each failing case of a pytest run asserted and the case hypothesis shrank it to, as lines."""
    lines = [re.sub(r"^\s*\|", "", line).strip() for line in output.splitlines()]
    found = []
    for k, line in enumerate(lines):
        if line.startswith("AssertionError: "):
            case = next((lines[i:] for i in range(k, len(lines)) if lines[i].startswith("case=")), [])
            end = next((i for i, text in enumerate(case) if text.rstrip(",)").endswith("}")), -1)
            found.append(f"- {line.removeprefix('AssertionError: ')}: "
                         + (f"`{' '.join(case[:end + 1]).rstrip(',')}`" if case else "(no case printed)"))
    return found


def markdown(name: str, examples: int, counts: dict, outcome: str, load: float, failed: list) -> str:
    module, variable, _, what = FUZZERS[name]
    lines = [f"Run: `{variable}={examples} .venv/bin/python -m pytest -q -s {module}` ({examples:,} {what}), "
             f"random, {provenance(load)}: {outcome}.", "",
             "| outcome | count |", "|---|---|"]
    for key, value in counts.items():
        if key in MAXIMA:
            label, divisor, unit = MAXIMA[key]
            lines.append(f"| {label} | {value / divisor:g} {unit} |")
        elif key not in ("module", "examples_setting"):
            lines.append(f"| {key} | {value:,} |")
    if failed:
        lines += ["", "Failing cases, each as hypothesis shrank it (the counts above include the cases it ran to "
                  "shrink them, and end where the run did):", "",
                  *failed]
    return "\n".join(lines)


def main(argv) -> int:
    if not argv or argv[0] not in FUZZERS or len(argv) > 2:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    name = argv[0]
    module, variable, default, _ = FUZZERS[name]
    examples = int(argv[1]) if len(argv) > 1 else default
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        stats = Path(tmp) / "stats.jsonl"
        env = {**os.environ, variable: str(examples), "STEPCLI_FUZZ_STATS": str(stats)}
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", module],
                              cwd=ROOT, env=env, capture_output=True, text=True)
        counts = json.loads(stats.read_text().splitlines()[-1]) if stats.exists() else {}
    outcome = next((line.strip("= ") for line in reversed(done.stdout.splitlines()) if " in " in line), "no result")
    if done.returncode != 0:
        print(done.stdout[-4000:], file=sys.stderr)
    print(markdown(name, examples, counts, outcome, load, failures(done.stdout)))
    return done.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
