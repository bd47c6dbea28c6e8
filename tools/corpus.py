"""The real files of ../shared/corpus (BVH and FBX written by other tools): what stepcli finds on each,
against what their MANIFEST.json says a correct finder picks, for the "real files" table of
docs/skeletons.md (tests/test_corpus.py checks each file on its own).

    .venv/bin/python tools/corpus.py table     # print the table (make docs puts it there)

The folder is test data like ../shared/mocap, never copied into the project; ``STEPCLI_CORPUS``
names another place. Without it (or without the ``fbx`` extra for its FBX files) the table cannot
be made here and the docs check skips it.
"""

import importlib.util
import json
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORPUS = Path(os.environ.get("STEPCLI_CORPUS", ROOT.parent / "shared" / "corpus"))
LEG_M = (0.6, 1.1)  # the manifest's right unit: legs (hip to ankle) this long in metres
SIDES = ("left", "right")
PARTS = ("hip", "knee", "ankle")


def manifest(folder=CORPUS) -> list:
    """MANIFEST.json's entries, in its order."""
    return json.loads((Path(folder) / "MANIFEST.json").read_text(encoding="utf-8"))["files"]


def legs_right(entry: dict, names, found) -> bool:
    """Whether the survey ``found`` (on a skeleton with joint ``names``) has the manifest's hip,
    knee and ankle on each side (a list in the manifest: any of them)."""
    for side in SIDES:
        leg = found.legs.get(side)
        for part in PARTS:
            want = entry["legs"][side][part]
            if leg is None or names[getattr(leg, part)] not in (want if isinstance(want, list) else [want]):
                return False
    return True


def unit_right(motion, found) -> bool:
    """The manifest's rule (the legs come out LEG_M long), or the unit the file itself declares
    (FBX), which the finder takes when the legs are human in it."""
    if found.metres_per_unit is None:
        return False
    metres = found.leg_length * found.metres_per_unit
    return LEG_M[0] <= metres <= LEG_M[1] or found.metres_per_unit == motion.declared_metres_per_unit


def check(entry: dict, folder=CORPUS) -> dict:
    """What stepcli finds on one file against its manifest entry.

    Keys: read (bool), error (the reader's message, or the finder's problems), joints, found (bool),
    right (legs and up as the manifest says: for a file that is not a humanoid, no legs; for one a
    correct reader refuses, refused), up, unit, leg_m, unit_right, transition (the summary or the
    error), declared (whether the unit is the file's own)."""
    from stepcli import api, io
    from stepcli.body import skeleton
    from stepcli.errors import StepcliError

    out = {"read": False, "error": "", "joints": None, "found": False, "right": False, "up": None, "unit": None,
           "leg_m": None, "unit_right": False, "transition": "", "declared": False}
    try:
        motion = io.load(Path(folder) / entry["file"])
    except StepcliError as e:
        out.update(error=str(e).split(": ", 1)[-1], right=not entry["parse"])
        return out
    found = skeleton.survey(motion)
    names = motion.skeleton.names
    out.update(read=True, joints=motion.skeleton.num_joints, found=not found.problems and not found.doubt,
               error="; ".join(found.problems) or found.doubt or "",
               up=None if found.up_axis is None else "xyz"[found.up_axis], unit=found.unit)
    if not entry["humanoid"]:
        out["right"] = entry["parse"] and not found.legs
        return out
    out["right"] = legs_right(entry, names, found) and out["up"] == entry["up"]
    if not out["found"]:
        return out
    out.update(leg_m=found.leg_length * found.metres_per_unit, unit_right=unit_right(motion, found),
               declared=found.metres_per_unit == motion.declared_metres_per_unit)
    try:
        # What `stepcli transition CLIP CLIP` does: from the last frame into the first, default options.
        rep = api.transition(motion, motion, body=found.body())[1]
    except StepcliError as e:
        out["transition"] = f"no: {e}"
        return out
    out["transition"] = api.one_line_summary(rep)
    return out


def table_lines(folder=CORPUS) -> list:
    """The generated "real files" block of docs/skeletons.md (its body, between the markers)."""
    lines = ["Each file of `../shared/corpus` (its `MANIFEST.json` gives where it comes from, its licence and the "
             "hip, knee and ankle a correct finder picks on each side). Found: legs, unit and up axis found, and "
             "names and shape agree. Right: those hips, knees and ankles on the right sides and the manifest's up "
             f"axis (for a file that is not a humanoid, no legs; for one no correct reader accepts, refused). Unit: "
             f"the legs come out {LEG_M[0]:g}-{LEG_M[1]:g} m long, or the unit is the one the file declares. "
             "Transition: `stepcli transition CLIP CLIP` (from its last frame into its first, default options): "
             "its one-line summary, or its error.", "",
             "| file | origin | joints | found | right | up | unit (legs) | transition |",
             "|---|---|---|---|---|---|---|---|"]
    for entry in manifest(folder):
        r = check(entry, folder)
        origin = re.split(r"[:;,(]", entry["origin"])[0].strip()
        if not r["read"]:
            lines.append(f"| `{entry['file']}` | {origin} | | refused: {r['error']} | "
                         f"{'yes' if r['right'] else 'no'} | | | |")
            continue
        found = "yes" if r["found"] else "no legs" if not entry["humanoid"] else f"no: {r['error']}"
        if r["leg_m"] is None:
            unit = ""
        else:
            declared = ", as declared" if r["declared"] else ""
            unit = f"{'yes' if r['unit_right'] else 'no'}: {r['unit']}{declared} ({r['leg_m']:.3f} m)"
        lines.append(f"| `{entry['file']}` | {origin} | {r['joints']} | {found} | {'yes' if r['right'] else 'no'} "
                     f"| {(r['up'] or '').upper()} | {unit} | {r['transition']} |")
    return lines


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    from tools.docblocks import unavailable

    if sys.argv[1:] != ["table"]:
        raise SystemExit(__doc__)
    if not (CORPUS / "MANIFEST.json").is_file():
        unavailable(f"the real files are not here ({CORPUS}; set STEPCLI_CORPUS)")
    if any(e["file"].endswith(".fbx") for e in manifest()) and importlib.util.find_spec("pufbx") is None:
        unavailable("pufbx not installed (make fbx): the real files include FBX")
    print("\n".join(table_lines()))
