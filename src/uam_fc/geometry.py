"""Rotations and small math used everywhere in uam-fc.

Conventions (project-wide, docs/conventions.md):

* Quaternions are Hamilton, scalar first, ``q_wxyz = [w, x, y, z]``.
* A vehicle attitude quaternion rotates body (FRD) vectors into the world (NED):
  ``v_ned = rotate(q_wxyz, v_frd)``; ``R_ned_frd = quat_to_rotmat(q_wxyz)``.
  The thesis' matrix ``C`` (inertial to body) is ``R_ned_frd.T``.
* Euler angles are the aerospace Z-Y-X sequence (yaw, pitch, roll), radians.

Every function is pure and accepts any array-like of floats. Functions return new
``numpy`` arrays of ``float`` and never modify their inputs.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "quat_mul",
    "quat_conj",
    "quat_inv",
    "quat_normalize",
    "quat_rotate",
    "quat_rotate_inv",
    "quat_to_rotmat",
    "rotmat9",
    "rotmat_to_quat",
    "quat_from_euler",
    "quat_to_euler",
    "quat_error",
    "quat_from_axis_angle",
    "quat_integrate",
    "rpy_to_rotmat",
    "skew",
    "sat",
]


def quat_mul(p, q) -> np.ndarray:
    """Hamilton product ``p * q`` of two ``[w, x, y, z]`` quaternions.

    Composition: if ``p`` maps frame B to A and ``q`` maps C to B, ``p * q`` maps C to A.
    """
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    return np.array(
        (
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ),
        dtype=float,
    )


def quat_conj(q) -> np.ndarray:
    """Conjugate ``[w, -x, -y, -z]``; the inverse of a unit quaternion."""
    return np.array((q[0], -q[1], -q[2], -q[3]), dtype=float)


def quat_inv(q) -> np.ndarray:
    """Inverse ``conj(q) / |q|^2`` of any non-zero quaternion.

    Raises ``ValueError`` for a zero (or non-finite) quaternion.
    """
    n2 = float(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not (n2 > 0.0 and math.isfinite(n2)):
        raise ValueError(f"cannot invert quaternion {list(q)}")
    return quat_conj(q) / n2


def quat_normalize(q) -> np.ndarray:
    """Unit quaternion with the same direction, scalar part made non-negative.

    Raises ``ValueError`` for a zero or non-finite quaternion.
    """
    q = np.asarray(q, dtype=float)
    n = math.sqrt(float(q @ q))
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f"cannot normalize quaternion {q.tolist()}")
    q = q / n
    return -q if q[0] < 0.0 else q


def quat_to_rotmat(q) -> np.ndarray:
    """Rotation matrix ``R`` (3x3) of a unit quaternion: ``R @ v == quat_rotate(q, v)``.

    For a vehicle attitude this is ``R_ned_frd``.
    """
    w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return np.array(
        (
            (1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)),
            (2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)),
            (2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)),
        )
    )


def rotmat9(w: float, x: float, y: float, z: float) -> tuple:
    """``quat_to_rotmat`` as a row-major 9-tuple of floats, for hot paths that avoid numpy."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (
        1.0 - 2.0 * (yy + zz),
        2.0 * (xy - wz),
        2.0 * (xz + wy),
        2.0 * (xy + wz),
        1.0 - 2.0 * (xx + zz),
        2.0 * (yz - wx),
        2.0 * (xz - wy),
        2.0 * (yz + wx),
        1.0 - 2.0 * (xx + yy),
    )


def rotmat_to_quat(R) -> np.ndarray:
    """Unit quaternion (``w >= 0``) of a proper rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[0, 0], R[1, 1], R[2, 2]
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s)
    return quat_normalize(q)


def quat_rotate(q, v) -> np.ndarray:
    """Rotate the 3-vector ``v`` by the unit quaternion ``q`` (``q * v * q^-1``)."""
    w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    # t = 2 * (q_vec x v); v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.array(
        (
            vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx),
        )
    )


def quat_rotate_inv(q, v) -> np.ndarray:
    """Rotate ``v`` by the inverse of the unit quaternion ``q`` (NED to FRD for an attitude)."""
    return quat_rotate((q[0], -q[1], -q[2], -q[3]), v)


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion of the Z-Y-X (yaw, then pitch, then roll) Euler angles, radians."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return quat_normalize(
        (
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        )
    )


def quat_to_euler(q) -> np.ndarray:
    """Z-Y-X Euler angles ``[roll, pitch, yaw]`` (radians) of a unit quaternion.

    Pitch is in ``[-pi/2, pi/2]``; at gimbal lock (pitch = +-pi/2) yaw is reported as 0
    and roll absorbs the remaining rotation.
    """
    w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    sp = 2.0 * (w * y - z * x)
    if abs(sp) >= 1.0 - 1e-12:
        # Gimbal lock: only roll -+ yaw is defined; report yaw = 0 and put it all in roll.
        pitch = math.copysign(math.pi / 2.0, sp)
        roll = 2.0 * math.atan2(x, w)
        roll = math.atan2(math.sin(roll), math.cos(roll))
        return np.array((roll, pitch, 0.0))
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(sp)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array((roll, pitch, yaw))


def quat_error(q_d, q) -> np.ndarray:
    """Error quaternion of Eq. 6, ``q_e = q_d^-1 * q``, taken the short way (``w >= 0``).

    ``q_e`` is the rotation from the desired body frame to the actual body frame,
    expressed in the desired body frame; its vector part ``q_e[1:]`` is what the
    attitude law of Eq. 5 feeds back. Both inputs must be unit quaternions.
    """
    e = quat_mul(quat_conj(q_d), q)
    return -e if e[0] < 0.0 else e


def quat_from_axis_angle(axis, angle: float) -> np.ndarray:
    """Quaternion of a rotation by ``angle`` (rad) about the unit-normalised ``axis``."""
    axis = np.asarray(axis, dtype=float)
    n = math.sqrt(float(axis @ axis))
    if n == 0.0:
        return np.array((1.0, 0.0, 0.0, 0.0))
    s = math.sin(0.5 * angle) / n
    return np.array((math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s))


def quat_integrate(q, omega_body, dt: float) -> np.ndarray:
    """Advance an attitude by a constant body rate ``omega_body`` (rad/s) over ``dt`` (s).

    Integrates on the manifold (``q * exp(omega dt / 2)``) and renormalises; never adds
    quaternions.
    """
    wx, wy, wz = float(omega_body[0]), float(omega_body[1]), float(omega_body[2])
    rate = math.sqrt(wx * wx + wy * wy + wz * wz)
    half = 0.5 * rate * dt
    if rate * dt < 1e-12:
        dq = (1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt)
    else:
        s = math.sin(half) / rate
        dq = (math.cos(half), wx * s, wy * s, wz * s)
    return quat_normalize(quat_mul(q, dq))


def rpy_to_rotmat(rpy) -> np.ndarray:
    """Rotation matrix of fixed-axis roll-pitch-yaw angles: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return quat_to_rotmat(quat_from_euler(float(rpy[0]), float(rpy[1]), float(rpy[2])))


def skew(v) -> np.ndarray:
    """The 3x3 matrix ``S`` with ``S @ u == cross(v, u)``."""
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    return np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))


def sat(x, limit):
    """Saturation ``sat_M(x) = clip(x, -M, M)``, elementwise; ``limit`` must be ``>= 0``.

    Works on scalars (returns ``float``) and arrays (returns an array), with a scalar
    or per-element limit, as in the nested saturations of Eq. 5.
    """
    if np.ndim(x) == 0 and np.ndim(limit) == 0:
        x = float(x)
        limit = float(limit)
        return limit if x > limit else (-limit if x < -limit else x)
    limit = np.asarray(limit, dtype=float)
    return np.clip(np.asarray(x, dtype=float), -limit, limit)
