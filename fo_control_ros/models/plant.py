"""Quadrotor attitude plant (thesis eqs 1.59-1.61, DESIGN section 3) with its actuator chain.

    J omega_dot = -omega x (J omega) + tau + tau_dist,    a_dot = W(a) omega   (ZYX, kinematics.py)

One `step(torque_cmd)` advances dt (fixed step RK4 over the rigid body and the rotor states together)
in this order:
  1. events due at t (inertia change) are applied;
  2. a non-finite command is rejected (counted in `rejected_commands`, the last finite one is held);
  3. input delay (FIFO of N_in = input_delay / dt commands, zeros at start);
  4. torque saturation to the vehicle's torque_limit;
  5. optional dead zone (source 003 eq. 3) per axis;
  6. actuator 'full' (the default): X mixer at the collective thrust (default m g) -> rotor speed
     commands clipped to [w_min, w_max], held over the step -> first-order motor lag
     dw/dt = (w_cmd - w) / tau, tau = tau_up when w_cmd > w else tau_down (integrated with the body)
     -> torque from the rotor speeds. actuator 'ideal': the dead-zoned, saturated command is
     applied directly (held over the step), i.e. exactly the thesis model;
  7. RK4 over [t, t + dt], constant/sine disturbances evaluated at the stage times, a pulse held
     over the whole step when the step's midpoint lies in [t0, t0 + duration);
  8. the measurement of the new state is formed (measurement delay, gyro bias/noise, angle noise
     from a seeded generator) and kept until the next step, so `measure()` is a pure read.

The fractional variant (options.fractional) replaces the rigid-body rate equation by
C D^alpha omega = J^-1(-omega x J omega + tau + tau_dist) on fo_control_ros.fractional.FDESolver
(rotor lag then advances exactly per step and the torque is held over the step; angles follow by
RK4 on a_dot = W(a) omega with omega linear over the step).

`applied_torque` is the torque acting at the end of the last step (saturated, dead-zoned, after the
motor lag), without disturbances; `disturbance_torque` is the disturbance at that time.
The angles are the integrated Euler angles (not wrapped to (-pi, pi]; the thesis model).
Measurement: t = plant time when it is delivered; angles (rad, ZYX, FRD/NED), body_rates (rad/s,
FRD), quaternion (w, x, y, z) of the measured angles, accel = specific force in FRD (0, 0, -T/m).
"""
import math
from collections import deque

import numpy as np

from . import kinematics
from .deadzone import DeadZone
from .options import PlantOptions
from .vehicle import Vehicle, load_vehicle, scale_inertia


class Measurement:
    """What the sensors deliver: t, angles (3,), body_rates (3,), quaternion (w,x,y,z), accel (3,).

    quaternion and accel are computed on first access (the offline runner never needs them)."""
    __slots__ = ('t', 'angles', 'body_rates', '_thrust_per_mass', '_q')

    def __init__(self, t, angles, body_rates, thrust_per_mass):
        self.t, self.angles, self.body_rates = t, angles, body_rates
        self._thrust_per_mass = thrust_per_mass
        self._q = None

    @property
    def quaternion(self) -> np.ndarray:
        if self._q is None:
            self._q = _quaternion(self.angles)
        return self._q

    @property
    def accel(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self._thrust_per_mass])

    def __repr__(self):
        return (f'Measurement(t={self.t!r}, angles={self.angles!r}, body_rates={self.body_rates!r}, '
                f'quaternion={self.quaternion!r}, accel={self.accel!r})')


def _quaternion(a):
    """euler_to_quaternion for one vector, in plain floats (called every step)."""
    cr, sr = math.cos(a[0] / 2), math.sin(a[0] / 2)
    cp, sp = math.cos(a[1] / 2), math.sin(a[1] / 2)
    cy, sy = math.cos(a[2] / 2), math.sin(a[2] / 2)
    q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
         cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
    return np.array([-v for v in q] if q[0] < 0 else q)


def fde_solver_class():
    """fo_control_ros.fractional.FDESolver (helper A's engine)."""
    try:
        from fo_control_ros.fractional import FDESolver
    except ImportError:   # the package may not re-export it yet
        from fo_control_ros.fractional.fde import FDESolver
    return FDESolver


def _delay_steps(seconds: float, dt: float, name: str) -> int:
    n = round(seconds / dt)
    if abs(n * dt - seconds) > 1e-9 * max(1.0, seconds):
        raise ValueError(f'{name} = {seconds} s must be a multiple of dt = {dt} s')
    return int(n)


class AttitudePlant:
    def __init__(self, vehicle: Vehicle | str = 'iris', dt: float = 1e-3, options=None):
        if isinstance(vehicle, str):
            vehicle = load_vehicle(vehicle)
        if not (isinstance(dt, (int, float)) and 0 < dt <= 0.1):
            raise ValueError(f'dt must be in (0, 0.1] s, got {dt!r}')
        self.vehicle, self.dt = vehicle, float(dt)
        self.options = o = PlantOptions.from_dict(options)
        self.ideal = o.actuator == 'ideal'
        self.thrust = vehicle.hover_thrust if o.thrust is None else o.thrust
        self.torque_limit = vehicle.torque_limit.copy()
        self._limit = tuple(map(float, self.torque_limit))
        self.dead_zone = None
        if o.dead_zone is not None:
            dz = o.dead_zone
            scale = self.torque_limit if dz['relative'] else 1.0
            self.dead_zone = DeadZone(dz['m_r'], dz['m_l'], dz['b_r'] * scale, dz['b_l'] * scale)
        self.n_in = _delay_steps(o.input_delay, self.dt, 'input_delay')
        self.n_meas = _delay_steps(o.measurement_delay, self.dt, 'measurement_delay')
        v = vehicle
        kt, km = v.k_thrust, v.k_moment
        # torque = sum_i c_i w_i^2 per axis (FRD): roll -y_i kt, pitch x_i kt, yaw spin_i km
        self._cx = tuple(-y * kt for y in v.rotor_xy[:, 1])
        self._cy = tuple(x * kt for x in v.rotor_xy[:, 0])
        self._cz = tuple(s * km for s in v.spin)
        self._dist = list(o.disturbances)
        self._binv = tuple(tuple(map(float, row)) for row in v.allocation_inv)
        self._fmin, self._fmax = kt * v.w_min ** 2, v.f_max
        self._fde = None
        self.reset()

    # ---- state -------------------------------------------------------------------------------
    def reset(self, angles0=(0.0, 0.0, 0.0), rates0=(0.0, 0.0, 0.0)):
        a0 = np.asarray(angles0, float).reshape(3)
        w0 = np.asarray(rates0, float).reshape(3)
        if not (np.all(np.isfinite(a0)) and np.all(np.isfinite(w0))):
            raise ValueError('initial angles and rates must be finite')
        if abs(a0[1]) >= math.pi / 2:
            raise ValueError(f'initial pitch must satisfy |theta| < pi/2, got {a0[1]}')
        self.k = 0
        self.t = 0.0
        self._t_mid = 0.5 * self.dt
        self._set_inertia(self.options.inertia_scale)
        self._events = deque(self.options.events)
        w_hover = self.vehicle.mix(self.thrust, np.zeros(3))
        self._x = [float(v) for v in (*w0, *a0, *([] if self.ideal else w_hover))]
        self._wcmd = tuple(map(float, w_hover))
        self._last_cmd = [0.0, 0.0, 0.0]
        self._in_fifo = deque([[0.0, 0.0, 0.0]] * self.n_in)
        self.rejected_commands = 0
        self._applied = (0.0, 0.0, 0.0)
        self._rng = np.random.default_rng(self.options.seed)
        o = self.options
        self._angle_noise = bool(np.any(o.angle_noise > 0))
        self._gyro_noise = bool(np.any(o.gyro_noise > 0))
        self._gyro_bias = bool(np.any(o.gyro_bias != 0))
        self._meas_fifo = deque()
        if self.options.fractional is not None:
            self._init_fractional()
        self._push_measurement()

    def _set_inertia(self, s):
        self.inertia = scale_inertia(self.vehicle.inertia, s)
        self._J = tuple(map(float, self.inertia.ravel()))
        self._Ji = tuple(map(float, np.linalg.inv(self.inertia).ravel()))

    @property
    def body_rates(self) -> np.ndarray:
        return np.array(self._x[0:3])

    @property
    def angles(self) -> np.ndarray:
        return np.array(self._x[3:6])

    # ---- dynamics ----------------------------------------------------------------------------
    def _disturbance(self, t, t_mid=None):
        # pulses are held over a whole step (evaluated at the step midpoint t_mid) so a pulse on the
        # time grid delivers exactly torque * duration; constant and sine are evaluated at t.
        if not self._dist:
            return (0.0, 0.0, 0.0)
        dx = dy = dz = 0.0
        for d in self._dist:
            a, b, c = d.at(t_mid if (d.type == 'pulse' and t_mid is not None) else t)
            dx += a
            dy += b
            dz += c
        return (dx, dy, dz)

    def _mix(self, tau):
        """Vehicle.mix in plain floats: rotor speed commands for (thrust, tau), clipped."""
        v = (self.thrust, tau[0], tau[1], tau[2])
        kt, lo, hi = self.vehicle.k_thrust, self._fmin, self._fmax
        out = []
        for b in self._binv:
            f = b[0] * v[0] + b[1] * v[1] + b[2] * v[2] + b[3] * v[3]
            out.append(math.sqrt((lo if f < lo else hi if f > hi else f) / kt))
        return tuple(out)

    def _rotor_torque(self, w):
        w0, w1, w2, w3 = w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3]
        cx, cy, cz = self._cx, self._cy, self._cz
        return (cx[0] * w0 + cx[1] * w1 + cx[2] * w2 + cx[3] * w3,
                cy[0] * w0 + cy[1] * w1 + cy[2] * w2 + cy[3] * w3,
                cz[0] * w0 + cz[1] * w1 + cz[2] * w2 + cz[3] * w3)

    def _omega_dot(self, p, q, r, tx, ty, tz):
        J, Ji = self._J, self._Ji
        h0 = J[0] * p + J[1] * q + J[2] * r
        h1 = J[3] * p + J[4] * q + J[5] * r
        h2 = J[6] * p + J[7] * q + J[8] * r
        mx = tx - (q * h2 - r * h1)
        my = ty - (r * h0 - p * h2)
        mz = tz - (p * h1 - q * h0)
        return (Ji[0] * mx + Ji[1] * my + Ji[2] * mz,
                Ji[3] * mx + Ji[4] * my + Ji[5] * mz,
                Ji[6] * mx + Ji[7] * my + Ji[8] * mz)

    @staticmethod
    def _euler_dot(p, q, r, phi, theta):
        sp, cp = math.sin(phi), math.cos(phi)
        ct = math.cos(theta)
        tt = math.sin(theta) / ct
        return (p + (sp * q + cp * r) * tt, cp * q - sp * r, (sp * q + cp * r) / ct)

    def _rk4(self, t, x, tau):
        """One classical RK4 step of the rigid body (+ rotor lag in 'full' mode), written out in
        plain floats because it runs every step: x = [p, q, r, phi, theta, psi (, w0..w3)]."""
        J0, J1, J2, J3, J4, J5, J6, J7, J8 = self._J
        I0, I1, I2, I3, I4, I5, I6, I7, I8 = self._Ji
        sin, cos = math.sin, math.cos
        h = self.dt
        h2 = h / 2
        if self._dist:
            dists = (self._disturbance(t, self._t_mid), self._disturbance(t + h2, self._t_mid),
                     self._disturbance(t + h, self._t_mid))
        else:
            dists = ((0.0, 0.0, 0.0),) * 3
        ideal = self.ideal
        if ideal:
            tx0, ty0, tz0 = tau
        else:
            cx0, cx1, cx2, cx3 = self._cx
            cy0, cy1, cy2, cy3 = self._cy
            cz0, cz1, cz2, cz3 = self._cz
            c0, c1, c2, c3 = self._wcmd
            up, down = self.vehicle.tau_up, self.vehicle.tau_down

        def f(s, d):
            p, q, r, phi, theta = s[0], s[1], s[2], s[3], s[4]
            if ideal:
                tx, ty, tz = tx0, ty0, tz0
            else:
                a0, a1, a2, a3 = s[6] * s[6], s[7] * s[7], s[8] * s[8], s[9] * s[9]
                tx = cx0 * a0 + cx1 * a1 + cx2 * a2 + cx3 * a3
                ty = cy0 * a0 + cy1 * a1 + cy2 * a2 + cy3 * a3
                tz = cz0 * a0 + cz1 * a1 + cz2 * a2 + cz3 * a3
            h0 = J0 * p + J1 * q + J2 * r
            h1 = J3 * p + J4 * q + J5 * r
            h2_ = J6 * p + J7 * q + J8 * r
            mx = tx + d[0] - (q * h2_ - r * h1)
            my = ty + d[1] - (r * h0 - p * h2_)
            mz = tz + d[2] - (p * h1 - q * h0)
            sp, cp, ct = sin(phi), cos(phi), cos(theta)
            a = sp * q + cp * r
            out = (I0 * mx + I1 * my + I2 * mz, I3 * mx + I4 * my + I5 * mz, I6 * mx + I7 * my + I8 * mz,
                   p + a * (sin(theta) / ct), cp * q - sp * r, a / ct)
            if ideal:
                return out
            w0, w1, w2, w3 = s[6], s[7], s[8], s[9]
            return out + ((c0 - w0) / (up if c0 > w0 else down), (c1 - w1) / (up if c1 > w1 else down),
                          (c2 - w2) / (up if c2 > w2 else down), (c3 - w3) / (up if c3 > w3 else down))

        k1 = f(x, dists[0])
        k2 = f([v + h2 * k for v, k in zip(x, k1)], dists[1])
        k3 = f([v + h2 * k for v, k in zip(x, k2)], dists[1])
        k4 = f([v + h * k for v, k in zip(x, k3)], dists[2])
        h6 = h / 6
        return [v + h6 * (a + 2 * b + 2 * c + d) for v, a, b, c, d in zip(x, k1, k2, k3, k4)]

    # ---- stepping ----------------------------------------------------------------------------
    def actuator_command(self, torque_cmd) -> np.ndarray:
        """Steps 2-5 of the step order: guard, delay, saturation, dead zone (advances the delay line)."""
        try:
            c = [float(v) for v in torque_cmd]
        except (TypeError, ValueError):
            c = []
        if len(c) != 3 or not all(map(math.isfinite, c)):
            self.rejected_commands += 1
            c = self._last_cmd
        self._last_cmd = c
        if self.n_in:
            self._in_fifo.append(c)
            c = self._in_fifo.popleft()
        lim = self._limit
        tau = [min(max(v, -m), m) for v, m in zip(c, lim)]
        if self.dead_zone is not None:
            tau = [float(v) for v in self.dead_zone(np.array(tau))]
        return tau

    def step(self, torque_cmd) -> None:
        while self._events and self._events[0].time <= self.t + 0.5 * self.dt:
            self._set_inertia(self._events.popleft().inertia_scale)
        tau = self.actuator_command(torque_cmd)
        self._t_mid = self.t + 0.5 * self.dt
        if not self.ideal:
            self._wcmd = self._mix(tau)
        if self._fde is not None:
            self._step_fractional(tau)
        else:
            self._x = self._rk4(self.t, self._x, tau)
        self.k += 1
        self.t = self.k * self.dt
        self._applied = tau if self.ideal else self._rotor_torque(self._x[6:10])
        self._push_measurement()

    @property
    def applied_torque(self) -> np.ndarray:
        """Torque acting at the end of the last step (after saturation, dead zone, motor lag)."""
        return np.array(self._applied)

    @property
    def rotor_speeds(self) -> np.ndarray:
        return np.array(self._x[6:10]) if not self.ideal else np.array(self._wcmd)

    @property
    def disturbance_torque(self) -> np.ndarray:
        return np.array(self._disturbance(self.t))

    # ---- fractional variant -----------------------------------------------------------------
    def _init_fractional(self):
        FDESolver = fde_solver_class()
        f = self.options.fractional

        def rhs(t, omega, u):
            d = self._disturbance(t, self._t_mid)
            return np.array(self._omega_dot(omega[0], omega[1], omega[2], u[0] + d[0], u[1] + d[1], u[2] + d[2]))

        self._fde = FDESolver(rhs, f['alpha'], self.dt, np.array(self._x[0:3]), memory=f['memory'])

    def _step_fractional(self, tau):
        if self.ideal:
            torque = tuple(tau)
        else:
            torque = self._rotor_torque(self._x[6:10])   # held over the step (zero-order hold)
            up, down = self.vehicle.tau_up, self.vehicle.tau_down
            self._x[6:10] = [wc + (w - wc) * math.exp(-self.dt / (up if wc > w else down))
                             for wc, w in zip(self._wcmd, self._x[6:10])]
        w_old = self._x[0:3]
        w_new = [float(v) for v in self._fde.step(np.array(torque))]
        # angles: RK4 on a_dot = W(a) omega(t), omega linear over the step
        h = self.dt

        def om(s):
            return [a + s * (b - a) for a, b in zip(w_old, w_new)]

        def f(s, a):
            p, q, r = om(s)
            return self._euler_dot(p, q, r, a[0], a[1])

        a = self._x[3:6]
        k1 = f(0.0, a)
        k2 = f(0.5, [x + h / 2 * y for x, y in zip(a, k1)])
        k3 = f(0.5, [x + h / 2 * y for x, y in zip(a, k2)])
        k4 = f(1.0, [x + h * y for x, y in zip(a, k3)])
        self._x[3:6] = [x + h / 6 * (b + 2 * c + 2 * d + e) for x, b, c, d, e in zip(a, k1, k2, k3, k4)]
        self._x[0:3] = w_new

    # ---- measurement -------------------------------------------------------------------------
    def _push_measurement(self):
        thrust = self.thrust if self.ideal else self.vehicle.k_thrust * sum(w * w for w in self._x[6:10])
        self._meas_fifo.append((self._x[3:6], self._x[0:3], thrust))
        while len(self._meas_fifo) > self.n_meas + 1:
            self._meas_fifo.popleft()
        angles, rates, thrust = self._meas_fifo[0]   # oldest = N_meas steps ago (initial state at start)
        # noise is drawn here, once per step, so measure() is a pure read and runs are reproducible
        angles = np.array(angles)
        rates = np.array(rates)
        if self._angle_noise:
            angles = angles + self.options.angle_noise * self._rng.standard_normal(3)
        if self._gyro_noise:
            rates = rates + self.options.gyro_noise * self._rng.standard_normal(3)
        if self._gyro_bias:
            rates = rates + self.options.gyro_bias
        self._raw = (self.t, angles, rates, thrust)
        self._measurement = None

    def measure(self) -> Measurement:
        if self._measurement is None:
            t, angles, rates, thrust = self._raw
            self._measurement = Measurement(t, angles, rates, thrust / self.vehicle.mass)
        return self._measurement

    def state(self) -> dict:
        return {'t': self.t, 'angles': self.angles, 'body_rates': self.body_rates,
                'rotor_speeds': self.rotor_speeds, 'applied_torque': self.applied_torque}
