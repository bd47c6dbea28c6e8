"""Small broadcasting functions on unit quaternions stored as ``(..., 4)`` arrays.

Layout is scipy's scalar-last ``(x, y, z, w)`` so arrays pass straight to
``scipy.spatial.transform.Rotation.from_quat``. Conversions to and from Euler
angles and matrices go through ``Rotation``; the products below are written
out because forward kinematics and the per-frame optimiser call them many
thousand times on small arrays, where building ``Rotation`` objects costs more
than the arithmetic itself.
"""

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def inv(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit quaternion (its conjugate)."""
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def inv_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``inv(a) * b``: ``b`` expressed in ``a``'s frame (e.g. a world rotation made local to its parent)."""
    return mul(inv(a), b)


def mul_inv(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a * inv(b)``: the rotation that takes ``b`` to ``a``, applied on the left."""
    return mul(a, inv(b))


def inv_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by the inverse of ``q`` (..., 4): a world vector into ``q``'s frame."""
    return rotate(inv(q), v)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4)."""
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # v + 2w (u x v) + 2 u x (u x v), written out: np.cross costs more than the arithmetic here.
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.stack([
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    ], axis=-1)


def normalize(q: np.ndarray) -> np.ndarray:
    """Scale quaternions to unit length."""
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def canonical(q: np.ndarray) -> np.ndarray:
    """The representative of ``q`` / ``-q`` with non-negative ``w``."""
    return np.where(q[..., 3:4] < 0.0, -q, q)


def slerp(a: np.ndarray, b: np.ndarray, t) -> np.ndarray:
    """Spherical interpolation from ``a`` (t=0) to ``b`` (t=1), shortest arc.

    ``t`` broadcasts against the leading axes of ``a`` and ``b``.
    """
    t = np.asarray(t, dtype=float)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0.0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-8
    safe = np.where(small, 1.0, sin)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(small, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle of unit quaternions, radians in [0, pi]."""
    return 2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))


def from_euler(order: str, angles_deg: np.ndarray) -> np.ndarray:
    """Quaternions from intrinsic Euler angles in degrees, BVH style.

    ``order`` is the BVH channel order as upper-case axes (``"ZXY"`` for
    ``Zrotation Xrotation Yrotation``), applied intrinsically, so the
    rotation is ``Rz @ Rx @ Ry``. ``angles_deg`` is ``(..., 3)`` in that order.
    Equal to ``Rotation.from_euler(order, angles, degrees=True).as_quat()``
    (tested), built as a product of three axis quaternions because scipy's
    general path costs about half of reading a large BVH file.
    """
    half = np.radians(np.asarray(angles_deg, float)) * 0.5
    out = None
    for k, axis in enumerate(order):
        q = np.zeros(half.shape[:-1] + (4,))
        q[..., "XYZ".index(axis)] = np.sin(half[..., k])
        q[..., 3] = np.cos(half[..., k])
        out = q if out is None else mul(out, q)
    return out


def euler_candidates(order: str, q: np.ndarray) -> np.ndarray:
    """Both intrinsic Euler triples (degrees) of each rotation, shape (2, ..., 3).

    A Tait-Bryan order has two triples in (-180, 180]: scipy's canonical one
    (middle angle within +-90) and ``(a + 180, 180 - b, c + 180)``.
    """
    shape = q.shape[:-1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock: any valid triple will do
        e = Rotation.from_quat(q.reshape(-1, 4)).as_euler(order, degrees=True)
    e = e.reshape(*shape, 3)
    alt = np.stack([e[..., 0] + 180.0, 180.0 - e[..., 1], e[..., 2] + 180.0], axis=-1)
    return np.stack([e, alt], axis=0)


def nearest_euler(candidates: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Of the two triples in ``candidates`` (2, ..., 3), each shifted by whole
    turns, the one nearest to ``reference`` (..., 3), degrees."""
    shifted = candidates + 360.0 * np.round((reference - candidates) / 360.0)
    dist = np.sum((shifted - reference) ** 2, axis=-1)
    return np.where((dist[0] <= dist[1])[..., None], shifted[0], shifted[1])


def to_euler(order: str, q: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """Intrinsic Euler angles in degrees (inverse of :func:`from_euler`).

    With ``reference`` (..., 3), the equivalent triple nearest to it (which
    reproduces the angles a file was read with); without, scipy's canonical one.
    """
    cands = euler_candidates(order, q)
    return cands[0] if reference is None else nearest_euler(cands, reference)


def yaw_rotation(angle_rad, up: np.ndarray) -> np.ndarray:
    """Quaternions for rotations by ``angle_rad`` about the unit ``up`` axis."""
    half = 0.5 * np.asarray(angle_rad, dtype=float)[..., None]
    return np.concatenate([np.sin(half) * up, np.cos(half)], axis=-1)


def to_scaled_angle_axis(q: np.ndarray) -> np.ndarray:
    """The rotation vector (..., 3) of unit quaternions (axis times angle, radians), shortest arc: the log map."""
    q = canonical(q)
    s = np.linalg.norm(q[..., :3], axis=-1, keepdims=True)
    half = np.arctan2(s, q[..., 3:4])
    # sin(half)/half -> 1 as the angle vanishes: use the axis part itself there.
    scale = np.where(s < 1e-12, 2.0, 2.0 * half / np.maximum(s, 1e-300))
    return q[..., :3] * scale


def from_scaled_angle_axis(v: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) from rotation vectors (..., 3), radians: the exp map."""
    v = np.asarray(v, float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    scale = np.where(angle < 1e-12, 0.5, np.sin(half) / np.maximum(angle, 1e-300))
    return np.concatenate([v * scale, np.cos(half)], axis=-1)
