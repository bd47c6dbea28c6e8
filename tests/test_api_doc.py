"""docs/api.md's example runs as written and does what it says."""

import os
import re
from pathlib import Path

from stepcli import io

ROOT = Path(__file__).resolve().parents[1]


def run_example(doc: str, where) -> None:
    """Run the first ```python block of docs/``doc`` in the folder ``where`` (the samples beside it)."""
    code = re.search(r"```python\n(.*?)```", (ROOT / "docs" / doc).read_text(), re.S).group(1)
    (where / "sample_bvh").symlink_to(ROOT / "sample_bvh")
    cwd = os.getcwd()
    os.chdir(where)
    try:
        exec(compile(code, f"docs/{doc}", "exec"), {})
    finally:
        os.chdir(cwd)


def test_the_api_example_runs(tmp_path, capsys):
    run_example("api.md", tmp_path)
    printed = capsys.readouterr().out.splitlines()
    assert re.fullmatch(r"(left|right) 97 frames", printed[0])
    step, again = io.load(tmp_path / "step.bvh"), io.load(tmp_path / "step2.bvh")
    assert step.num_frames == again.num_frames == 97
    assert (tmp_path / "step2.json").stat().st_size > 0
    a, b = (io.load(ROOT / "sample_bvh" / f"cmu_131_01_{end}.bvh") for end in ("start", "end"))
    assert printed[2] == f"{a.num_frames + b.num_frames - 2 + 73} frames: A, the step and B"


def test_the_concat_example_runs(tmp_path):
    """docs/concat.md's example: B placed and carried, written on its own."""
    run_example("concat.md", tmp_path)
    b = io.load(ROOT / "sample_bvh" / "cmu_131_01_end.bvh")
    assert io.load(tmp_path / "b_carried.bvh").num_frames == b.num_frames - 1
