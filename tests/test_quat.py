"""The quaternion helpers against scipy's Rotation, the reference they stand in for."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stepcli.body import quat

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]


def _same_rotation(a, b):
    return np.minimum(np.abs(a - b).max(-1), np.abs(a + b).max(-1)).max()


@pytest.mark.parametrize("order", ORDERS)
def test_from_euler_is_scipys_intrinsic_rotation(order):
    angles = np.random.default_rng(1).uniform(-180, 180, (500, 3))
    ours = quat.from_euler(order, angles)
    assert _same_rotation(ours, Rotation.from_euler(order, angles, degrees=True).as_quat()) < 1e-12
    assert quat.from_euler(order, angles.reshape(50, 10, 3)).shape == (50, 10, 4)


@pytest.mark.parametrize("order", ORDERS)
def test_to_euler_finds_the_triple_it_was_given(order):
    angles = np.random.default_rng(2).uniform(-400, 400, (500, 3))
    back = quat.to_euler(order, quat.from_euler(order, angles), reference=angles)
    assert np.abs(back - angles).max() < 1e-9


def test_products_and_rotation_match_scipy():
    rng = np.random.default_rng(3)
    a, b = Rotation.random(300, random_state=4), Rotation.random(300, random_state=5)
    v = rng.normal(size=(300, 3))
    assert _same_rotation(quat.mul(a.as_quat(), b.as_quat()), (a * b).as_quat()) < 1e-12
    assert np.abs(quat.rotate(a.as_quat(), v) - a.apply(v)).max() < 1e-12
    assert _same_rotation(quat.mul(a.as_quat(), quat.inv(a.as_quat())), np.tile(quat.IDENTITY, (300, 1))) < 1e-12


def test_slerp_ends_and_midpoint():
    a, b = Rotation.random(100, random_state=6).as_quat(), Rotation.random(100, random_state=7).as_quat()
    assert _same_rotation(quat.slerp(a, b, 0.0), a) < 1e-12
    assert _same_rotation(quat.slerp(a, b, 1.0), b) < 1e-12
    mid = quat.slerp(a, b, 0.5)
    assert np.allclose(quat.angle(quat.mul(quat.inv(a), mid)), quat.angle(quat.mul(quat.inv(mid), b)))


def test_inverse_products_match_their_definitions():
    rng = np.random.default_rng(5)
    a, b = (quat.normalize(rng.normal(size=(7, 4))) for _ in range(2))
    v = rng.normal(size=(7, 3))
    assert np.allclose(quat.inv_mul(a, b), quat.mul(quat.inv(a), b))
    assert np.allclose(quat.mul_inv(a, b), quat.mul(a, quat.inv(b)))
    assert np.allclose(quat.mul(a, quat.inv_mul(a, b)), b)
    assert np.allclose(quat.rotate(a, quat.inv_rotate(a, v)), v)


def test_angle_axis_maps_against_scipy():
    rng = np.random.default_rng(9)
    q = quat.normalize(rng.normal(size=(50, 4)))
    v = quat.to_scaled_angle_axis(q)
    assert np.allclose(v, Rotation.from_quat(q).as_rotvec(), atol=1e-12)
    assert _same_rotation(quat.from_scaled_angle_axis(v), q) < 1e-12
    tiny = np.array([[1e-14, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert np.allclose(quat.from_scaled_angle_axis(tiny), [[5e-15, 0, 0, 1], [0, 0, 0, 1]])
    assert np.allclose(quat.to_scaled_angle_axis(quat.from_scaled_angle_axis(tiny)), tiny)


@pytest.mark.parametrize("order", ORDERS)
def test_canonical_euler_is_scipys_including_gimbal_lock(order):
    rng = np.random.default_rng(8)
    angles = rng.uniform(-180, 180, (2000, 3))
    angles[:500, 1] = rng.choice([-90.0, 90.0], 500) + rng.normal(scale=1e-6, size=500)  # at or near the lock
    q = np.concatenate([Rotation.from_euler(order, angles, degrees=True).as_quat(), rng.normal(size=(2000, 4))])
    with np.errstate(all="ignore"), pytest.warns(UserWarning):  # scipy warns at gimbal lock
        expected = Rotation.from_quat(q).as_euler(order, degrees=True)
    ours = quat.euler_candidates(order, q)
    diff = np.abs(ours[0] - expected)
    assert np.minimum(diff, 360.0 - diff).max() < 1e-10
    # The second triple is the same rotation as the first (which, at the lock, is q to about 1e-7).
    assert _same_rotation(quat.from_euler(order, ours[1]), quat.from_euler(order, ours[0])) < 1e-12
    assert _same_rotation(quat.from_euler(order, ours[0][500:]), quat.normalize(q[500:])) < 1e-12


def test_matrices_match_scipy():
    rng = np.random.default_rng(9)
    q = rng.normal(size=(500, 4))
    m = Rotation.from_quat(q).as_matrix()
    assert np.abs(quat.to_matrix(q) - m).max() < 1e-15
    assert quat.to_matrix(q.reshape(50, 10, 4)).shape == (50, 10, 3, 3)
    # Near-rotations (noise beyond scipy's orthogonality test on some) go to the nearest rotation, as in scipy.
    noisy = m + rng.normal(scale=1e-6, size=m.shape) * (rng.random((500, 1, 1)) < 0.3)
    for matrices in (m, noisy):
        assert _same_rotation(quat.from_matrix(matrices), Rotation.from_matrix(matrices).as_quat()) < 1e-15
    # Every branch of Shepperd's method: half-turns about each axis have a dominant diagonal entry.
    for axis in np.eye(3):
        turn = Rotation.from_rotvec(np.pi * axis).as_matrix()
        assert _same_rotation(quat.from_matrix(turn), Rotation.from_matrix(turn).as_quat()) < 1e-15


def test_small_and_large_arrays_give_the_same_bits():
    # quat.mul takes a table form on small arrays and the written-out one on large ones.
    rng = np.random.default_rng(10)
    a, b = (quat.normalize(rng.normal(size=(3 * quat.SMALL, 4))) for _ in range(2))
    v = rng.normal(size=(3 * quat.SMALL, 3))
    whole, rotated = quat.mul(a, b), quat.rotate(a, v)
    pieces = [quat.mul(a[i:i + 7], b[i:i + 7]) for i in range(0, len(a), 7)]
    assert np.array_equal(np.concatenate(pieces), whole)
    assert np.array_equal(np.concatenate([quat.rotate(a[i:i + 7], v[i:i + 7]) for i in range(0, len(a), 7)]), rotated)
    assert np.array_equal(quat.cross(v[:-1], v[1:]), np.cross(v[:-1], v[1:]))
