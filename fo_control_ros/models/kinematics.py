"""Attitude kinematics: ZYX Euler angles, body rates, quaternions (ROS-free, used by nodes too).

Conventions (aerospace / PX4 / MAVLink): body frame FRD (x forward, y right, z down), world NED.
Euler angles a = (phi, theta, psi) = (roll, pitch, yaw), rotation R = Rz(psi) Ry(theta) Rx(phi)
maps body vectors to world. Quaternions are (w, x, y, z) with w >= 0 after euler_to_quaternion,
the same rotation as R (Hamilton product, q = qz(psi) * qy(theta) * qx(phi)).

Every function accepts a single vector (3,) / (4,) or a stack (..., 3) / (..., 4) and
broadcasts over the leading axes.

    a_dot = W(a) omega,  W = [[1, s(phi) t(theta), c(phi) t(theta)],
                              [0, c(phi),          -s(phi)        ],
                              [0, s(phi)/c(theta),  c(phi)/c(theta)]]
    omega = N(a) a_dot,  N = W^-1 = [[1,  0,       -s(theta)      ],
                                     [0,  c(phi),   s(phi) c(theta)],
                                     [0, -s(phi),   c(phi) c(theta)]]
W is singular at theta = +-pi/2 (gimbal lock); the thesis restricts |theta| < pi/2.
"""
import math

import numpy as np


def _split3(v):
    v = np.asarray(v, dtype=float)
    if v.shape[-1] != 3:
        raise ValueError(f'expected a 3-vector (last axis 3), got shape {v.shape}')
    return v, v[..., 0], v[..., 1], v[..., 2]


def euler_rates_matrix(angles) -> np.ndarray:
    """W(a), shape (..., 3, 3)."""
    _, phi, theta, _ = _split3(angles)
    sp, cp = np.sin(phi), np.cos(phi)
    tt, ct = np.tan(theta), np.cos(theta)
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    return np.stack([
        np.stack([one, sp * tt, cp * tt], -1),
        np.stack([zero, cp, -sp], -1),
        np.stack([zero, sp / ct, cp / ct], -1),
    ], -2)


def _single(v):
    if isinstance(v, np.ndarray):
        return v.shape == (3,)
    return isinstance(v,
                      (list, tuple)) and len(v) == 3 and not any(hasattr(x, '__len__') for x in v)


def euler_rates(angles, body_rates) -> np.ndarray:
    """a_dot = W(a) omega (Euler-angle rates from body rates)."""
    if _single(angles) and _single(body_rates):
        # one vector (every control step): plain floats are ~10x faster than the broadcast path
        return np.array(euler_rates_floats(float(angles[0]), float(angles[1]),
                                           float(body_rates[0]),
                                           float(body_rates[1]), float(body_rates[2])))
    _, phi, theta, _ = _split3(angles)
    _, p, q, r = _split3(body_rates)
    sp, cp = np.sin(phi), np.cos(phi)
    ct, tt = np.cos(theta), np.tan(theta)
    return np.stack([p + sp * tt * q + cp * tt * r,
                     cp * q - sp * r,
                     (sp * q + cp * r) / ct], -1)


def euler_rates_floats(phi: float, theta: float, p: float, q: float, r: float) -> list:
    """euler_rates for one sample in plain floats: [phi_dot, theta_dot, psi_dot] (the same floats
    as euler_rates of that sample; the offline runner calls it every step)."""
    sp, cp, ct = math.sin(phi), math.cos(phi), math.cos(theta)
    a = sp * q + cp * r
    return [p + a * math.sin(theta) / ct, cp * q - sp * r, a / ct]


def body_rates_floats(phi: float, theta: float, dphi: float, dtheta: float,
                      dpsi: float) -> list:
    """body_rates_from_euler_rates for one sample in plain floats: [p, q, r]."""
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return [dphi - st * dpsi, cp * dtheta + sp * ct * dpsi, -sp * dtheta + cp * ct * dpsi]


def body_rates_from_euler_rates(angles, angle_rates) -> np.ndarray:
    """omega = N(a) a_dot, the inverse of euler_rates."""
    _, phi, theta, _ = _split3(angles)
    _, dphi, dtheta, dpsi = _split3(angle_rates)
    sp, cp = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    return np.stack([dphi - st * dpsi,
                     cp * dtheta + sp * ct * dpsi,
                     -sp * dtheta + cp * ct * dpsi], -1)


def euler_to_quaternion(angles) -> np.ndarray:
    """(w, x, y, z) of R = Rz(psi) Ry(theta) Rx(phi), with w >= 0."""
    _, phi, theta, psi = _split3(angles)
    cr, sr = np.cos(phi / 2), np.sin(phi / 2)
    cp, sp = np.cos(theta / 2), np.sin(theta / 2)
    cy, sy = np.cos(psi / 2), np.sin(psi / 2)
    q = np.stack([cr * cp * cy + sr * sp * sy,
                  sr * cp * cy - cr * sp * sy,
                  cr * sp * cy + sr * cp * sy,
                  cr * cp * sy - sr * sp * cy], -1)
    return np.where(q[..., :1] < 0, -q, q)


def quaternion_to_euler(q) -> np.ndarray:
    """ZYX Euler angles (phi, theta, psi) of a quaternion (w, x, y, z); normalises q first.

    Returns phi, psi in (-pi, pi], theta in [-pi/2, pi/2].
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 4:
        raise ValueError(f'expected a quaternion (w, x, y, z) (last axis 4), got shape {q.shape}')
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0) or not np.all(np.isfinite(n)):
        raise ValueError('quaternion must be finite and non-zero')
    w, x, y, z = np.moveaxis(q / n, -1, 0)
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([phi, theta, psi], -1)


def rotation_matrix(angles) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi) (body -> world), shape (..., 3, 3)."""
    _, phi, theta, psi = _split3(angles)
    cr, sr = np.cos(phi), np.sin(phi)
    cp, sp = np.cos(theta), np.sin(theta)
    cy, sy = np.cos(psi), np.sin(psi)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
        np.stack([-sp, cp * sr, cp * cr], -1),
    ], -2)


def quaternion_to_rotation_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z), shape (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def wrap_angle(a):
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)
