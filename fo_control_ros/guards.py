"""Input guards of the nodes, ROS-free: the time contract, declared value ranges, message layout
checks, and rejection counters with reasons. Node callbacks call these with a line or two; see
docs/safety.md for the contract as users see it.

Time contract (stamps in integer nanoseconds):
    wall      stamps are ROS-clock times (system clock, the same on every node of one machine). A
              stamp is accepted if it is not zero and within [now - max_age, now + max_future] of
              the receiver's clock: 'zero', 'past' and 'future' otherwise. Per input, a stamp not
              newer than the newest accepted one is 'out_of_order' (a duplicate or reordered
              sample; the newest already answered it).
    lockstep  stamps are sim times t_k = k dt (k >= 0, so 0 is step 0). Accepted if on the dt grid
              ('off_grid' otherwise) and not beyond the receiver's sim clock (0 before the first
              /clock) by more than max_future + LOCKSTEP_SLACK steps ('future': /clock comes only
              every few steps and the reference may lead the plant by a few). Repeats of a step are
              the handshake's re-publishing and are left to the node.
A rejected stamp never moves any state, so valid data that follows is used at once.

Value ranges (LIMITS, declared as node parameters): angles, angular rates, torques and reference
values beyond them are physically impossible for this vehicle class and rejected as 'out_of_range',
like NaN/Inf ('non_finite').
"""
import math
from typing import Dict

import numpy as np

# Declared ranges (SI). Euler angles are those of an integrating model (not wrapped), so several
# turns are allowed; rates beyond 100 rad/s (~5700 deg/s) exceed any MEMS gyro; torques beyond
# 100 N m are two orders above a large multirotor's.
LIMITS = {'angle': 50.0, 'rate': 100.0, 'torque': 100.0}
AXES = ('roll', 'pitch', 'yaw')
QUATERNION_NORM_TOL = 0.01
LOCKSTEP_SLACK = 256


class Rejections:
    """Accept/reject counters per input and reason, and the last reason (for diagnostics)."""

    def __init__(self):
        self.counts: Dict[tuple, int] = {}
        self.accepted: Dict[str, int] = {}
        self.last_reason = ''

    def reject(self, name: str, reason: str, detail: str = ''):
        key = (name, reason)
        self.counts[key] = self.counts.get(key, 0) + 1
        self.last_reason = f'{name}: {reason}' + (f' ({detail})' if detail else '')
        return None

    def accept(self, name: str):
        self.accepted[name] = self.accepted.get(name, 0) + 1

    @property
    def rejected(self) -> Dict[str, int]:
        out: Dict[str, int] = {}
        for (name, _), n in self.counts.items():
            out[name] = out.get(name, 0) + n
        return out

    @property
    def total_rejected(self) -> int:
        return sum(self.counts.values())

    def by_reason(self) -> Dict[str, int]:
        return {f'{name}.{reason}': n for (name, reason), n in sorted(self.counts.items())}

    def diagnostics(self) -> Dict[str, float]:
        out = {f'rejected.{k}': float(v) for k, v in sorted(self.rejected.items())}
        out.update({f'rejected.{k}': float(v) for k, v in self.by_reason().items()})
        out['rejected.total'] = float(self.total_rejected)
        return out


class InputGuard(Rejections):
    """Finite, size and range checks on incoming data."""

    def check(self, name: str, values, size: int | None = None, limit: float | None = None):
        """The data as a float array, or None (counted with its reason)."""
        if type(values) in (tuple, list) and (size is None or len(values) == size):
            # the common case, a few floats, without numpy reductions (same accept/reject outcome:
            # anything unusual falls through to the checks below, which name the reason)
            try:
                good = all(math.isfinite(v) and (limit is None or -limit <= v <= limit)
                           for v in values)
            except TypeError:
                good = False
            if good:
                self.accept(name)
                return np.array(values, dtype=float)
        try:
            arr = np.asarray(values, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return self.reject(name, 'not_numeric')
        if size is not None and arr.size != size:
            return self.reject(name, 'wrong_size', f'{arr.size} values, expected {size}')
        if not np.all(np.isfinite(arr)):
            return self.reject(name, 'non_finite')
        if limit is not None and np.any(np.abs(arr) > limit):
            return self.reject(name, 'out_of_range',
                               f'|value| {float(np.max(np.abs(arr))):.3g} > {limit:g}')
        self.accept(name)
        return arr

    def stamp(self, name: str, stamp_ns: int, contract: 'TimeContract', now_ns: int) -> bool:
        reason = contract.check(name, stamp_ns, now_ns)
        if reason is not None:
            self.reject(name, reason,
                        f'stamp {stamp_ns * 1e-9:.6f} s, clock {now_ns * 1e-9:.6f} s')
            return False
        return True

    def frame(self, name: str, frame_id: str) -> bool:
        if not frame_id:
            self.reject(name, 'no_frame_id')
            return False
        return True

    def _vector3(self, name, msg, contract, now_ns, limit):
        """(stamp_ns, vector) of a Vector3Stamped: frame, values, then stamp; or None (counted)."""
        if not self.frame(name, msg.header.frame_id):
            return None
        v = msg.vector
        y = self.check(name, (v.x, v.y, v.z), 3, limit)
        if y is None:
            return None
        ns = _ns(msg.header.stamp)
        if not self.stamp(name, ns, contract, now_ns):
            return None
        contract.accepted(name, ns)
        return ns, y

    def attitude(self, msg, contract, now_ns, limits=LIMITS):
        """(stamp_ns, angles) of a Vector3Stamped attitude, or None (counted)."""
        return self._vector3('attitude', msg, contract, now_ns, limits['angle'])

    def imu(self, msg, contract, now_ns, limits=LIMITS):
        """(stamp_ns, body rates) of an Imu, or None (counted). The orientation must be a finite
        unit quaternion unless marked absent (orientation_covariance[0] = -1, REP 145)."""
        if not self.frame('imu', msg.header.frame_id):
            return None
        o = msg.orientation
        q = (float(o.w), float(o.x), float(o.y), float(o.z))
        if not all(math.isfinite(v) for v in q):
            return self.reject('imu', 'non_finite', 'orientation')
        norm = math.hypot(*q)
        if msg.orientation_covariance[0] != -1.0 and abs(norm - 1.0) > QUATERNION_NORM_TOL:
            return self.reject('imu', 'bad_quaternion', f'|q| = {norm:.3g}')
        a = msg.angular_velocity
        w = self.check('imu', (a.x, a.y, a.z), 3, limits['rate'])
        if w is None:
            return None
        ns = _ns(msg.header.stamp)
        if not self.stamp('imu', ns, contract, now_ns):
            return None
        contract.accepted('imu', ns)
        return ns, w

    def reference(self, msg, contract, now_ns, limits=LIMITS):
        """(stamp_ns, x_m (6,), u_m (3,) or None) of a /fo/reference JointState, or None (counted).
        Names must be roll, pitch, yaw; position and velocity 3 values; effort 3 values or none."""
        if list(msg.name) != list(AXES):
            return self.reject('reference', 'bad_names', f'{list(msg.name)}')
        if len(msg.position) != 3 or len(msg.velocity) != 3:
            return self.reject('reference', 'wrong_size',
                               f'{len(msg.position)} positions, {len(msg.velocity)} velocities, '
                               f'expected 3')
        if len(msg.effort) not in (0, 3):
            return self.reject('reference', 'wrong_size',
                               f'{len(msg.effort)} efforts, expected 0 or 3')
        pos = self.check('reference', list(msg.position), 3, limits['angle'])
        if pos is None:
            return None
        vel = self.check('reference', list(msg.velocity), 3, limits['rate'])
        if vel is None:
            return None
        u_m = None
        if len(msg.effort) == 3:
            u_m = self.check('reference', list(msg.effort), 3, limits['angle'])
            if u_m is None:
                return None
        ns = _ns(msg.header.stamp)
        if not self.stamp('reference', ns, contract, now_ns):
            return None
        contract.accepted('reference', ns)
        return ns, np.concatenate([pos, vel]), u_m

    def torque(self, msg, contract, now_ns, limits=LIMITS):
        """(stamp_ns, torque) of a /fo/torque_cmd, or None (counted)."""
        return self._vector3('torque_cmd', msg, contract, now_ns, limits['torque'])


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class TimeContract:
    """Which stamps an input accepts (see the module text)."""

    def __init__(self, mode: str, dt: float, max_future: float = 0.05, max_age: float = 0.5,
                 ordered: bool = True):
        if mode not in ('wall', 'lockstep'):
            raise ValueError(f"mode must be 'wall' or 'lockstep', got {mode!r}")
        self.mode = mode
        self.dt_ns = int(round(dt * 1e9))
        self.max_future_ns = int(max_future * 1e9)
        self.max_age_ns = int(max_age * 1e9)
        self.ordered = ordered and mode == 'wall'
        self.newest: Dict[str, int] = {}

    def check(self, name: str, stamp_ns: int, now_ns: int) -> str | None:
        if self.mode == 'lockstep':
            if stamp_ns < 0 or stamp_ns % self.dt_ns:
                return 'off_grid'
            if stamp_ns > max(now_ns, 0) + self.max_future_ns + LOCKSTEP_SLACK * self.dt_ns:
                return 'future'
            return None
        if stamp_ns <= 0:
            return 'zero'
        if stamp_ns > now_ns + self.max_future_ns:
            return 'future'
        if stamp_ns < now_ns - self.max_age_ns:
            return 'past'
        if self.ordered and stamp_ns <= self.newest.get(name, -1) and name != 'torque_cmd':
            return 'out_of_order'
        if self.ordered and name == 'torque_cmd' and stamp_ns < self.newest.get(name, -1):
            return 'out_of_order'   # an equal stamp: a hold command answering the same sample
        return None

    def accepted(self, name: str, stamp_ns: int):
        if stamp_ns > self.newest.get(name, -1):
            self.newest[name] = stamp_ns

    def forget(self, name: str | None = None):
        """Drop the ordering memory (an input's source restarted)."""
        if name is None:
            self.newest.clear()
        else:
            self.newest.pop(name, None)


class CommandTimeout:
    """The plant's command watchdog (wall mode): no accepted command for `timeout` s -> the
    timeout action ('zero' torque or 'hold' the last command) until a command arrives again."""

    def __init__(self, timeout: float, action: str = 'zero'):
        if action not in ('zero', 'hold'):
            raise ValueError(f"command_timeout_action must be 'zero' or 'hold', got {action!r}")
        self.timeout = float(timeout)
        self.action = action
        self.last = None           # monotonic time of the last accepted command
        self.u = np.zeros(3)
        self.timed_out = False
        self.count = 0

    def command(self, u, now: float):
        self.u = np.asarray(u, dtype=float)
        self.last = now

    def output(self, now: float):
        """(torque to apply, event) where event is 'timeout' / 'resumed' when the state changes."""
        stale = self.last is not None and now - self.last > self.timeout
        event = None
        if stale and not self.timed_out:
            self.timed_out, event = True, 'timeout'
            self.count += 1
        elif not stale and self.timed_out:
            self.timed_out, event = False, 'resumed'
        if self.timed_out and self.action == 'zero':
            return np.zeros(3), event
        return self.u, event


def plant_fault(angles, rates, limits=LIMITS) -> str | None:
    """Why the plant state is diverged (non-finite, or beyond the declared ranges), else None."""
    if type(angles) in (list, tuple) and type(rates) in (list, tuple):
        # plain floats every step: within the ranges means finite too (NaN compares false);
        # anything else takes the checks below, which name the reason
        la, lr = limits['angle'], limits['rate']
        try:
            if all(-la <= v <= la for v in angles) and all(-lr <= v <= lr for v in rates):
                return None
        except TypeError:
            pass
    a = np.asarray(angles, dtype=float)
    w = np.asarray(rates, dtype=float)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(w))):
        return 'state is not finite'
    if np.any(np.abs(a) > limits['angle']):
        return f'|angle| {float(np.max(np.abs(a))):.3g} rad beyond {limits["angle"]:g} rad'
    if np.any(np.abs(w) > limits['rate']):
        return f'|rate| {float(np.max(np.abs(w))):.3g} rad/s beyond {limits["rate"]:g} rad/s'
    return None


def assess_controller(diag: dict, track, track_warn: float, track_error: float,
                      gain_limit: float) -> tuple:
    """(level 0/1/2, message) of a controller's health from its diagnostics and tracking error:
    ERROR on a non-finite or diverging gain (|K| > gain_limit) or |e| > track_error; WARN on gains
    held at their projection bound or |e| > track_warn; else OK."""
    bad = [k for k, v in diag.items() if isinstance(v, (int, float)) and not math.isfinite(v)]
    if bad:
        return 2, f'controller state not finite: {", ".join(bad[:3])}'
    big = [(k, v) for k, v in diag.items()
           if k.startswith('K') and isinstance(v, (int, float)) and abs(v) > gain_limit]
    if big:
        k, v = max(big, key=lambda kv: abs(kv[1]))
        return 2, f'gain {k} = {v:.3g} beyond {gain_limit:g}: diverging'
    e = float(np.max(np.abs(track))) if track is not None and len(track) else 0.0
    if e > track_error:
        return 2, f'tracking error {e:.3g} rad beyond {track_error:g} rad'
    proj = [k.split('.', 1)[1] for k, v in diag.items() if k.startswith('proj.') and v]
    if proj:
        return 1, f'adaptive gains at their bound ({", ".join(proj)})'
    if e > track_warn:
        return 1, f'tracking error {e:.3g} rad beyond {track_warn:g} rad'
    return 0, 'ok'
