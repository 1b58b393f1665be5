"""Shared pieces of the rclpy nodes: topic names and QoS (from fo_control_ros.topics, the contract
of names, types and layouts), parameters from ParamSpec, input hygiene, numpy <-> message
conversions and the Jazzy-safe main wrapper.
"""
import math
import os
import signal
import sys
import threading
from typing import Any, Callable, Dict, Iterable, Mapping, Sequence

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.parameter import Parameter
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import Imu, JointState

from fo_control_ros import topics
from fo_control_ros.topics import AXES, FRAME_BODY, diagnostics_values
from fo_control_ros import guards, paramfile, validation
from fo_control_ros.control.base import ParamSpec
from fo_control_ros.nodes import cdr
from fo_control_ros.paths import share_path

# ------------------------------------------------------- topics (relative: __ns moves them)
TOPIC_ATTITUDE = topics.ATTITUDE.name
TOPIC_IMU = topics.IMU.name
TOPIC_SETPOINT = topics.SETPOINT.name
TOPIC_REFERENCE = topics.REFERENCE.name
TOPIC_TORQUE = topics.TORQUE.name
TOPIC_DIAGNOSTICS = topics.DIAGNOSTICS.name
TOPIC_VEHICLE_STATE = topics.VEHICLE_STATE.name
TOPIC_CLOCK = topics.CLOCK.name
TOPIC_RESET = topics.RESET.name
TOPIC_ENGAGED = topics.ENGAGED.name

# ---------------------------------------------------------------- QoS
# Sensor and command streams in wall-clock mode: the newest sample is all that matters.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
# Lockstep streams: every step's message must arrive (a lost one would stall the handshake until
# the re-publish), so reliable. The handshake bounds what is in flight to a few steps, but a
# reliable KEEP_LAST writer drops what a slower subscriber (recorder, monitor) has not acknowledged
# once its history is full: 10000 samples (10 s at 1 kHz) let it lag that far behind without a
# loss (at 1000, a test monitor starved under two CPU hogs lost 547 steps of a 10 s flight). The
# history grows on demand, so the depth costs nothing while readers keep up.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# Lockstep readers of the loop (plant, controller, reference model): best effort. They need no
# reliability: a step that does not arrive is re-published by the plant after republish_period,
# and answered again from the cache, so the run is the same; a reliable reader would answer every
# sample with an ACKNACK (measured: half the CPU and two thirds of the round trip of a ping-pong
# go to it). The writers stay reliable, so recorders and monitors (reliable readers) still get
# every step.
LOCKSTEP_READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                                 reliability=ReliabilityPolicy.BEST_EFFORT,
                                 durability=DurabilityPolicy.VOLATILE)
# Diagnostics, state, parameters.
RELIABLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# /clock: reliable publisher matches both rclpy's best-effort TimeSource and reliable subscribers.
CLOCK_QOS = RELIABLE_QOS
# State (the MAVLink vehicle's): late joiners get the last one.
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

MODES = ('wall', 'lockstep')


def stream_qos(mode: str) -> QoSProfile:
    """QoS of the attitude/imu/reference/torque streams for a timing mode."""
    if mode not in MODES:
        raise ValueError(f"parameter 'mode' must be one of {'|'.join(MODES)}, got {mode!r}")
    return LOCKSTEP_QOS if mode == 'lockstep' else SENSOR_QOS


def stream_reader_qos(mode: str) -> QoSProfile:
    """QoS of the loop nodes' own subscriptions to those streams (LOCKSTEP_READER_QOS)."""
    qos = stream_qos(mode)
    return LOCKSTEP_READER_QOS if qos is LOCKSTEP_QOS else qos


def qos_for(topic: 'topics.Topic', mode: str = 'wall') -> QoSProfile:
    """The profile of a topic's QoS intent (fo_control_ros.topics) in a timing mode."""
    if topic.qos == 'stream':
        return stream_qos(mode)
    return {'reliable': RELIABLE_QOS, 'state': STATE_QOS, 'clock': CLOCK_QOS}[topic.qos]


# ---------------------------------------------------------------- time
def stamp_to_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def set_stamp(header, ns: int) -> None:
    """header.stamp = ns in place (no Time object built per message)."""
    ns = int(ns)
    stamp = header.stamp
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def step_time_ns(k: int, dt: float) -> int:
    """Stamp of step k (t_k = k dt) in integer nanoseconds; exact for dt in whole nanoseconds."""
    return int(k) * int(round(dt * 1e9))


# ---------------------------------------------------------------- parameters
# One validator for the core and the nodes (fo_control_ros/validation.py); ROS types follow kind.
_ROS_TYPE = {'bool': ParameterType.PARAMETER_BOOL, 'int': ParameterType.PARAMETER_INTEGER,
             'float': ParameterType.PARAMETER_DOUBLE, 'str': ParameterType.PARAMETER_STRING,
             'float_list': ParameterType.PARAMETER_DOUBLE_ARRAY,
             'str_list': ParameterType.PARAMETER_STRING_ARRAY}
# Declared by rclpy itself on every node; a parameter file may set them.
ROS_OWN_PARAMS = ('use_sim_time', 'start_type_description_service')


def _kind(default) -> str:
    return validation.kind(default)


def _range_text(spec) -> str:
    return validation.range_text(spec)


def to_ros_value(spec, value):
    """A Python value as the ROS parameter value of the spec's type (lists of floats as float
    lists)."""
    kind = _kind(spec.default)
    if kind == 'float':
        return float(value)
    if kind == 'int':
        return int(value)
    if kind == 'float_list':
        if validation.is_number(value):
            return [float(value)] * len(spec.default)
        return [float(x) for x in value]
    if kind == 'str_list':
        return [str(x) for x in value]
    return value


def check_value(spec, value) -> str | None:
    """None if value is acceptable for spec, else the reason naming the parameter and its range."""
    return validation.check(spec, value)


def descriptor_for(spec) -> ParameterDescriptor:
    """A statically typed descriptor: `ros2 param describe` shows the real type, and no set can
    change it."""
    kind = _kind(spec.default)
    desc = ParameterDescriptor(name=spec.name, type=_ROS_TYPE[kind], description=spec.description,
                               read_only=not spec.runtime,
                               additional_constraints=f'accepted: {_range_text(spec)}'
                               + ('' if spec.runtime else '; fixed at start'),
                               dynamic_typing=False)
    if kind in ('float', 'float_list') and (spec.lo is not None or spec.hi is not None):
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(-sys.float_info.max if spec.lo is None else spec.lo),
            to_value=float(sys.float_info.max if spec.hi is None else spec.hi), step=0.0)]
    elif kind == 'int' and (spec.lo is not None or spec.hi is not None):
        desc.integer_range = [IntegerRange(
            from_value=int(-2**63 if spec.lo is None else spec.lo),
            to_value=int(2**63 - 1 if spec.hi is None else spec.hi), step=1)]
    return desc


def _as_declared_type(spec, param: Parameter) -> Parameter:
    """An int where a float is meant (5 for 5.0, [1, 2, 3] for a float list, one number for a
    per-axis list, 3.0 for an int) as the declared type; anything else unchanged (then refused)."""
    kind = _kind(spec.default)
    v, t = param.value, param.type_
    T = Parameter.Type
    try:
        if kind == 'float' and t == T.INTEGER:
            return Parameter(param.name, T.DOUBLE, float(v))
        if kind == 'int' and t == T.DOUBLE and math.isfinite(v) and float(v).is_integer():
            return Parameter(param.name, T.INTEGER, int(v))
        if kind == 'float_list' and t in (T.INTEGER_ARRAY, T.DOUBLE_ARRAY, T.INTEGER, T.DOUBLE):
            if validation.check(spec,
                                list(v) if t in (T.INTEGER_ARRAY, T.DOUBLE_ARRAY) else v) is None:
                return Parameter(param.name, T.DOUBLE_ARRAY, to_ros_value(
                    spec, list(v) if t in (T.INTEGER_ARRAY, T.DOUBLE_ARRAY) else v))
    except (TypeError, ValueError, OverflowError):
        pass
    return param


def _plain(value):
    """A ROS parameter value as plain Python (array.array -> list)."""
    if value is not None and not isinstance(value, (str, bytes, bool, int, float)) \
            and hasattr(value, '__iter__'):
        return list(value)
    return value


class ParameterSet:
    """Declares ROS parameters from ParamSpecs and checks every set against them.

    Declared statically typed. A set goes through three stages, as rclpy intends them:
      pre-set     an int where a float is meant becomes the declared type (nothing else changes);
      validation  every parameter of the batch against its spec (the one validator), then
                  `on_check(changes)` for the whole batch (e.g. a dry run of a controller's
                  cross-parameter checks); it may raise ValueError, whose message is the reason;
      post-set    `on_change(name, value)` applies each accepted change.
    The node's set_parameters service is made all-or-nothing for a batch, and names an unknown
    parameter (with the nearest known one) instead of rclpy's bare "undeclared parameter(s)".
    """

    def __init__(self, node, specs: Iterable, on_change: Callable[[str, Any], None] | None = None,
                 on_check: Callable[[Dict[str, Any]], None] | None = None):
        self.node = node
        self.specs = {s.name: s for s in specs}
        self.on_change = on_change
        self.on_check = on_check
        self._declaring = True
        sets = getattr(node, '_fo_parameter_sets', None)
        if sets is None:
            sets = node._fo_parameter_sets = []
            _guard_parameter_services(node)
            # One pre-set callback per node for all its sets: rclpy concatenates what each
            # callback returns, so a callback per set would hand the other sets' parameters on
            # unconverted too (an int for a real then refused: "expected DOUBLE got INTEGER").
            node.add_pre_set_parameters_callback(lambda params, _n=node: _pre_set_all(_n, params))
        sets.append(self)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)
        overrides = getattr(node, '_parameter_overrides', {})   # from --params-file and -p
        for spec in self.specs.values():
            if spec.name in overrides:
                given = _as_declared_type(spec, overrides[spec.name])
                reason = validation.check(spec, _plain(given.value))
                if reason is not None:
                    raise ValueError(f'{node.get_name()}: {reason}')
                # rclpy declares with the override as given (no pre-set stage): give it the type.
                overrides[spec.name] = given
            node.declare_parameter(spec.name, to_ros_value(spec, spec.default),
                                   descriptor_for(spec))
        self._declaring = False
        self._cache = {}             # name -> value; emptied after every accepted set

    def value(self, name: str):
        # read every step by the loops: get_parameter and the conversion only after a change
        try:
            v = self._cache[name]
            return list(v) if type(v) is list else v
        except (KeyError, AttributeError):
            pass
        spec = self.specs[name]
        v = self.node.get_parameter(name).value
        v = to_ros_value(spec, _plain(v))
        if not self._declaring:
            self._cache[name] = v
        return v

    def values(self) -> Dict[str, Any]:
        return {name: self.value(name) for name in self.specs}

    def _pre_set(self, params):
        return [_as_declared_type(self.specs[p.name], p) if p.name in self.specs else p
                for p in params]

    def refusal(self, params) -> str | None:
        """The reason this set refuses the batch, or None."""
        changes = {}
        for p in params:
            spec = self.specs.get(p.name)
            if spec is None:
                continue  # not ours (another set's, or use_sim_time): checked there
            if p.type_ == Parameter.Type.NOT_SET:
                return f"parameter '{p.name}' cannot be unset"
            if not spec.runtime:
                return (f"parameter '{p.name}' is read-only: fixed at start "
                        f"(accepted: {_range_text(spec)})")
            reason = validation.check(spec, _plain(_as_declared_type(spec, p).value))
            if reason is not None:
                return reason
            changes[p.name] = validation.validate(spec, _plain(_as_declared_type(spec, p).value))
        if changes and self.on_check is not None and not self._declaring:
            try:
                self.on_check(changes)
            except ValueError as exc:
                return str(exc)
        return None

    def _on_set(self, params) -> SetParametersResult:
        if self._declaring:
            for p in params:
                spec = self.specs.get(p.name)
                reason = None if spec is None else validation.check(spec, _plain(p.value))
                if reason is not None:
                    return SetParametersResult(successful=False, reason=reason)
            return SetParametersResult(successful=True)
        reason = self.refusal(params)
        return SetParametersResult(successful=reason is None, reason=reason or '')

    def _post_set(self, params) -> None:
        self._cache = {}
        if self._declaring or self.on_change is None:
            return
        for p in params:
            spec = self.specs.get(p.name)
            if spec is not None:
                try:
                    self.on_change(p.name, validation.validate(spec, _plain(p.value)))
                except ValueError as exc:   # validated above; a failure here is a bug to see
                    self.node.get_logger().error(f'applying {p.name}: {exc}')


def _guard_parameter_services(node) -> None:
    """Route the node's set_parameters / set_parameters_atomically services through one check of
    the whole request: an unknown name is refused by name (with the nearest known one), and a
    batch with any refused value changes nothing."""
    for srv in list(node.services):
        name = srv.service_name.rsplit('/', 1)[-1]
        if name == 'set_parameters':
            srv.callback = lambda req, resp, _n=node: _set_parameters(_n, req, resp, atomic=False)
        elif name == 'set_parameters_atomically':
            srv.callback = lambda req, resp, _n=node: _set_parameters(_n, req, resp, atomic=True)


def _pre_set_all(node, params):
    """Every parameter of a set request as its declared type where a set of the node declares
    it (an int where a real is meant), the others unchanged."""
    for ps in getattr(node, '_fo_parameter_sets', []):
        params = ps._pre_set(params)
    return params


def declared_names(node) -> list:
    """Every parameter the node declares (ours and rclpy's own)."""
    return sorted(node.get_parameters_by_prefix('').keys()) or list(ROS_OWN_PARAMS)


def _batch_refusal(node, params) -> str | None:
    declared = declared_names(node)
    for p in params:
        if not node.has_parameter(p.name):
            return f'{node.get_name()}: ' + validation.unknown_text(p.name, declared)
    for ps in getattr(node, '_fo_parameter_sets', []):
        reason = ps.refusal(params)
        if reason is not None:
            return reason
    return None


def _set_parameters(node, request, response, atomic: bool):
    params = [Parameter.from_parameter_msg(m) for m in request.parameters]
    params = _pre_set_all(node, params)   # as the declared types, for the checks below
    reason = _batch_refusal(node, params)
    if reason is None and params:
        try:
            result = node.set_parameters_atomically(params)
        except ParameterNotDeclaredException as exc:
            result = SetParametersResult(successful=False, reason=str(exc))
    else:
        result = SetParametersResult(successful=False, reason=reason or 'no parameters given')
    if atomic:
        response.result = result
    else:
        response.results = [SetParametersResult(successful=result.successful, reason=result.reason)
                            for _ in params]
    return response


def summary_line(node_name: str, values: Mapping[str, Any], limit: int = 12) -> str:
    """One-line parameter summary for the start-up log."""
    def fmt(v):
        if isinstance(v, float):
            return f'{v:g}'
        if isinstance(v, (list, tuple)):
            return '[' + ','.join(fmt(x) for x in v) + ']'
        return str(v)
    items = [f'{k}={fmt(v)}' for k, v in values.items()]
    more = f' (+{len(items) - limit} more)' if len(items) > limit else ''
    return f'{node_name}: ' + ' '.join(items[:limit]) + more


# ---------------------------------------------------------------- input hygiene
# The guards (time contract, ranges, message layout, counters with reasons) are ROS-free.
InputGuard = guards.InputGuard
TimeContract = guards.TimeContract


def guard_specs(mode_default=None):
    """Parameters of the time contract and the declared value ranges, shared by the nodes."""
    L = guards.LIMITS
    return (
        ParamSpec('stamp_max_future', 0.05,
                  'time contract: a stamp later than the receiver\'s clock by '
                  'more than this (s) is rejected as future', 0.0, 10.0),
        ParamSpec('stamp_max_age', 0.5,
                  'time contract (wall): a stamp older than the receiver\'s clock '
                  'by more than this (s) is rejected as past', 0.001, 60.0),
        ParamSpec('limit_angle', L['angle'],
                  'declared range |angle| (rad) of attitude and reference; '
                  'beyond it rejected as out_of_range', 0.1, 1e4),
        ParamSpec('limit_rate', L['rate'],
                  'declared range |rate| (rad/s) of body and reference rates',
                  0.1, 1e5),
        ParamSpec('limit_torque', L['torque'],
                  'declared range |torque| (N m) of torque commands', 1e-3, 1e6),
    )


def guard_limits(params) -> dict:
    return {'angle': params.value('limit_angle'), 'rate': params.value('limit_rate'),
            'torque': params.value('limit_torque')}


def time_contract(params, mode: str, dt: float) -> guards.TimeContract:
    return guards.TimeContract(mode, dt, params.value('stamp_max_future'),
                               params.value('stamp_max_age'))


# ---------------------------------------------------------------- conversions
def vector3_msg(stamp_ns: int, values, frame_id: str = FRAME_BODY) -> Vector3Stamped:
    msg = Vector3Stamped()
    set_stamp(msg.header, stamp_ns)
    msg.header.frame_id = frame_id
    v = msg.vector
    v.x, v.y, v.z = (float(x) for x in values[:3]) if len(values) >= 3 else _three(values)
    return msg


def _three(values):
    v = np.asarray(values, dtype=float)
    return float(v[0]), float(v[1]), float(v[2])


def vector3_array(msg: Vector3Stamped) -> np.ndarray:
    return np.array([msg.vector.x, msg.vector.y, msg.vector.z], dtype=float)


def now_ns(clock) -> int:
    """clock.now().nanoseconds without the Time object (read for every message)."""
    handle = clock.handle
    with handle:
        return handle.get_now().nanoseconds


def view(data: bytes, reader, msg_type):
    """A raw subscription's CDR bytes as a message with the ROS attribute paths: the struct
    decoder of nodes/cdr.py, or rclpy's for what it does not read (e.g. big-endian CDR)."""
    try:
        return reader(data)
    except cdr.CdrError:
        from rclpy.serialization import deserialize_message
        return deserialize_message(data, msg_type)


def imu_msg(stamp_ns: int, quaternion_wxyz, body_rates, accel=None,
            frame_id: str = FRAME_BODY) -> Imu:
    q = np.asarray(quaternion_wxyz, dtype=float)
    w = np.asarray(body_rates, dtype=float)
    msg = Imu()
    set_stamp(msg.header, stamp_ns)
    msg.header.frame_id = frame_id
    msg.orientation.w, msg.orientation.x = float(q[0]), float(q[1])
    msg.orientation.y, msg.orientation.z = float(q[2]), float(q[3])
    (msg.angular_velocity.x, msg.angular_velocity.y,
     msg.angular_velocity.z) = (float(x) for x in w[:3])
    if accel is None:
        msg.linear_acceleration_covariance[0] = -1.0  # REP 145: no acceleration estimate
    else:
        a = np.asarray(accel, dtype=float)
        (msg.linear_acceleration.x, msg.linear_acceleration.y,
         msg.linear_acceleration.z) = (float(x) for x in a[:3])
    return msg


def imu_arrays(msg: Imu):
    """(quaternion (w,x,y,z), body rates (3,), accel (3,))."""
    q = np.array([msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z],
                 dtype=float)
    w = np.array([msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z],
                 dtype=float)
    a = np.array([msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z],
                 dtype=float)
    return q, w, a


def reference_msg(stamp_ns: int, x_m, u_m=None) -> JointState:
    """x_m channel-interleaved (y_m[0:3], y_m_dot[0:3]); u_m (3,) into effort."""
    x = np.asarray(x_m, dtype=float).reshape(-1)
    msg = JointState()
    set_stamp(msg.header, stamp_ns)
    msg.name = list(AXES)
    msg.position = [float(v) for v in x[0:3]]
    msg.velocity = [float(v) for v in x[3:6]]
    if u_m is not None:
        msg.effort = [float(v) for v in np.asarray(u_m, dtype=float)[:3]]
    return msg


def reference_arrays(msg: JointState):
    """(x_m (6,) or None if malformed, u_m (3,) or None if absent) from a /fo/reference message."""
    pos, vel = list(msg.position), list(msg.velocity)
    x_m = np.array(pos + vel, dtype=float) if (len(pos) == 3 and len(vel) == 3) else None
    u_m = np.array(list(msg.effort), dtype=float) if len(msg.effort) == 3 else None
    return x_m, u_m


def flatten_diagnostics(diag: Mapping[str, Any]) -> Dict[str, Any]:
    """Flat name -> number; short arrays become name[i] (fo_control_ros.topics.flatten_values)."""
    return topics.flatten_values(diag)


def diagnostics_msg(stamp_ns: int, name: str, values: Mapping[str, Any], level: int = 0,
                    message: str = 'ok', hardware_id: str = 'fo_control_ros') -> DiagnosticArray:
    """DiagnosticArray with one status named `name` ('<node>: <what>'); each value a KeyValue with
    the number's text (fo_control_ros.topics.value_text: exact, counts without a fraction)."""
    arr = DiagnosticArray()
    arr.header.stamp = ns_to_stamp(stamp_ns)
    st = DiagnosticStatus()
    st.level = bytes([int(level)])
    st.name = name
    st.message = message
    st.hardware_id = hardware_id
    st.values = [KeyValue(key=k, value=v) for k, v in topics.key_values(values)]
    arr.status = [st]
    return arr


def diagnostics_cdr(stamp_ns: int, name: str, values: Mapping[str, Any], level: int = 0,
                    message: str = 'ok', hardware_id: str = 'fo_control_ros') -> bytes:
    """diagnostics_msg as CDR bytes (nodes/cdr.py), for Publisher.publish: the same message on
    the wire without some hundred message objects."""
    return cdr.diagnostic_array(stamp_ns, [(level, name, message, hardware_id,
                                            topics.key_values(values))])


def diagnostics_dict(msg: DiagnosticArray, source: str | None = None,
                     namespace: str | None = None) -> Dict[str, float]:
    """The KeyValues of the first status (from node `source` in `namespace`) back as floats; {} if
    none."""
    return diagnostics_values(msg, source, namespace)


LEVEL_OK, LEVEL_WARN, LEVEL_ERROR, LEVEL_STALE = 0, 1, 2, 3


# ---------------------------------------------------------------- main wrapper
DDS_PROFILE_VAR = 'FASTRTPS_DEFAULT_PROFILES_FILE'   # Fast DDS 2.x (Jazzy)


def use_dds_profile() -> str:
    """Have Fast DDS load config/fastdds_profile.xml (reliable writers that do not wake their event
    thread on every sample, docs/ros_loop.md) unless the environment already names a profile file,
    which is then left alone. Call before rclpy.init; returns the file in use."""
    if DDS_PROFILE_VAR not in os.environ:
        path = share_path('config', 'fastdds_profile.xml')
        if os.path.isfile(path):
            os.environ[DDS_PROFILE_VAR] = path
    return os.environ.get(DDS_PROFILE_VAR, '')


def make_executor(context=None):
    # rclpy.experimental's EventsExecutor stalled the spin_once loops of the plant in trials here;
    # the classic executor is used throughout.
    return SingleThreadedExecutor(context=context)


_stopping = []


def _on_stop_signal(signum, frame):
    # Never raise here: an exception thrown into the middle of an rclpy call (e.g. take_message)
    # surfaces as a RuntimeError instead of a clean stop. rclpy's own handler (installed by init,
    # chaining to this one) has already shut the context down; the spin or loop then ends.
    # Never take rclpy's locks here either: this runs in the main thread between two bytecodes,
    # possibly inside Context.ok(), which holds the context's lock, and try_shutdown() would wait
    # for it forever (seen: a controller hung in its loop after SIGTERM). The extra shutdown, for
    # a context rclpy's handler did not reach, goes to a thread that waits for the lock.
    _stopping.append(signum)
    threading.Thread(target=rclpy.try_shutdown, name='stop-signal', daemon=True).start()


def run_node(node_class, args: Sequence[str] | None = None) -> int:
    """Jazzy-safe main: rclpy.init() returns None on Jazzy, so no `with`; try/finally
    try_shutdown().

    SIGINT and SIGTERM end the node cleanly with exit 0, also when they arrive before rclpy.init
    or while the node is being built (it then stops before its loop). The node may define
    `run(executor)` for its own loop (default executor.spin()) and `close()` for clean-up; it is
    expected to log its one-line parameter summary from its constructor.
    """
    if args is None:
        args = sys.argv
    previous = {sig: signal.signal(sig, _on_stop_signal) for sig in (signal.SIGINT,
                                                                     signal.SIGTERM)}
    node = None
    code = 0
    try:
        files = paramfile.files_from_args(args)
        try:
            paramfile.check_files(files)      # one line per file problem, before rcl parses them
        except paramfile.ParamFileError as exc:
            print(f'{node_class.__name__}: error: {exc}', file=sys.stderr, flush=True)
            return 2
        use_dds_profile()
        rclpy.init(args=list(args))
        if _stopping:
            # asked to stop before init: that try_shutdown found no context, so nothing else
            # would end the run (a loaded machine can take seconds to get here)
            return 0
        try:
            node = node_class()
            name, ns = node.get_name(), node.get_namespace()
            specs = [s for ps in getattr(node, '_fo_parameter_sets', [])
                     for s in ps.specs.values()]
            known = declared_names(node) + list(getattr(node, 'consumed_parameters', ()))
            unknown = [m for f in files for m in paramfile.unknown_keys(
                f, name, known, ns) + paramfile.wrong_values(f, name, specs, ns)
                + paramfile.misspelt_nodes(f)]
            if unknown:
                raise ValueError('\n'.join(dict.fromkeys(unknown)))
            for f in files:
                for note in paramfile.other_namespace(f, name, ns):
                    node.get_logger().warning(note)
        except (ValueError, rclpy.exceptions.InvalidParameterValueException,
                rclpy.exceptions.InvalidParameterTypeException) as exc:
            print(f'{node_class.__name__}: error: {exc}', file=sys.stderr, flush=True)
            return 2
        if _stopping:
            return 0
        executor = make_executor()
        executor.add_node(node)
        run = getattr(node, 'run', None)
        if run is not None:
            code = int(run(executor) or 0)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception:
        # An rclpy call that failed because the context is down is a stop, not a crash: rclpy's
        # own signal handler shuts the context down from its thread at once, so a publish in the
        # middle of a burst can fail before this process's Python handler has even run.
        if not _stopping and rclpy.ok():
            raise
        code = 0  # an rclpy call interrupted by the shutdown we were asked for
    finally:
        if node is not None:
            try:
                close = getattr(node, 'close', None)
                if close is not None:
                    close()
                node.destroy_node()
            except Exception as exc:  # shutting down anyway; report, don't mask the exit code
                print(f'{node_class.__name__}: error during shutdown: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


def ok() -> bool:
    return rclpy.ok()
