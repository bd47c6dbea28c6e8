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
