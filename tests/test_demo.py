"""`make demo`: its stepcli commands, run as the Makefile has them, succeed and warn of nothing."""

import re

from stepcli.cli import main

from .conftest import ROOT


def demo_lines() -> list:
    """The stepcli command lines of the Makefile's demo recipe, in order, as written."""
    lines = (ROOT / "Makefile").read_text().splitlines()
    recipe = []
    for line in lines[lines.index("demo: $(STAMP)") + 1:]:
        if not line.startswith("\t"):
            break
        recipe.append(line.strip())
    return [line for line in recipe if line.startswith("$(BIN)/stepcli")]


def demo_command(marker: str, out, line: str | None = None) -> list:
    """The argv of the demo's stepcli command whose line holds ``marker`` (or ``line`` itself),
    writing into ``out``: the Makefile's DEMO_* variables put in, paths from the repository root."""
    lines = (ROOT / "Makefile").read_text().splitlines()
    names = dict(re.fullmatch(r"(DEMO_\w+) := (.*)", line).groups() for line in lines if line.startswith("DEMO_"))
    line = line or next(line for line in demo_lines() if marker in line)
    words = [word.replace("$(OUT)", str(out)) for word in line.split()[1:]]
    resolved = [names.get(w[2:-1], w) if w.startswith("$(DEMO_") else w for w in words]
    return [str(ROOT / w) if w.startswith("sample_bvh/") else w for w in resolved]


def test_the_demo_runs_without_warnings(tmp_path, capsys):
    """Issue 21: every demo run warned that the CMU sample's unit is none of m, dm, cm, mm or in;
    the demo gives the sample's unit (README says why it must)."""
    lines = demo_lines()
    assert len(lines) >= 5
    for line in lines:
        assert main(demo_command("", tmp_path, line)) == 0, line
        err = capsys.readouterr().err
        assert "warning" not in err, f"{line}: {err}"
