"""The SITL vehicle's own flight controller, PX4 structure: attitude P -> body-rate PID -> torque.

PX4's MulticopterRateControl computes a normalised torque from the body-rate error with a PID
(derivative on the measured rate, integrator with a limit and anti-windup at saturation) plus a
feed-forward of the rate setpoint. Here the same structure works in physical units: the PID
output is an angular acceleration (rad/s^2) multiplied by the inertia, so one gain set suits any
vehicle. The attitude stage (PX4 MC_*_P) turns an angle error into a body-rate setpoint; it is
what levels the vehicle when offboard setpoints stop.
"""
from dataclasses import dataclass

import numpy as np

from fo_control_ros.models import kinematics


@dataclass
class RateGains:
    p: tuple = (20.0, 20.0, 12.0)        # 1/s: angular acceleration per rad/s of rate error
    i: tuple = (40.0, 40.0, 20.0)        # 1/s^2
    d: tuple = (0.0, 0.0, 0.0)           # s (on the measured angular acceleration)
    ff: tuple = (0.0, 0.0, 0.0)          # s^-1 feed-forward of the rate setpoint
    i_limit: tuple = (30.0, 30.0, 30.0)  # rad/s^2 bound on the integrator's contribution
    att_p: tuple = (6.5, 6.5, 2.8)       # 1/s attitude P (PX4 MC_ROLL_P, MC_PITCH_P, MC_YAW_P)
    max_rate: tuple = (3.8, 3.8, 3.5)    # rad/s body-rate setpoint limit (PX4 ~220/200 deg/s)

    @classmethod
    def from_dict(cls, data: dict | None) -> 'RateGains':
        data = dict(data or {})
        names = set(cls.__dataclass_fields__)
        for k, v in data.items():
            if k not in names:
                raise ValueError(f'rate_gains: unknown key {k!r} (accepted: {sorted(names)})')
            arr = np.asarray(v, float).reshape(-1)
            if arr.size not in (1, 3) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValueError(f'rate_gains.{k}: expected 1 or 3 finite numbers >= 0, got {v!r}')
            data[k] = tuple(np.broadcast_to(arr, (3,)).tolist())
        return cls(**data)


class RateController:
    """Body-rate PID with the PX4 structure, producing body torque (N m) at a fixed step dt."""

    def __init__(self, inertia, torque_limit, dt: float, gains: RateGains | None = None):
        self.J = np.asarray(inertia, float)
        self.torque_limit = np.asarray(torque_limit, float)
        self.dt = float(dt)
        self.set_gains(gains or RateGains())
        self.reset()

    def set_gains(self, gains: RateGains | None = None, **fields):
        """Replace the gains (whole, or named fields of them: the parameter protocol sets one
        value at a time). The integrator keeps its state."""
        from dataclasses import replace
        g = gains if gains is not None else self.g
        self.g = replace(g, **fields) if fields else g
        self._p, self._i, self._d = (np.asarray(x, float) for x in (self.g.p, self.g.i, self.g.d))
        self._ff, self._ilim = np.asarray(self.g.ff, float), np.asarray(self.g.i_limit, float)

    def reset(self):
        self.integral = np.zeros(3)
        self._last_rate = None
        self.saturated = np.zeros(3, bool)

    def rate_setpoint_from_attitude(self, angles, angles_sp) -> np.ndarray:
        """Attitude P stage: Euler-angle error -> body-rate setpoint (limited)."""
        err = kinematics.wrap_angle(np.asarray(angles_sp, float) - np.asarray(angles, float))
        euler_rate_sp = np.asarray(self.g.att_p) * err
        rate_sp = kinematics.body_rates_from_euler_rates(angles, euler_rate_sp)
        lim = np.asarray(self.g.max_rate)
        return np.clip(rate_sp, -lim, lim)

    def step(self, rate_sp, rate) -> np.ndarray:
        rate_sp = np.asarray(rate_sp, float)
        rate = np.asarray(rate, float)
        err = rate_sp - rate
        accel = np.zeros(3) if self._last_rate is None else (rate - self._last_rate) / self.dt
        self._last_rate = rate.copy()
        alpha = self._p * err + self.integral - self._d * accel + self._ff * rate_sp
        torque = self.J @ alpha
        # Coriolis feed-forward so the loop sees a plain double integrator, as a tuned PX4 does.
        torque = torque + np.cross(rate, self.J @ rate)
        sat = np.abs(torque) >= self.torque_limit
        torque = np.clip(torque, -self.torque_limit, self.torque_limit)
        # Anti-windup: do not integrate further into a saturated direction.
        grow = ~(sat & (np.sign(err) == np.sign(torque)))
        self.integral = np.where(grow, self.integral + self._i * err * self.dt, self.integral)
        self.integral = np.clip(self.integral, -self._ilim, self._ilim)
        self.saturated = sat
        return torque
