"""Altitude hold for the attitude phase: the thrust field of body-rate setpoints (ROS-free).

PX4 in OFFBOARD with body-rate setpoints, and ArduCopter with GUID_OPTIONS bit 3 (thrust as
throttle), take the thrust as normalised collective thrust and do not hold altitude. A constant
hover thrust sinks as soon as the vehicle tilts (the vertical share is T cos(roll) cos(pitch)) and
whenever the hover estimate is off. Here a PID on the altitude above the phase's start (from the
autopilot's LOCAL_POSITION_NED) gives a vertical acceleration, which becomes thrust around the
autopilot's hover thrust (MPC_THR_HOVER / MOT_THST_HOVER), divided by the tilt's cosine:

    a = kp (h_ref - h) - kd v_up + ki integral(h_ref - h)
    T = hover (1 + a / g) / max(cos(roll) cos(pitch), cos_min),  clipped to [t_min, t_max]

The integrator absorbs the error of the hover estimate (0.489 measured on PX4's SIH quad against
MPC_THR_HOVER 0.5); it stops integrating while the thrust is clipped. The default gains put the
closed loop's poles at -1, -2, -2 (s^3 + 5 s^2 + 8 s + 4): on PX4 SITL they held a 20 s thesis
phase within 0.15 m, where gains with poles near -0.3 let slow disturbances move it 0.4 m.

ArduCopter's default (bit 3 clear) reads the thrust as a climb rate, 0.5 = hold: mode
'climb_rate' then sends 0.5 + kp_rate (h_ref - h) / (2 v_max), which corrects the slow drift of a
held climb rate.
"""
import math

G = 9.80665
HOLD_MODES = ('off', 'thrust', 'climb_rate')


class VerticalHold:
    def __init__(self, hover=0.5, mode='thrust', kp=8.0, kd=5.0, ki=4.0, t_min=0.08, t_max=0.92,
                 cos_min=0.5, v_max=2.5, kp_rate=1.0, max_age=0.5):
        if mode not in HOLD_MODES:
            raise ValueError(f'altitude_hold: expected one of {HOLD_MODES}, got {mode!r}')
        if not (math.isfinite(hover) and 0.05 <= hover <= 0.95):
            raise ValueError(f'hover thrust: expected a number in [0.05, 0.95], got {hover!r}')
        self.mode, self.hover = mode, float(hover)
        self.kp, self.kd, self.ki = kp, kd, ki
        self.t_min, self.t_max, self.cos_min = t_min, t_max, cos_min
        self.v_max, self.kp_rate, self.max_age = v_max, kp_rate, max_age
        self.h_ref = None          # m up, set at engage()
        self.h = self.v = None     # newest altitude (m up) and climb rate (m/s up)
        self.t_pos = None          # monotonic s of the newest position
        self.t_ms = None           # autopilot's time_boot_ms of the newest position
        self.integral = 0.0
        self._clipped = False
        self.h_min = self.h_max = None   # altitude range since engage()

    def configure(self, hover, mode):
        """New hover thrust and mode (the autopilot's answer), keeping the newest position."""
        if mode not in HOLD_MODES:
            raise ValueError(f'altitude_hold: expected one of {HOLD_MODES}, got {mode!r}')
        if not (math.isfinite(hover) and 0.05 <= hover <= 0.95):
            raise ValueError(f'hover thrust: expected a number in [0.05, 0.95], got {hover!r}')
        self.hover, self.mode = float(hover), mode
        self.h_ref = None

    def on_position(self, time_boot_ms, z_down, vz_down, received):
        """A LOCAL_POSITION_NED sample (NED: z and vz point down)."""
        h, v = -float(z_down), -float(vz_down)
        if not (math.isfinite(h) and math.isfinite(v)):
            return
        if self.h_ref is not None and self.t_ms is not None and not self._clipped:
            dt = (int(time_boot_ms) - self.t_ms) / 1000.0
            if 0.0 < dt < 0.5:
                self.integral += (self.h_ref - h) * dt
                lim = 0.3 * G / max(self.ki, 1e-9)        # the integral's share: at most 0.3 g
                self.integral = max(-lim, min(lim, self.integral))
        self.h, self.v, self.t_pos, self.t_ms = h, v, received, int(time_boot_ms)
        if self.h_ref is not None:
            self.h_min = h if self.h_min is None else min(self.h_min, h)
            self.h_max = h if self.h_max is None else max(self.h_max, h)

    def engage(self):
        """Hold the current altitude from now on (False if no position has been received)."""
        if self.mode == 'off' or self.h is None:
            return False
        self.h_ref, self.integral = self.h, 0.0
        self.h_min = self.h_max = self.h
        return True

    def release(self):
        self.h_ref = None

    @property
    def active(self) -> bool:
        return self.h_ref is not None

    def thrust(self, roll, pitch, now, fallback):
        """The thrust field for a setpoint sent at monotonic `now`: `fallback` when not engaged or
        the position is older than max_age s (a lost estimate: the constant is safer than a loop on
        stale data)."""
        if self.h_ref is None or self.t_pos is None or now - self.t_pos > self.max_age:
            return fallback
        e = self.h_ref - self.h
        if self.mode == 'climb_rate':
            return max(0.0, min(1.0, 0.5 + self.kp_rate * e / (2.0 * self.v_max)))
        a = self.kp * e - self.kd * self.v + self.ki * self.integral
        c = max(self.cos_min, math.cos(roll) * math.cos(pitch))
        t = self.hover * (1.0 + a / G) / c
        self._clipped = not (self.t_min <= t <= self.t_max)
        return max(self.t_min, min(self.t_max, t))
