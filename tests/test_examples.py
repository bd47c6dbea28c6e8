"""examples/: the Makefile pipeline runs end to end, a second run does nothing,
and a reference that no longer matches fails the build."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT

EXAMPLES = ROOT / "examples"
STEPCLI = Path(sys.executable).with_name("stepcli")
MAKE = shutil.which("make")


def test_examples_stay_small():
    files = [p for p in EXAMPLES.rglob("*") if p.is_file() and "out" not in p.relative_to(EXAMPLES).parts]
    assert sum(p.stat().st_size for p in files) < 1_000_000


def make(folder, *targets):
    return subprocess.run([MAKE, "-C", str(folder), f"STEPCLI={STEPCLI}", *targets],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(MAKE is None or not STEPCLI.exists(), reason="needs make and the stepcli script")
def test_pipeline_builds_checks_and_is_then_up_to_date(tmp_path):
    folder = tmp_path / "examples"
    shutil.copytree(EXAMPLES, folder, ignore=shutil.ignore_patterns("out"))
    first = make(folder)
    assert first.returncode == 0, first.stdout + first.stderr + (
        "\n(if the algorithm changed on purpose: make -C examples references)")
    references = sorted(p.name for p in (folder / "references").glob("*.bvh"))
    assert references and first.stdout.count("stepcli transition") == len(references)
    assert first.stdout.count("stepcli diff") == len(references)
    assert sorted(p.name for p in (folder / "out").glob("*.checked")) == [
        name.replace(".bvh", ".checked") for name in references]

    second = make(folder)
    assert second.returncode == 0
    assert "Nothing to be done" in second.stdout and "stepcli" not in second.stdout

    # A reference that no longer matches: the check reruns, fails, and leaves no stamp.
    broken = folder / "references" / references[0]
    text = broken.read_text().splitlines()
    text[-1] = " ".join(str(float(v) + 5.0) for v in text[-1].split())
    broken.write_text("\n".join(text) + "\n")
    third = make(folder)
    assert third.returncode != 0 and "stepcli diff" in third.stdout
    assert not (folder / "out" / references[0].replace(".bvh", ".checked")).exists()
