"""A one-shot ``stepcli transition`` imports only what it uses: no scipy, matplotlib or tqdm,
and none of the other commands' modules; a local ``stepcli batch`` no Dask; every command's
--help still works."""

import json
import subprocess
import sys

import pytest

from stepcli.cli import cli, main
from tests.conftest import SAMPLES

# Imported by no plain transition (module names, or prefixes ending in "."); numpy.ma is numpy's
# own lazily imported module that np.median and np.percentile pull in (10-15 ms).
NOT_ON_THE_PATH = ("scipy.", "matplotlib.", "tqdm.", "numpy.ma.", "stepcli.io.fbx", "stepcli.io.fbx_reader",
                   "stepcli.research.", "stepcli.diff", "stepcli.batch", "stepcli.plot", "stepcli.inspect",
                   "stepcli.convert", "stepcli.db.listing", "stepcli.cluster", "dask.", "distributed.")

RUN = """
import json, sys
from stepcli.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def _loaded(*args):
    out = subprocess.run([sys.executable, "-c", RUN, *args], capture_output=True, text=True, timeout=120)
    result = json.loads(out.stdout.splitlines()[-1])
    assert result["code"] == 0, out.stderr
    return result["modules"]


def _heavy(modules):
    return [m for m in modules if any(m == p.rstrip(".") or (p.endswith(".") and m.startswith(p))
                                      for p in NOT_ON_THE_PATH)]


@pytest.mark.parametrize("extra", [[], ["--no-db"], ["--method", "blend"], ["--concat"]])
def test_a_transition_imports_no_scipy_and_no_other_command(tmp_path, extra):
    modules = _loaded("transition", str(SAMPLES / "cmu_131_01_start.bvh"), str(SAMPLES / "cmu_131_01_end.bvh"),
                      "-o", str(tmp_path / "out.bvh"), "--report", str(tmp_path / "out.json"), *extra)
    assert "stepcli.step.solve" in modules and "numpy" in modules
    assert _heavy(modules) == []


def test_a_local_batch_imports_no_dask(tmp_path):
    jobs = tmp_path / "jobs.csv"
    jobs.write_text(f"a,b,output\n{SAMPLES / 'cmu_131_01_start.bvh'},{SAMPLES / 'cmu_131_01_end.bvh'},out.bvh\n")
    modules = _loaded("batch", str(jobs), "-o", str(tmp_path / "out"), "-j", "1", "--quiet")
    assert "stepcli.batch" in modules and "stepcli.manifest" in modules
    assert [m for m in _heavy(modules) if m.split(".")[0] in ("dask", "distributed") or m == "stepcli.cluster"] == []


def test_the_check_would_see_a_heavy_import(tmp_path):
    # diff is built lazily; running it imports it (and the check above would say so).
    clip = str(SAMPLES / "cmu_131_01_start.bvh")
    assert "stepcli.diff" in _heavy(_loaded("diff", clip, clip))


def _commands(group, prefix=()):
    for name in group.list_commands(None):
        command = group.get_command(None, name)
        yield prefix + (name,)
        if hasattr(command, "list_commands"):
            yield from _commands(command, prefix + (name,))


@pytest.mark.parametrize("command", [()] + list(_commands(cli)), ids=lambda c: " ".join(c) or "stepcli")
def test_every_command_has_help(command, capsys):
    assert main([*command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"Usage: stepcli {' '.join(command)}".rstrip()) and "Options:" in out
