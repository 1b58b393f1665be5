"""Quadrotor attitude plant (thesis eqs 1.59-1.61) with its actuator chain.

    J omega_dot = -omega x (J omega) + tau + tau_dist,    a_dot = W(a) omega   (ZYX, kinematics.py)

One `step(torque_cmd)` advances dt (fixed step RK4 over the rigid body and the rotor states
together) in this order:
  1. events due at t (inertia change) are applied;
  2. a non-finite command is rejected (counted in `rejected_commands`, the last finite one is
     held);
  3. input delay (FIFO of N_in = input_delay / dt commands, zeros at start);
  4. torque saturation to the vehicle's torque_limit;
  5. optional dead zone (source 003 eq. 3) per axis;
  6. actuator 'full' (the default): X mixer at the collective thrust (default m g) -> rotor speed
     commands clipped to [w_min, w_max], held over the step -> first-order motor lag
     dw/dt = (w_cmd - w) / tau, tau = tau_up when w_cmd > w else tau_down (integrated with the
     body)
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
        return (
            f'Measurement(t={self.t!r}, angles={self.angles!r}, body_rates={self.body_rates!r}, '
                f'quaternion={self.quaternion!r}, accel={self.accel!r})')


def _quaternion_floats(a) -> tuple:
    """euler_to_quaternion for one vector, in plain floats (called every step): (w, x, y, z)."""
    cr, sr = math.cos(a[0] / 2), math.sin(a[0] / 2)
    cp, sp = math.cos(a[1] / 2), math.sin(a[1] / 2)
    cy, sy = math.cos(a[2] / 2), math.sin(a[2] / 2)
    q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
         cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
    return (-q[0], -q[1], -q[2], -q[3]) if q[0] < 0 else q


def _quaternion(a):
    return np.array(_quaternion_floats(a))


def fde_solver_class():
    """fo_control_ros.fractional.FDESolver."""
    try:
        from fo_control_ros.fractional import FDESolver
    except ImportError:   # the package may not re-export it yet
        from fo_control_ros.fractional.fde import FDESolver
    return FDESolver


def _as_floats(v) -> list:
    """A torque command as a fresh list of floats ([] if it is not a sequence of numbers)."""
    if type(v) is np.ndarray and v.ndim == 1 and v.dtype == np.float64:
        return v.tolist()            # the same floats as float(x) for x in v, without the scalars
    try:
        return [float(x) for x in v]
    except (TypeError, ValueError):
        return []


def _delay_steps(seconds: float, dt: float, name: str) -> int:
    n = round(seconds / dt)
    if abs(n * dt - seconds) > 1e-9 * max(1.0, seconds):
        raise ValueError(f'{name} = {seconds} s must be a multiple of dt = {dt} s')
    return int(n)


def _rigid_body(J, Ji):
    """The rigid body's derivatives as one closure over the inertia J and its inverse Ji (both
    row-major 9-tuples): body(p, q, r, phi, theta, tx, ty, tz) -> (p_dot, q_dot, r_dot, phi_dot,
    theta_dot, psi_dot) for the total torque (tx, ty, tz): J omega_dot = tau - omega x J omega
    (thesis eqs 1.59-1.61). Plain floats: it runs four times a step."""
    J0, J1, J2, J3, J4, J5, J6, J7, J8 = J
    I0, I1, I2, I3, I4, I5, I6, I7, I8 = Ji
    sin, cos = math.sin, math.cos

    def body(p, q, r, phi, theta, tx, ty, tz):
        h0 = J0 * p + J1 * q + J2 * r
        h1 = J3 * p + J4 * q + J5 * r
        h2 = J6 * p + J7 * q + J8 * r
        mx = tx - (q * h2 - r * h1)
        my = ty - (r * h0 - p * h2)
        mz = tz - (p * h1 - q * h0)
        sp, cp, ct = sin(phi), cos(phi), cos(theta)
        a = sp * q + cp * r
        return (I0 * mx + I1 * my + I2 * mz, I3 * mx + I4 * my + I5 * mz,
                I6 * mx + I7 * my + I8 * mz,
                p + a * (sin(theta) / ct), cp * q - sp * r, a / ct)
    return body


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
            z = self.dead_zone
            # per-axis (m_r, m_l, b_r, b_l) floats: DeadZone.__call__ element by element, in plain
            # floats
            self._dz = tuple(zip(*(np.broadcast_to(np.asarray(v, float), (3,)).tolist()
                                   for v in (z.m_r, z.m_l, z.b_r, z.b_l))))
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
        self._body = _rigid_body(self._J, self._Ji)

    @property
    def body_rates(self) -> np.ndarray:
        return np.array(self._x[0:3])

    @property
    def angles(self) -> np.ndarray:
        return np.array(self._x[3:6])

    # ---- dynamics ----------------------------------------------------------------------------
    def _disturbance(self, t, t_mid=None):
        # pulses are held over a whole step (evaluated at the step midpoint t_mid) so a pulse on
        # the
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

    def _rk4(self, t, x, tau):
        """One classical RK4 step of the rigid body (+ rotor lag in 'full' mode), written out in
        plain floats because it runs every step: x = [p, q, r, phi, theta, psi (, w0..w3)].
        Stage derivatives are scalars from the one body() closure (no per-stage lists); each sum
        keeps the order of k1 + 2 k2 + 2 k3 + k4, so the result is the textbook RK4 to the last
        bit."""
        h = self.dt
        h2 = h / 2
        if self._dist:
            (da0, da1, da2), (db0, db1, db2), (dc0, dc1, dc2) = (
                self._disturbance(t, self._t_mid), self._disturbance(t + h2, self._t_mid),
                self._disturbance(t + h, self._t_mid))
        else:
            da0 = da1 = da2 = db0 = db1 = db2 = dc0 = dc1 = dc2 = 0.0

        h6 = h / 6
        body = self._body
        if self.ideal:
            # the thesis model
            tx, ty, tz = tau
            x0, x1, x2, x3, x4, x5 = x
            a0, a1, a2, a3, a4, a5 = body(x0, x1, x2, x3, x4, tx + da0, ty + da1, tz + da2)
            b0, b1, b2, b3, b4, b5 = body(x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3,
                                          x4 + h2 * a4, tx + db0, ty + db1, tz + db2)
            c0, c1, c2, c3, c4, c5 = body(x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3,
                                          x4 + h2 * b4, tx + db0, ty + db1, tz + db2)
            d0, d1, d2, d3, d4, d5 = body(x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3,
                                          x4 + h * c4, tx + dc0, ty + dc1, tz + dc2)
            return [x0 + h6 * (a0 + 2 * b0 + 2 * c0 + d0), x1 + h6 * (a1 + 2 * b1 + 2 * c1 + d1),
                    x2 + h6 * (a2 + 2 * b2 + 2 * c2 + d2), x3 + h6 * (a3 + 2 * b3 + 2 * c3 + d3),
                    x4 + h6 * (a4 + 2 * b4 + 2 * c4 + d4), x5 + h6 * (a5 + 2 * b5 + 2 * c5 + d5)]

        cx0, cx1, cx2, cx3 = self._cx
        cy0, cy1, cy2, cy3 = self._cy
        cz0, cz1, cz2, cz3 = self._cz
        m0, m1, m2, m3 = self._wcmd
        up, down = self.vehicle.tau_up, self.vehicle.tau_down

        def full(p, q, r, phi, theta, w0, w1, w2, w3, d0, d1, d2):
            # body with the torque of the rotor speeds, plus the motor lag of each rotor
            s0, s1, s2, s3 = w0 * w0, w1 * w1, w2 * w2, w3 * w3
            return body(p, q, r, phi, theta,
                        cx0 * s0 + cx1 * s1 + cx2 * s2 + cx3 * s3 + d0,
                        cy0 * s0 + cy1 * s1 + cy2 * s2 + cy3 * s3 + d1,
                        cz0 * s0 + cz1 * s1 + cz2 * s2 + cz3 * s3 + d2) + (
                (m0 - w0) / (up if m0 > w0 else down), (m1 - w1) / (up if m1 > w1 else down),
                (m2 - w2) / (up if m2 > w2 else down), (m3 - w3) / (up if m3 > w3 else down))

        x0, x1, x2, x3, x4, x5, x6, x7, x8, x9 = x
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = full(x0, x1, x2, x3, x4, x6, x7, x8, x9,
                                                      da0, da1, da2)
        b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = full(
            x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3, x4 + h2 * a4,
            x6 + h2 * a6, x7 + h2 * a7, x8 + h2 * a8, x9 + h2 * a9, db0, db1, db2)
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = full(
            x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3, x4 + h2 * b4,
            x6 + h2 * b6, x7 + h2 * b7, x8 + h2 * b8, x9 + h2 * b9, db0, db1, db2)
        d0, d1, d2, d3, d4, d5, d6, d7, d8, d9 = full(
            x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4,
            x6 + h * c6, x7 + h * c7, x8 + h * c8, x9 + h * c9, dc0, dc1, dc2)
        return [x0 + h6 * (a0 + 2 * b0 + 2 * c0 + d0), x1 + h6 * (a1 + 2 * b1 + 2 * c1 + d1),
                x2 + h6 * (a2 + 2 * b2 + 2 * c2 + d2), x3 + h6 * (a3 + 2 * b3 + 2 * c3 + d3),
                x4 + h6 * (a4 + 2 * b4 + 2 * c4 + d4), x5 + h6 * (a5 + 2 * b5 + 2 * c5 + d5),
                x6 + h6 * (a6 + 2 * b6 + 2 * c6 + d6), x7 + h6 * (a7 + 2 * b7 + 2 * c7 + d7),
                x8 + h6 * (a8 + 2 * b8 + 2 * c8 + d8), x9 + h6 * (a9 + 2 * b9 + 2 * c9 + d9)]

    # ---- stepping ----------------------------------------------------------------------------
    def actuator_command(self, torque_cmd) -> list:
        """Steps 2-5 of the step order: guard, delay, saturation, dead zone (advances the delay
        line)."""
        return self._command(_as_floats(torque_cmd))

    def _command(self, c: list) -> list:
        """actuator_command for a fresh list of floats (the plant keeps it)."""
        # a finite sum means every element is finite; otherwise check them one by one (overflow)
        if len(c) != 3 or not (math.isfinite(c[0] + c[1] + c[2]) or all(map(math.isfinite, c))):
            self.rejected_commands += 1
            c = self._last_cmd
        self._last_cmd = c
        if self.n_in:
            self._in_fifo.append(c)
            c = self._in_fifo.popleft()
        (l0, l1, l2), (c0, c1, c2) = self._limit, c
        tau = [l0 if c0 > l0 else (-l0 if c0 < -l0 else c0),     # min(max(c, -l), l)
               l1 if c1 > l1 else (-l1 if c1 < -l1 else c1),
               l2 if c2 > l2 else (-l2 if c2 < -l2 else c2)]
        if self.dead_zone is not None:
            # DeadZone.__call__ (source 003 eq. 3) per axis
            tau = [m_r * (v - b_r) if v >= b_r else (m_l * (v - b_l) if v <= b_l else 0.0)
                   for v, (m_r, m_l, b_r, b_l) in zip(tau, self._dz)]
        return tau

    def step(self, torque_cmd) -> None:
        self.advance(_as_floats(torque_cmd))

    def advance(self, c: list) -> None:
        """step() for a fresh list of 3 floats (the closed-loop core's path, control/loop.py; the
        plant keeps the list)."""
        while self._events and self._events[0].time <= self.t + 0.5 * self.dt:
            self._set_inertia(self._events.popleft().inertia_scale)
        tau = self._command(c)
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
            return np.array(self._body(omega[0], omega[1], omega[2], 0.0, 0.0, u[0] + d[0],
                                       u[1] + d[1], u[2] + d[2])[:3])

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
            return self._body(p, q, r, a[0], a[1], 0.0, 0.0, 0.0)[3:]

        a = self._x[3:6]
        k1 = f(0.0, a)
        k2 = f(0.5, [x + h / 2 * y for x, y in zip(a, k1)])
        k3 = f(0.5, [x + h / 2 * y for x, y in zip(a, k2)])
        k4 = f(1.0, [x + h * y for x, y in zip(a, k3)])
        self._x[3:6] = [x + h / 6 * (b + 2 * c + 2 * d + e) for x, b, c, d,
                        e in zip(a, k1, k2, k3, k4)]
        self._x[0:3] = w_new

    # ---- measurement -------------------------------------------------------------------------
    def _push_measurement(self):
        x = self._x
        if self.n_meas:
            self._meas_fifo.append((x[3:6], x[0:3], None if self.ideal else x[6:10]))
            while len(self._meas_fifo) > self.n_meas + 1:
                self._meas_fifo.popleft()
            # oldest = N_meas steps ago (initial state at start)
            angles, rates, rotors = (self._meas_fifo[0])
        else:
            angles, rates, rotors = x[3:6], x[0:3], None if self.ideal else x[6:10]
        # noise is drawn here, once per step, so measure() is a pure read and runs are reproducible
        if self._angle_noise or self._gyro_noise or self._gyro_bias:
            angles = np.array(angles)
            rates = np.array(rates)
            if self._angle_noise:
                angles = angles + self.options.angle_noise * self._rng.standard_normal(3)
            if self._gyro_noise:
                rates = rates + self.options.gyro_noise * self._rng.standard_normal(3)
            if self._gyro_bias:
                rates = rates + self.options.gyro_bias
            angles, rates = angles.tolist(), rates.tolist()
        # floats; arrays only when measure() is called
        self._raw = (self.t, angles, rates, rotors)
        self._measurement = None

    def measured(self):
        """(angles, body_rates) of measure() as lists of floats (the closed-loop core's path;
        read, never modify)."""
        return self._raw[1], self._raw[2]

    def state_floats(self) -> list:
        """The true state as a list of floats (read, never modify): body rates p, q, r, angles
        phi, theta, psi, then the rotor speeds on the full actuator model."""
        return self._x

    def applied_floats(self) -> list:
        """applied_torque as a list of 3 floats (read, never modify)."""
        return self._applied

    def _thrust_per_mass(self, rotors) -> float:
        thrust = (
                  self.thrust if rotors is None else self.vehicle.k_thrust * sum(
                      w * w for w in rotors))
        return thrust / self.vehicle.mass

    def measure(self) -> Measurement:
        if self._measurement is None:
            t, angles, rates, rotors = self._raw
            self._measurement = Measurement(t, np.array(angles), np.array(rates),
                                            self._thrust_per_mass(rotors))
        return self._measurement

    def measure_floats(self) -> tuple:
        """measure() in plain floats, the same values: (angles [3], body_rates [3], quaternion
        (w, x, y, z), accel (3)) for a host that only sends them on (lists: read, never modify)."""
        t, angles, rates, rotors = self._raw
        return (angles, rates, _quaternion_floats(angles),
                (0.0, 0.0, -self._thrust_per_mass(rotors)))

    def state(self) -> dict:
        return {'t': self.t, 'angles': self.angles, 'body_rates': self.body_rates,
                'rotor_speeds': self.rotor_speeds, 'applied_torque': self.applied_torque}
