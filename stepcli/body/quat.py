"""Small broadcasting functions on unit quaternions stored as ``(..., 4)`` arrays.

Layout is scipy's scalar-last ``(x, y, z, w)`` so arrays pass straight to
``scipy.spatial.transform.Rotation.from_quat``. Everything, Euler angles and
matrices included, is written out in numpy rather than taken from scipy's
``Rotation``: forward kinematics and the per-frame solve call these many
thousand times on small arrays, where building ``Rotation`` objects costs more
than the arithmetic, and importing scipy alone costs more than a whole
one-shot transition (tests check the results against ``Rotation``).
"""

import numpy as np

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


# The Hamilton product as a table: component i of a * b is the sum over k of
# a[_A[i, k]] * b[_B[i, k]] * _SIGN[i, k], term for term as written out in mul.
_A = np.array([[3, 0, 1, 2]] * 4)
_B = np.array([[0, 3, 2, 1], [1, 2, 3, 0], [2, 1, 0, 3], [3, 0, 1, 2]])
_SIGN = np.array([[1, 1, 1, -1], [1, -1, 1, 1], [1, 1, -1, 1], [1, -1, -1, -1]], dtype=float)
SMALL = 1600  # array elements up to which the table form is the faster


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    if np.size(a) <= SMALL and np.size(b) <= SMALL:
        # Small arrays (a pose, a few joints over a transition's frames) cost numpy per
        # call, not per element: the table's five calls beat the thirty below. numpy sums
        # the four terms one by one in this order, so both give the same bits.
        return np.sum(a[..., _A] * b[..., _B] * _SIGN, axis=-1)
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
    # v + 2w (u x v) + 2 u x (u x v), u the vector part.
    u = q[..., :3]
    t = 2.0 * cross(u, v)
    return v + q[..., 3:] * t + cross(u, t)


_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of 3-vectors (..., 3), broadcasting (``np.cross`` costs several
    times more on the small arrays forward kinematics and IK work on)."""
    return a[..., _NEXT] * b[..., _AFTER] - a[..., _AFTER] * b[..., _NEXT]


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
    e = _canonical_euler(order, q)
    alt = np.stack([e[..., 0] + 180.0, 180.0 - e[..., 1], e[..., 2] + 180.0], axis=-1)
    return np.stack([e, alt], axis=0)


def _canonical_euler(order: str, q: np.ndarray) -> np.ndarray:
    """scipy's ``Rotation.from_quat(q).as_euler(order, degrees=True)`` for an intrinsic
    Tait-Bryan ``order``: the method of Bernardes and Viollet (2022, "Quaternion to
    Euler angles conversion: a direct, general and computationally efficient
    method") as scipy implements it, step for step. At gimbal lock (middle angle
    within 1e-7 rad of +-90 degrees) the last angle is set to zero, as scipy does."""
    q = np.asarray(q, float)
    q = q / np.sqrt(q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2]
                    + q[..., 3] * q[..., 3])[..., None]
    # An intrinsic order is the extrinsic one reversed; (i, j, k) is a permutation of the axes.
    i, j, k = ("XYZ".index(axis) for axis in reversed(order))
    sign = (i - j) * (j - k) * (k - i) // 2  # +1 for an even permutation, -1 for odd
    a = q[..., 3] - q[..., j]
    b = q[..., i] + q[..., k] * sign
    c = q[..., j] + q[..., 3]
    d = q[..., k] * sign - q[..., i]
    middle = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    half_sum, half_diff = np.arctan2(b, a), np.arctan2(d, c)
    at_zero = np.abs(middle) <= 1e-7
    locked = at_zero | (np.abs(middle - np.pi) <= 1e-7)
    first = np.where(locked, np.where(at_zero, 2.0 * half_sum, 2.0 * half_diff), half_sum + half_diff) * sign
    last = np.where(locked, 0.0, half_sum - half_diff)
    out = np.stack([first, middle - 0.5 * np.pi, last], axis=-1)
    out = np.where(out < -np.pi, out + 2.0 * np.pi, np.where(out > np.pi, out - 2.0 * np.pi, out))
    return np.rad2deg(out)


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


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4), normalised first
    (as ``Rotation.from_quat(q).as_matrix()``)."""
    q = normalize(np.asarray(q, float))
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, xz, xw, yz, yw, zw = x * y, x * z, x * w, y * z, y * w, z * w
    return np.stack([
        np.stack([xx - yy - zz + ww, 2.0 * (xy - zw), 2.0 * (xz + yw)], axis=-1),
        np.stack([2.0 * (xy + zw), -xx + yy - zz + ww, 2.0 * (yz - xw)], axis=-1),
        np.stack([2.0 * (xz - yw), 2.0 * (yz + xw), -xx - yy + zz + ww], axis=-1),
    ], axis=-2)


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation matrices (..., 3, 3), as
    ``Rotation.from_matrix(m).as_quat()``: a matrix that is not orthonormal by
    scipy's test (``m m^T`` off the identity by more than 1e-12, 1e-5 on the
    diagonal) is first replaced by the nearest rotation (``U Vt`` of its SVD);
    then Shepperd's method works from the largest of the trace and the diagonal
    for accuracy."""
    m = np.array(m, float)
    gram = m @ np.swapaxes(m, -1, -2)
    skew = ~np.all(np.abs(gram - np.eye(3)) <= 1e-12 + 1e-5 * np.eye(3), axis=(-2, -1))
    if np.any(skew):
        u, _, vt = np.linalg.svd(m[skew])
        m[skew] = u @ vt
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    choice = np.argmax(np.stack([m[..., 0, 0], m[..., 1, 1], m[..., 2, 2], trace], axis=-1), axis=-1)
    q = np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1],
                  1.0 + trace], axis=-1)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        big = np.empty_like(q)
        big[..., i] = 1.0 - trace + 2.0 * m[..., i, i]
        big[..., j] = m[..., j, i] + m[..., i, j]
        big[..., k] = m[..., k, i] + m[..., i, k]
        big[..., 3] = m[..., k, j] - m[..., j, k]
        q = np.where((choice == i)[..., None], big, q)
    return normalize(q)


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
