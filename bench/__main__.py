"""``python -m bench [NAME ...] [--markdown]``: run every bench/bench_*.py (or those named) and tabulate.

Each module has ``run()`` returning a list of rows, dicts with
``name``, ``seconds`` and optionally ``baseline``: the name of another row of
the same module, or that baseline's seconds as a number, measured in the same
run, and ``note``, a short text shown after the ratio (a throughput, say). A row may instead carry ``skipped`` (a reason) when its data is missing.
The table shows each row's ratio to its baseline (seconds / baseline
seconds: below 1 is faster); the rows also go to out/bench.json. With
``--markdown`` the table is printed as the Markdown of a docs block (the
timings in docs/bvh.md are such a stored run: python tools/docblocks.py write bench-io).
"""

import importlib.util
import json
import os
import platform
import sys
import traceback
from pathlib import Path

from stepcli.io.atomic import atomic_write_text

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "out" / "bench.json"


def discover(names=()) -> list:
    """Paths of bench/bench_*.py, sorted; only ``bench_<name>.py`` for the names given."""
    paths = sorted(HERE.glob("bench_*.py"))
    if names:
        wanted = {f"bench_{n.removeprefix('bench_').removesuffix('.py')}.py" for n in names}
        missing = wanted - {p.name for p in paths}
        if missing:
            raise SystemExit(f"bench: no such module: {', '.join(sorted(missing))}")
        paths = [p for p in paths if p.name in wanted]
    return paths


def load(path: Path):
    spec = importlib.util.spec_from_file_location(f"bench.{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def resolve(module: str, rows: list) -> list:
    """Rows with the module name, baseline seconds and ratio filled in."""
    seconds_of = {r["name"]: r["seconds"] for r in rows if "seconds" in r}
    out = []
    for r in rows:
        row = {"module": module, **r}
        base = r.get("baseline")
        if isinstance(base, str):
            if base not in seconds_of:
                raise ValueError(f"{module}: row '{r['name']}' names unknown baseline '{base}'")
            row["baseline_seconds"] = seconds_of[base]
        elif base is not None:
            row["baseline_seconds"] = float(base)
        if "seconds" in r and row.get("baseline_seconds"):
            row["ratio"] = r["seconds"] / row["baseline_seconds"]
        out.append(row)
    return out


def format_table(rows: list) -> str:
    width = max([len(r["name"]) for r in rows] + [10])
    lines = [f"{'benchmark':{width}}  {'seconds':>9}  {'baseline':>9}  {'ratio':>7}"]
    module = None
    for r in rows:
        if r["module"] != module:
            module = r["module"]
            lines.append(f"[{module}]")
        if "skipped" in r:
            lines.append(f"{r['name']:{width}}  skipped: {r['skipped']}")
            continue
        base = f"{r['baseline_seconds']:9.4f}" if "baseline_seconds" in r else " " * 9
        ratio = f"{r['ratio']:7.2f}" if "ratio" in r else " " * 7
        note = f"  {r['note']}" if "note" in r else ""
        lines.append(f"{r['name']:{width}}  {r['seconds']:9.4f}  {base}  {ratio}{note}")
    lines.append("ratio = seconds / baseline seconds, both measured in this run (below 1: faster).")
    return "\n".join(lines)


def format_markdown(rows: list, command: str, load_average: float) -> str:
    """The rows as a Markdown table, after a line saying how and where they were measured."""
    from tools.docblocks import provenance

    lines = [f"`{command}`, {provenance(load_average)}; ratio = seconds / the baseline's seconds in the same run:", "",
             "| benchmark | seconds | ratio |", "|---|---|---|"]
    for r in rows:
        if "skipped" in r:
            lines.append(f"| {r['name'].strip()} | skipped: {r['skipped']} | |")
        else:
            ratio = f"{r['ratio']:.2f}" if "ratio" in r else ""
            lines.append(f"| {' '.join(r['name'].split())} | {r['seconds']:.3g} | {ratio} |")
    return "\n".join(lines)


def main(argv) -> int:
    markdown = "--markdown" in argv
    names = [a for a in argv if a != "--markdown"]
    load_average = os.getloadavg()[0]
    rows, failed = [], []
    for path in discover(names):
        print(f"bench: running {path.stem} ...", file=sys.stderr, flush=True)
        try:
            rows += resolve(path.stem, load(path).run())
        except Exception:
            failed.append(path.stem)
            print(f"bench: {path.stem} failed:\n{traceback.format_exc()}", file=sys.stderr)
    if rows:
        print(format_markdown(rows, " ".join(["python -m bench", *argv]), load_average) if markdown else format_table(rows))
    report = {"python": platform.python_version(), "machine": platform.machine(), "failed": failed, "rows": rows}
    OUT.parent.mkdir(exist_ok=True)
    atomic_write_text(OUT, json.dumps(report, indent=2) + "\n")
    print(f"bench: results in {OUT.relative_to(HERE.parent)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
