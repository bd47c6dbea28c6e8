"""Read -> write -> read on every shared capture, and the reader against bvhio.

The expected channel values come from the file text itself (the numbers after
``Frame Time:``, split by this test), not from the reader under test.
"""

import bvhio
import numpy as np
import pytest

from tests.conftest import mocap_params
from stepcli.body import quat
from stepcli.io import bvh

ALL = mocap_params()
# Writing with %.6f moves a value by at most half a unit in the last place;
# the 1e-9 covers the quaternion -> Euler -> text conversion.
HALF_ULP = 5e-7 + 1e-9
HEAD_FRAMES = 300


def raw_motion(text: str):
    """(frame time string, (F, C) values) straight from the text after ``Frame Time:``."""
    _, _, rest = text.partition("Frame Time:")
    first, _, body = rest.partition("\n")
    rows = [line for line in body.splitlines() if line.strip()]
    values = np.array(" ".join(rows).split(), dtype=float).reshape(len(rows), -1)
    return first.strip(), values


def head_of(text: str, frames: int) -> tuple:
    """(text, frames kept): the BVH text cut to its first ``frames`` frame
    lines, or all if fewer (cut as text, not by the reader under test)."""
    hierarchy, _, rest = text.partition("MOTION")
    lines = [line for line in rest.splitlines() if line.strip()]
    frames = min(frames, len(lines) - 2)
    text = "\n".join([hierarchy + "MOTION", f"Frames: {frames}", lines[1], *lines[2 : 2 + frames]]) + "\n"
    return text, frames


@pytest.mark.parametrize("path", ALL)
def test_read_write_read_keeps_everything(path):
    motion = bvh.read(path)
    written = bvh.format_bvh(motion)
    again = bvh.parse(written, "written")
    a, b = motion.skeleton, again.skeleton

    assert a.names == b.names
    assert np.array_equal(a.parents, b.parents)
    assert np.abs(a.offsets - b.offsets).max() <= HALF_ULP
    assert a.channels == b.channels
    assert [e is None for e in a.end_sites] == [e is None for e in b.end_sites]
    for e, f in zip(a.end_sites, b.end_sites):
        assert e is None or np.abs(e - f).max() <= HALF_ULP
    assert again.frame_time == motion.frame_time

    source_time, source_values = raw_motion(path.read_text())
    _, written_values = raw_motion(written)
    assert float(source_time) == again.frame_time
    assert written_values.shape == source_values.shape == (motion.num_frames, sum(map(len, a.channels)))
    assert np.abs(written_values - source_values).max() <= HALF_ULP


@pytest.mark.parametrize("path", ALL)
def test_reader_matches_bvhio_flat_reader(path, tmp_path):
    """Per joint and frame, bvhio's Pose (position, quaternion; float32 inside)
    equals ours: positions within 1e-6 relative, rotations within 1e-5 rad.

    Both read the file's hierarchy with its first HEAD_FRAMES frames: bvhio
    takes 2-3 times our time per frame, and every frame line goes through the
    same vectorised code (the round trip above checks all of them).
    """
    head = tmp_path / path.name
    text, frames = head_of(path.read_text(), HEAD_FRAMES)
    head.write_text(text)
    motion = bvh.read(head)
    assert motion.num_frames == frames
    joints = [j for j, _, _ in bvhio.readAsBvh(str(head)).Root.layout()]
    assert [j.Name for j in joints] == list(motion.skeleton.names)
    assert [tuple(j.Channels) for j in joints] == list(motion.skeleton.channels)
    for k, joint in enumerate(joints):
        assert len(joint.Keyframes) == motion.num_frames
        pos = np.array([tuple(p.Position) for p in joint.Keyframes])
        rot = np.array([(p.Rotation.x, p.Rotation.y, p.Rotation.z, p.Rotation.w) for p in joint.Keyframes])
        ours = motion.translations[:, k]
        scale = max(1.0, np.abs(ours).max())
        assert np.abs(pos - ours).max() <= 1e-6 * scale, joint.Name
        gap = quat.angle(quat.mul(quat.inv(motion.rotations[:, k]), quat.normalize(rot)))
        assert gap.max() < 1e-5, joint.Name
