"""A RunResult (fo_control_ros.simulation.runner) from a recorded bag, without ROS.

The steps are the /fo/attitude messages. Each step takes, by header stamp, the /fo/reference (x_m,
and u_m from its effort), /fo/torque_cmd (u), the controller's status on /diagnostics and /fo/imu
(body rates -> Euler-angle rates) of the same stamp, or the latest earlier one (zero-order hold,
for wall clock runs where stamps differ); /fo/setpoint gives u_m when the reference carries no
effort. Names and layouts: fo_control_ros.topics (namespace: the vehicle's, '/' by default). Time t
is the attitude stamp minus the first stamp.
"""
import numpy as np

from fo_control_ros import topics
from fo_control_ros.topics import diagnostics_values  # noqa: F401  (re-exported)

from .reader import BagReader
from .tools import Decoder

TOPICS = topics.names()        # root-namespace names, in RUN_TOPICS order
ATTITUDE, IMU, SETPOINT, REFERENCE, TORQUE, DIAGNOSTICS = TOPICS


def _stamp(msg):
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def _v3(msg):
    return (msg.vector.x, msg.vector.y, msg.vector.z)


def load_streams(path, on_error='warn', namespace='/'):
    """{topic: (stamps ns array, list of payload)} for the suite topics of a bag, keyed by their
    root-namespace names; `namespace` picks one vehicle of a bag (e.g. '/uav1')."""
    wanted = {t.resolve(namespace): t.default for t in topics.RUN_TOPICS}
    wanted[topics.LEGACY_CONTROLLER_DIAGNOSTICS] = DIAGNOSTICS   # bags of earlier versions
    reader = BagReader(path, on_error=on_error, topics=tuple(wanted))
    dec = Decoder()
    raw = {t: ([], [], []) for t in TOPICS}
    seen = set()
    for m in reader:
        key = wanted[m.topic]
        dec.register(m.type, reader.topic(m.topic).definition)
        msg = dec.decode(m.data, m.type)
        if key == DIAGNOSTICS:
            # this vehicle's controller: not the plant's, the bridge's or another vehicle's
            status = topics.find_status(msg, topics.CONTROLLER, namespace)
            if status is None:
                continue
        stamps, vals, logs = raw[key]
        stamp = _stamp(msg)
        if key != DIAGNOSTICS:
            # a step re-sent while unanswered (lockstep start-up) is one step: first copy only
            seen_key = (key, stamp)
            if seen_key in seen:
                continue
            seen.add(seen_key)
        stamps.append(stamp)
        logs.append(m.log_time)
        if key in (ATTITUDE, SETPOINT, TORQUE):
            vals.append(_v3(msg))
        elif key == REFERENCE:
            vals.append((list(msg.position) + list(msg.velocity),
                         list(msg.effort) if len(msg.effort) == 3 else None))
        elif key == IMU:
            w = msg.angular_velocity
            vals.append((w.x, w.y, w.z))
        else:
            vals.append(topics.status_values(status))
    # Header stamps pair the messages of one step (sim time starts at 0, so a zero stamp is valid);
    # a bag whose attitude messages are all unstamped falls back to receive times for every topic.
    use_log = bool(raw[ATTITUDE][0]) and not any(raw[ATTITUDE][0])
    return {t: (np.asarray(lg if use_log else st, dtype=np.int64), v)
            for t, (st, v, lg) in raw.items()}


def vehicles(path, on_error='warn'):
    """The namespaces of the vehicles a bag holds ('/' for the root namespace, '/uav1', ...): every
    namespace with a fo/attitude topic, sorted."""
    suffix = '/' + topics.ATTITUDE.name
    found = [t[:-len(suffix)] or '/' for t in BagReader(path, on_error=on_error).topics()
             if t.endswith(suffix)]
    return sorted(set(found))


def _align(target, stamps):
    """Index into stamps (sorted) of the same or latest earlier stamp per target stamp, -1 if none.
    """
    order = np.argsort(stamps, kind='stable')
    pos = np.searchsorted(stamps[order], target, side='right') - 1
    return np.where(pos >= 0, order[np.clip(pos, 0, None)], -1)


def run_from_bag(path, name='', scenario='', on_error='warn', namespace='/'):
    """Build a RunResult from a bag's suite topics (needs at least /fo/attitude and /fo/reference).
    """
    from fo_control_ros.models.kinematics import euler_rates
    from fo_control_ros.result import RunResult

    s = load_streams(path, on_error=on_error, namespace=namespace)
    att_t, att = s[ATTITUDE]
    if len(att_t) == 0:
        raise ValueError(f'{path}: no {ATTITUDE} messages: cannot build a run')
    if len(s[REFERENCE][0]) == 0:
        raise ValueError(f'{path}: no {REFERENCE} messages: cannot build a run')
    order = np.argsort(att_t, kind='stable')
    att_t = att_t[order]
    angles = np.asarray(att, float)[order]
    n = len(att_t)

    def pick(topic, width, convert):
        st, vals = s[topic]
        out = np.full((n, width), np.nan)
        if len(st):
            idx = _align(att_t, st)
            for k, j in enumerate(idx):
                if j >= 0:
                    v = convert(vals[j])
                    if v is not None:
                        out[k] = v
        return out

    x_m = pick(REFERENCE, 6, lambda v: v[0] if len(v[0]) == 6 else None)
    u_m = pick(REFERENCE, 3, lambda v: v[1])
    if np.isnan(u_m).all() and len(s[SETPOINT][0]):
        u_m = pick(SETPOINT, 3, lambda v: v)
    u = pick(TORQUE, 3, lambda v: v)
    rates = pick(IMU, 3, lambda v: v)
    if len(s[IMU][0]) and not np.isnan(rates).any():
        y_rate = np.array([euler_rates(a, w) for a, w in zip(angles, rates)])
    else:
        y_rate = np.gradient(angles, att_t * 1e-9, axis=0) if n > 1 else np.zeros_like(angles)
    # Steps before the first reference/torque sample have nothing to compare: drop them.
    valid = ~(np.isnan(x_m).any(axis=1) | np.isnan(u).any(axis=1))
    if not valid.any():
        raise ValueError(f'{path}: no step has attitude, reference and torque together')
    first = int(np.argmax(valid))
    sl = slice(first, None)
    diag_t, diag_vals = s[DIAGNOSTICS]
    diagnostics = {}
    if len(diag_t):
        keys = sorted({k for d in diag_vals for k in d})
        idx = _align(att_t, diag_t)
        for key in keys:
            diagnostics[key] = np.array(
                [diag_vals[j].get(key, np.nan) if j >= 0 else np.nan for j in idx])[sl]
    u_m = np.nan_to_num(u_m, nan=0.0)
    t = (att_t - att_t[first]) * 1e-9
    return RunResult(t=t[sl], angles=angles[sl], y_rate=y_rate[sl], x_m=np.nan_to_num(x_m[sl]),
                     u_m=u_m[sl], u=np.nan_to_num(u[sl]), diagnostics=diagnostics, name=name,
                     scenario=scenario, meta={'bag': str(path)})
