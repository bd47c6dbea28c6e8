"""The step database: what build writes, what load refuses, what select picks,
the bundled default, and the db commands."""

import json
import os
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import NO_LEGS_BVH, SAMPLES, mocap_file
from stepcli import api, io
from stepcli.db import listing, store
from stepcli.body import contacts, kinematics
from stepcli.body.mirror import mirror
from stepcli.body.skeleton import find_body
from stepcli.cli import main
from stepcli.errors import StepcliError
from stepcli.step import database, foot, params
from stepcli.step import example as example_step
from stepcli.step import stages
from stepcli.step import transition as step_transition

SHIPPABLE = {"cmu", "reactidle", "bandai"}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A mirrored database from one ReActIdle take (11 from-rest steps)."""
    src = mocap_file("reactidle/013_acted.bvh")
    out = tmp_path_factory.mktemp("db") / "steps"
    return src, store.build([src], out, mirror=True, progress=False)


@pytest.fixture(scope="module")
def bundled():
    path = store.default_path()
    if path is None:
        pytest.skip("no bundled database (run make db)")
    return store.load(path)


def _lift_frame(example):
    return int(round(example.timings[1] / example.frame_time))


def test_build_finds_every_upright_from_rest_step(built):
    src, db = built
    motion = io.load(src)
    body = find_body(motion)
    steps = [s for s in contacts.find_steps(motion, body)
             if s.from_rest and s.distance >= database.DEFAULT_MIN_DISTANCE * body.leg_length]
    originals = [e for e in db.examples if not e.mirrored]
    assert len(originals) == len(steps) > 5
    assert len(db.examples) == 2 * len(originals)
    for e, s in zip(originals, steps):
        first, last = e.source_frames
        assert first <= s.lift_off - 1 and s.landing < last
        assert e.timings[1] == pytest.approx((s.lift_off - first) * e.frame_time, abs=1e-5)
        assert e.timings[2] == pytest.approx((s.landing - first) * e.frame_time, abs=1e-5)
        # At most MARGIN_S of stance on each side, and inside the stances.
        assert first >= s.stance_before[0] and last <= s.stance_after[1] - 1
        assert e.timings[1] <= database.MARGIN_S + 0.5 * e.frame_time


def test_index_fields_match_the_clips(built):
    _, db = built
    for e in db.examples:
        motion = db.read(e)
        assert motion.num_frames == int(round(e.duration / e.frame_time)) + 1
        assert e.timings[0] == 0.0 < e.timings[1] < e.timings[2] < e.timings[3] == pytest.approx(e.duration)
        assert e.signature == motion.skeleton.signature() and e.names == motion.skeleton.names
        body = find_body(motion, units=e.metres_per_unit)
        assert e.leg_length == pytest.approx(body.leg_length, rel=1e-5)
        world_rot, world_pos = kinematics.motion_forward(motion)
        i = _lift_frame(e)
        got = database.relative_target(body, world_rot[i], world_pos[i], e.support,
                                       world_pos[-1, body.legs[e.side].ankle], motion.skeleton)
        assert np.allclose(got, e.relative_target, atol=1e-4)
        # The stepping ankle moves between lift-off and landing, the support ankle does not.
        j = int(round(e.timings[2] / e.frame_time))
        moved = {s: np.linalg.norm(body.ground(world_pos[j, body.legs[s].ankle] - world_pos[i - 1, body.legs[s].ankle]))
                 for s in ("left", "right")}
        assert moved[e.side] > 3 * moved[e.support]


def test_support_frame_handedness(built):
    # The stepping foot starts on its own side of the support foot: the left
    # foot at positive "left", the right foot at negative.
    _, db = built
    for e in db.examples:
        sign = 1.0 if e.side == "left" else -1.0
        assert sign * e.relative_start[1] > 0.1, e.name


def test_mirrored_examples_reflect_their_originals(built):
    _, db = built
    by_name = {e.name: e for e in db.examples}
    for e in db.examples:
        if not e.mirrored:
            continue
        o = by_name[e.name.removesuffix("-mirrored")]
        assert e.side != o.side and e.file == o.file and e.timings == o.timings
        assert np.allclose(e.relative_target, (o.relative_target[0], -o.relative_target[1]), atol=1e-4)
        assert np.allclose(e.relative_com_displacement, (o.relative_com_displacement[0], -o.relative_com_displacement[1]), atol=1e-4)
        assert e.foot_width == pytest.approx(o.foot_width, rel=1e-3)
        original = db.read(o)
        mirrored = db.read(e)
        expected = mirror(original, find_body(original))
        assert np.allclose(mirrored.translations, expected.translations)


def test_build_is_byte_identical_and_exclude_works(built, tmp_path):
    src, db = built
    again = store.build([src], tmp_path / "again", mirror=True, progress=False)
    files = sorted(os.listdir(db.path))
    assert files == sorted(os.listdir(again.path))
    for name in files:
        assert (Path(db.path) / name).read_bytes() == (Path(again.path) / name).read_bytes(), name
    assert "REACTIDLE_SOURCE_AND_LICENSE.txt" in files
    none = store.build([src], tmp_path / "none", exclude=lambda p: "013_acted" in p, progress=False)
    assert none.examples == ()


def _score(e, target, start=None, duration=None):
    out = float(np.linalg.norm(np.subtract(e.relative_target, target))) + database.ACTIVITY_WEIGHT * e.activity
    if start is not None:
        out += float(np.linalg.norm(np.subtract(e.relative_start, start)))
    if duration is not None:
        out += database.DURATION_WEIGHT * abs(np.log(e.duration / duration))
    return out


def test_select_best_score_same_foot_prefers_signature(built):
    _, db = built
    assert all(e.activity > 0.0 for e in db.examples)
    for e in db.examples[:6]:
        chosen, distance, score = database.select(db, e.side, np.array(e.relative_target), signature=e.signature)
        assert chosen.side == e.side and score <= _score(e, e.relative_target) + 1e-12
    target = np.array(db.examples[0].relative_target) + [0.05, 0.0]
    start = np.array(db.examples[0].relative_start)
    for options in ({}, {"relative_start": start}, {"relative_start": start, "duration": 0.7}):
        chosen, distance, score = database.select(db, "left", target, **options)
        brute = min(_score(x, target, options.get("relative_start"), options.get("duration"))
                    for x in db.examples if x.side == "left")
        assert chosen.side == "left" and score == pytest.approx(brute)
        assert distance == pytest.approx(float(np.linalg.norm(np.subtract(chosen.relative_target, target))))
    # Of two examples at the same target, the calmer one (less motion beyond stepping) wins.
    calm = replace(db.examples[0], name="calm", relative_target=tuple(target), activity=0.0)
    busy = replace(db.examples[0], name="busy", relative_target=tuple(target), activity=0.5)
    assert database.select(replace(db, examples=(busy, calm)), calm.side, target)[0].name == "calm"
    # An example of another skeleton, nearer, loses to one of the query's skeleton.
    near = replace(db.examples[0], name="other", signature="elsewhere", relative_target=tuple(target), activity=0.0)
    mixed = replace(db, examples=db.examples + (near,))
    picked = database.select(mixed, near.side, target, signature=db.examples[0].signature)[0]
    assert picked.signature == db.examples[0].signature
    assert database.select(mixed, near.side, target, signature="elsewhere")[0].name == "other"
    with pytest.raises(StepcliError, match="no left-foot"):
        database.select(replace(db, examples=tuple(x for x in db.examples if x.side == "right")), "left", target)


def test_load_refuses_missing_and_corrupt(tmp_path, built):
    _, db = built
    with pytest.raises(StepcliError, match="index.json"):
        store.load(tmp_path / "nothing")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "index.json").write_text("{not json")
    with pytest.raises(StepcliError, match="cannot read"):
        store.load(bad)
    (bad / "index.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(StepcliError, match="not a stepcli step database"):
        store.load(bad)
    copy = tmp_path / "copy"
    shutil.copytree(db.path, copy)
    index = json.loads((copy / "index.json").read_text())
    del index["examples"][0]["timings"]
    (copy / "index.json").write_text(json.dumps(index))
    with pytest.raises(StepcliError, match="lacks timings"):
        store.load(copy)
    shutil.rmtree(copy)
    shutil.copytree(db.path, copy)
    os.remove(copy / db.examples[0].file)
    with pytest.raises(StepcliError, match="missing"):
        store.load(copy)


def test_build_refuses_to_replace_other_folders(tmp_path, capsys):
    keep = tmp_path / "mine"
    keep.mkdir()
    (keep / "notes.txt").write_text("precious")
    assert main(["db", "build", str(tmp_path), "-o", str(keep)]) == 2
    assert (keep / "notes.txt").read_text() == "precious"
    assert "refusing" in capsys.readouterr().err


def test_build_never_deletes_a_folder_that_only_holds_an_index(tmp_path, capsys):
    # Issue 22.1: a stray index.json made the whole folder, sources included, replaceable.
    caps = tmp_path / "caps"
    caps.mkdir()
    shutil.copy(SAMPLES / "reactidle_000_a.bvh", caps / "take.bvh")
    (caps / "notes.txt").write_text("precious")
    (caps / "index.json").write_text("{}")
    assert main(["db", "build", str(caps), "-o", str(caps)]) == 2
    err = capsys.readouterr().err
    assert "refusing" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in caps.iterdir()) == ["index.json", "notes.txt", "take.bvh"]
    assert (caps / "notes.txt").read_text() == "precious"


def test_build_replaces_a_database_but_not_what_was_added_to_it(built, tmp_path, capsys):
    src, db = built
    copy = tmp_path / "steps"
    shutil.copytree(db.path, copy)
    (copy / "mine.txt").write_text("precious")
    assert main(["db", "build", str(src), "-o", str(copy), "--quiet"]) == 2
    assert "mine.txt" in capsys.readouterr().err and (copy / "mine.txt").is_file()
    (copy / "mine.txt").unlink()
    assert main(["db", "build", str(src), "-o", str(copy), "--quiet"]) == 0  # a whole database is replaced
    fake = json.loads((copy / "index.json").read_text())
    fake["format"] = "something-else"
    (copy / "index.json").write_text(json.dumps(fake))
    assert main(["db", "build", str(src), "-o", str(copy), "--quiet"]) == 2
    assert (copy / "index.json").is_file()


def test_build_skips_its_own_output_when_scanning(tmp_path, capsys):
    # Issue 22.16: `db build s3 -o s3/db` run twice read the first database's examples as sources.
    src = tmp_path / "s3"
    src.mkdir()
    shutil.copy(mocap_file("reactidle/013_acted.bvh"), src / "take.bvh")
    for _ in range(2):
        assert main(["db", "build", str(src), "-o", str(src / "db")]) == 0
        assert "from 1 files" in capsys.readouterr().err
    assert {e.source for e in store.load(src / "db").examples} == {str(src / "take.bvh")}


def test_fit_width_recovers_a_gaussian():
    x = np.linspace(0.0, 1.0, 15)
    for w in (0.08, 0.2, 0.4):
        assert database.fit_width(x, foot.gaussian(x, 0.5, w)) == pytest.approx(w, abs=1e-4)


def test_direction_sectors():
    assert listing.direction((1.0, 0.1)) == "forward"
    assert listing.direction((-1.0, 0.0)) == "back"
    assert listing.direction((0.0, 1.0)) == "left"
    assert listing.direction((0.1, -1.0)) == "right"
    assert listing.direction((1.0, 1.0)) == "diagonal"


def test_bundled_database_is_shippable_and_small(bundled):
    assert len(bundled.examples) > 0
    total = sum(p.stat().st_size for p in Path(bundled.path).iterdir())
    assert total < 2_000_000
    sources = {listing.source_of(e) for e in bundled.examples}
    assert sources <= SHIPPABLE, sources
    for source in sources:
        assert f"{source.upper()}_SOURCE_AND_LICENSE.txt" in bundled.licences
        assert (Path(bundled.path) / f"{source.upper()}_SOURCE_AND_LICENSE.txt").is_file()
    assert {e.side for e in bundled.examples} == {"left", "right"}


def test_bundled_examples_select_and_load(bundled):
    # Runs without the shared captures: every bundled clip reads, and its
    # support-frame target recomputed from the clip is the indexed one.
    for e in bundled.examples[::7]:
        motion = bundled.read(e)
        body = find_body(motion, units=e.metres_per_unit)
        world_rot, world_pos = kinematics.motion_forward(motion)
        i = _lift_frame(e)
        got = database.relative_target(body, world_rot[i], world_pos[i], e.support,
                                       world_pos[-1, body.legs[e.side].ankle], motion.skeleton)
        assert np.allclose(got, e.relative_target, atol=1e-4), e.name
        chosen, distance, score = database.select(bundled, e.side, got, signature=e.signature)
        assert score <= _score(e, got) + 1e-9


def test_db_commands(built, tmp_path, capsys):
    _, db = built
    assert main(["db", "list", db.path]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == len(db.examples) + 3
    assert main(["db", "show", db.path, db.examples[1].name]) == 0
    assert "t0..t3" in capsys.readouterr().out
    assert main(["db", "show", db.path, "no-such-step"]) == 2
    assert "no example named" in capsys.readouterr().err
    png = tmp_path / "fig.png"
    assert main(["db", "stats", db.path, "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "per source (captured): reactidle" in out and "foot-speed w" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["db", "list", str(tmp_path / "none")]) == 2  # a missing folder is bad usage
    (tmp_path / "empty").mkdir()
    assert main(["db", "list", str(tmp_path / "empty")]) == 1  # a folder without an index is bad data


def test_db_list_without_a_folder_lists_the_bundled_database(bundled, capsys):
    assert main(["db", "list"]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == len(bundled.examples) + 3
    assert out.strip().splitlines()[-1].startswith(f"{len(bundled.examples)} examples in {bundled.path}")
    assert main(["db", "stats", "-q"]) == 0
    assert "per source (captured)" in capsys.readouterr().out


def test_build_skips_unreadable_files_with_one_warning_each(tmp_path, capsys):
    from tools import skeletons as conventions
    src = tmp_path / "src"
    src.mkdir()
    for key in ("poser", "kinect_v2"):  # one from-rest step each, on two skeletons
        shutil.copy(conventions.OUT / f"{key}.bvh", src / f"{key}.bvh")
    (src / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    (src / "tail.bvh").write_text(NO_LEGS_BVH)
    out = tmp_path / "db"
    assert main(["db", "build", str(src), "-o", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    warnings = [line for line in err if line.startswith("stepcli: warning: skipped")]
    assert len(warnings) == 2
    assert any(str(src / "broken.bvh") in w for w in warnings) and any(
        str(src / "tail.bvh") in w and "cannot find the legs" in w for w in warnings)
    assert err[-1] == f"{out}: 2 examples (2 captured, 0 mirrored) from 2 files; 2 skipped (cannot be read or mapped)"
    # Nothing readable: an error, exit 1.
    only_bad = tmp_path / "bad"
    only_bad.mkdir()
    shutil.copy(src / "broken.bvh", only_bad / "broken.bvh")
    assert main(["db", "build", str(only_bad), "-o", str(tmp_path / "db2"), "-q"]) == 1
    assert "none of the 1 source files could be read" in capsys.readouterr().err


def test_build_with_a_joint_map_keeps_it_for_the_examples(tmp_path, capsys):
    from tools import skeletons as conventions
    src = conventions.OUT / "kinect_v2.bvh"
    # Make the ankle the search would not pick: the toe joint is called the ankle here.
    joint_map = tmp_path / "map.json"
    joint_map.write_text(json.dumps({"left_ankle": "AnkleLeft", "right_ankle": "AnkleRight", "left_toe": None}))
    out = tmp_path / "db"
    assert main(["db", "build", str(src), "-o", str(out), "--joint-map", str(joint_map), "--mirror", "-q"]) == 0
    assert capsys.readouterr().err == ""
    db = store.load(out)
    assert db.joint_map == {"left_ankle": "AnkleLeft", "right_ankle": "AnkleRight"}
    assert len(db.examples) == 2 and database.example_motion(db, db.examples[1]).num_frames > 0
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"left_ankle": "LeftFoot"}))
    assert main(["db", "build", str(src), "-o", str(tmp_path / "db3"), "--joint-map", str(wrong)]) == 1
    assert "'LeftFoot'" in capsys.readouterr().err


def _turned(example, degrees):
    """The same example with its whole clip turned about the up axis through its
    root's first position, and moved 0.3 m along the floor."""
    m, body = example.motion, example.body
    root = m.translations[0, 0]
    shift = body.from_ground(np.array([0.3, -0.2]) / body.metres_per_unit, 0.0)
    moved = stages.place(m, body, np.radians(degrees), root, root + shift)
    return example_step.ExampleUse(moved, body, example.timings, example.side, example.info)


def test_an_examples_heading_does_not_change_the_transition():
    """Where the example was captured facing is not part of it: turning its clip
    90 degrees about the up axis must give the same transition (to 1 mm)."""
    path = api.default_database()
    if path is None:
        pytest.skip("no bundled step database")
    a = api.io.load(SAMPLES / "reactidle_000_a.bvh")
    b = api.io.load(SAMPLES / "reactidle_000_b.bvh")
    body = find_body(a)
    db = api.load_database(path)
    same = [e for e in db.examples if e.signature == a.skeleton.signature() and not e.mirrored]
    assert same, "the bundled database has ReActIdle examples"
    chosen = same[0]
    motion = db.read(chosen)
    ex = example_step.ExampleUse(motion, find_body(motion, units=chosen.metres_per_unit), tuple(chosen.timings),
                                 chosen.side, {"name": chosen.name})
    out = []
    for e in (ex, _turned(ex, 90.0), _turned(ex, -150.0)):
        request = stages.Request(stepping_foot=chosen.side, model=params.model("fitted"), example=e)
        motion_out, _ = step_transition.transition(a, b, body, request)
        out.append(kinematics.motion_forward(motion_out)[1])
    mm = body.metres_per_unit * 1000.0
    for other in out[1:]:
        assert np.abs(other - out[0]).max() * mm < 1.0
