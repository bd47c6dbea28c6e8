"""Real files from other tools (../shared/corpus, or $STEPCLI_CORPUS; MANIFEST.json says where each
comes from and which legs a correct finder picks): each is read or refused as a correct reader does,
its legs (hip, knee and ankle per side) and up axis are the manifest's, and its unit makes the legs
human. The tests skip, saying so, without the folder; the files are never copied into the project."""

import pytest

from tests.conftest import ROOT
from stepcli import io
from stepcli.body import skeleton
from stepcli.errors import StepcliError
from tools import corpus, docblocks

ENTRIES = corpus.manifest() if (corpus.CORPUS / "MANIFEST.json").is_file() else []
PARAMS = [pytest.param(e, id=e["file"]) for e in ENTRIES] or [
    pytest.param(None, marks=pytest.mark.skip(reason=f"the real files are not here ({corpus.CORPUS}); "
                                                     "set STEPCLI_CORPUS or add ../shared/corpus"))]


def _load(entry):
    if entry["file"].endswith(".fbx"):
        pytest.importorskip("pufbx", reason="pufbx not installed (make fbx): FBX files cannot be read")
    return io.load(corpus.CORPUS / entry["file"])


@pytest.mark.parametrize("entry", PARAMS)
def test_each_real_file_is_understood(entry):
    if not entry["parse"]:
        with pytest.raises(StepcliError) as e:
            _load(entry)
        assert entry["file"].rsplit("/", 1)[-1] in str(e.value) and "\n" not in str(e.value)
        return
    motion = _load(entry)
    found = skeleton.survey(motion)
    if not entry["humanoid"]:
        # Not a humanoid: no legs, said in one line, and no command takes it.
        assert found.legs == {} and found.problems[0].startswith("cannot find the legs")
        with pytest.raises(StepcliError):
            found.body()
        return
    names = motion.skeleton.names
    assert found.problems == () and found.doubt is None
    for side in skeleton.SIDES:
        leg = found.legs[side]
        for part in corpus.PARTS:
            want = entry["legs"][side][part]
            assert names[getattr(leg, part)] in (want if isinstance(want, list) else [want]), (side, part)
    assert "xyz"[found.up_axis] == entry["up"]
    metres = found.leg_length * found.metres_per_unit
    if found.metres_per_unit == motion.declared_metres_per_unit:
        # The unit the file declares (FBX), which its legs make human.
        assert skeleton.HUMAN_LEG_M[0] <= metres <= skeleton.HUMAN_LEG_M[1]
    else:
        assert corpus.LEG_M[0] <= metres <= corpus.LEG_M[1]
    assert found.body().legs == found.legs


def test_the_docs_table_has_every_real_file_right():
    """docs/skeletons.md's "real files" block (kept current by tests/test_docs.py when the folder is here)."""
    [block] = [b.body for b in docblocks.blocks(ROOT / "docs" / "skeletons.md") if b.name == "real-files"]
    rows = [[cell.strip() for cell in line.strip().strip("|").split("|")]
            for line in block.splitlines() if line.startswith("| `")]
    assert rows and all(row[4] == "yes" for row in rows), block
    if ENTRIES:
        assert [row[0].strip("`") for row in rows] == [e["file"] for e in ENTRIES]
    # Every humanoid found, in a right unit, and its transition run: landing where it should, or (a clip
    # whose frames are no standing pose) refused in one line that says why.
    humanoid = [row for row in rows if row[3] == "yes"]
    assert humanoid and all(row[6].startswith("yes: ") for row in humanoid)
    assert all("final foot error 0.00 mm" in row[7] or row[7].startswith("no: ") for row in humanoid)
