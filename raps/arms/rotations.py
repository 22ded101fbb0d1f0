"""Small quaternion helpers, (w, x, y, z) convention, numpy only (vectorised where it pays)."""

from __future__ import annotations

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (apply b, then a)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def axis_angle_quat(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    half = 0.5 * angle
    return np.concatenate([[np.cos(half)], np.sin(half) * axis])


def rpy_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation R = Rz(yaw) Ry(pitch) Rx(roll) as a quaternion."""
    qx = axis_angle_quat([1.0, 0.0, 0.0], roll)
    qy = axis_angle_quat([0.0, 1.0, 0.0], pitch)
    qz = axis_angle_quat([0.0, 0.0, 1.0], yaw)
    return quat_mul(qz, quat_mul(qy, qx))


def normalize(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation angle (rad, in [0, pi]) between two orientations."""
    d = abs(float(np.dot(normalize(a), normalize(b))))
    return 2.0 * float(np.arccos(min(1.0, d)))


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vector v by unit quaternion q."""
    qv = np.concatenate([[0.0], v])
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return quat_mul(quat_mul(q, qv), conj)[1:]


def slerp(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spherical interpolation from a to b at fractions s (shape (N,)); returns (N, 4)."""
    a, b = normalize(a), normalize(b)
    dot = float(np.dot(a, b))
    if dot < 0.0:  # take the short way round
        b, dot = -b, -dot
    s = np.asarray(s, dtype=np.float64)[:, None]
    if dot > 0.9995:
        return normalize(a + s * (b - a))
    theta = np.arccos(dot)
    return (np.sin((1.0 - s) * theta) * a + np.sin(s * theta) * b) / np.sin(theta)
