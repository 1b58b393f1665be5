"""The topic and message-layout contract of the node suite, ROS-free (see docs/topics.md).

Every node, the recorder, the offline bag writer, the bag analysis and the tests take topic names,
types, layouts and the QoS intent from here.

Names of the vehicle's streams are relative ('fo/attitude'): a node in the root namespace uses
/fo/attitude, and `--ros-args -r __ns:=/uav1` moves a whole vehicle to /uav1/fo/attitude.
/diagnostics (the diagnostic aggregator's topic) and /clock are absolute. Diagnostic statuses are
named '<node>: <what>' (the diagnostic_updater convention), so one /diagnostics topic serves the
controller, the plant and the MAVLink bridge; readers select a status by its source node.
"""
from dataclasses import dataclass
from typing import Any, Dict, Iterable, Mapping, Optional

import numpy as np

NAMESPACE = 'fo'
AXES = ('roll', 'pitch', 'yaw')
FRAME_BODY = 'base_link'

# QoS intent (nodes/common.py turns it into rclpy profiles, the bag writers into rosbag2 offers):
#   'stream'   attitude / imu / reference / setpoint / torque: best effort depth 1 in wall-clock
#              mode (only the newest sample matters), reliable in lockstep (every step must arrive)
#   'reliable' diagnostics: reliable, volatile, depth 10
#   'state'    the MAVLink vehicle state: reliable, transient local, depth 1 (late joiners get it)
#   'clock'    /clock: reliable, depth 10 (matches rclpy's best-effort TimeSource too)
QOS_INTENTS = ('stream', 'reliable', 'state', 'clock')


@dataclass(frozen=True)
class Topic:
    name: str       # as the nodes create it: relative (vehicle streams) or absolute
    type: str       # ROS 2 interface name, pkg/msg/Type
    qos: str        # one of QOS_INTENTS
    layout: str     # what the fields carry

    def resolve(self, namespace: str = '/') -> str:
        """The fully qualified name for a node in `namespace` (ROS 2 name resolution)."""
        return resolve(self.name, namespace)

    @property
    def default(self) -> str:
        """The name in the root namespace (e.g. /fo/attitude)."""
        return self.resolve('/')


ATTITUDE = Topic(f'{NAMESPACE}/attitude', 'geometry_msgs/msg/Vector3Stamped', 'stream',
                 'vector = Euler angles (roll, pitch, yaw) rad, ZYX; stamp t_k of step k')
IMU = Topic(f'{NAMESPACE}/imu', 'sensor_msgs/msg/Imu', 'stream',
            'orientation = quaternion (w, x, y, z) of the attitude, angular_velocity = body rates '
            'rad/s, linear_acceleration = specific force m/s^2 (covariance[0] = -1: not measured)')
SETPOINT = Topic(f'{NAMESPACE}/setpoint', 'geometry_msgs/msg/Vector3Stamped', 'stream',
                 'vector = commanded angles u_m rad')
REFERENCE = Topic(f'{NAMESPACE}/reference', 'sensor_msgs/msg/JointState', 'stream',
                  'name = [roll, pitch, yaw], position = y_m, velocity = y_m_dot, effort = u_m: '
                  'x_m(t_k) and the model input u_m(t_k) of one step in one message')
TORQUE = Topic(f'{NAMESPACE}/torque_cmd', 'geometry_msgs/msg/Vector3Stamped', 'stream',
               'vector = body torque N m (rate commands rad/s in body_rate mode); stamp = the '
               'stamp of the measurement it answers (lockstep matching)')
DIAGNOSTICS = Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'reliable',
                    "one status named '<node>: <what>'; one KeyValue per number, written as the "
                    "number's text (counts '10890', reals shortest round-trip repr); arrays as "
                    "key[i]")
VEHICLE_STATE = Topic(f'{NAMESPACE}/vehicle_state', 'diagnostic_msgs/msg/DiagnosticArray', 'state',
                      'MAVLink bridge: link, armed, mode, counters')
RESET = Topic(f'{NAMESPACE}/reset', 'std_msgs/msg/Header', 'reliable',
              'stamp = the time the loop restarts at (t = 0 of controller and reference model), '
              'frame_id = why (the MAVLink bridge at the offboard switch: offboard)')
ENGAGED = Topic(f'{NAMESPACE}/engaged', 'std_msgs/msg/Bool', 'state',
                'MAVLink bridge: data = the controller output reaches the vehicle (armed, in the '
                'attitude mode, not on the ground); while False the controller node freezes '
                '(no step, no adaptation) and publishes zero')
CLOCK = Topic('/clock', 'rosgraph_msgs/msg/Clock', 'clock',
              'sim time of the lockstep plant (or of the MAVLink vehicle in lockstep)')

# What a run of the suite (and its bag) holds, in this order.
RUN_TOPICS = (ATTITUDE, IMU, SETPOINT, REFERENCE, TORQUE, DIAGNOSTICS)
# Diagnostics of the controller were on their own topic in bags written by earlier versions.
LEGACY_CONTROLLER_DIAGNOSTICS = '/fo/controller/diagnostics'

# Source nodes of the diagnostic statuses.
CONTROLLER = 'controller'
PLANT = 'attitude_plant'
BRIDGE = 'mavlink_bridge'


def resolve(name: str, namespace: str = '/') -> str:
    """ROS 2 resolution of an absolute or relative topic name (no ~ or substitutions)."""
    if name.startswith('/'):
        return name
    ns = '/' + namespace.strip('/')
    return (ns.rstrip('/') + '/' + name) if ns != '/' else '/' + name


def record_regex(namespace: str = '/') -> str:
    """What the recorder takes by default: the vehicle's streams in `namespace`, /diagnostics."""
    prefix = resolve(NAMESPACE, namespace)
    return f'^{prefix}/|^{DIAGNOSTICS.name}$'


def status_name(node: str, what: str = '') -> str:
    return f'{node}: {what}' if what else node


def status_source(name: str) -> str:
    """The node part of a status name ('/uav1/controller: asc' -> 'controller')."""
    return name.split(':', 1)[0].strip().rsplit('/', 1)[-1]


def status_namespace(name: str) -> str:
    """The namespace of a status name ('/uav1/controller: asc' -> '/uav1'; '/' for a name
    without one, as in bags of earlier versions)."""
    node = name.split(':', 1)[0].strip()
    return '/' + node.rsplit('/', 1)[0].strip('/') if '/' in node else '/'


def _same_namespace(a: str, b: str) -> bool:
    return '/' + a.strip('/') == '/' + b.strip('/')


def value_text(value: Any) -> str:
    """A diagnostic number as text: integers (and bools) without a fraction ('10890', not
    '10890.0'), reals as the shortest text that reads back to the same float."""
    if type(value) is float:         # the common case first
        return repr(value)
    if isinstance(value, (bool, np.bool_)):
        return '1' if value else '0'
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def flatten_values(values: Mapping[str, Any]) -> Dict[str, Any]:
    """Flat name -> number; arrays become name[i]; what is not a number is left out."""
    out: Dict[str, Any] = {}
    for key, value in values.items():
        if type(value) is float or type(value) is bool:   # what np.asarray(value).item() gives
            out[key] = value
            continue
        arr = np.asarray(value)
        if arr.dtype.kind not in 'biuf':
            continue
        if arr.ndim == 0:
            out[key] = arr.item()
        else:
            for i, v in enumerate(arr.reshape(-1).tolist()):
                out[f'{key}[{i}]'] = v
    return out


def key_values(values: Mapping[str, Any]):
    """(key, text) pairs of a status's values, as the contract writes them."""
    return [(k, repr(v) if type(v) is float else value_text(v))
            for k, v in flatten_values(values).items()]


def status_values(status) -> Dict[str, float]:
    """A status's KeyValues as floats (non-numeric values skipped); duck-typed, so it serves
    decoded bag messages and rclpy messages alike."""
    out = {}
    for kv in status.values:
        try:
            out[kv.key] = float(kv.value)
        except ValueError:
            pass
    return out


def find_status(msg, source: Optional[str] = None, namespace: Optional[str] = None):
    """The first status of a DiagnosticArray from node `source` (any status if None) in
    `namespace` (any if None), else None. Statuses are named by the node's full name
    ('/uav1/controller: asc'), so vehicles sharing /diagnostics are told apart."""
    for st in msg.status:
        if (source is None or status_source(st.name) == source) and (
                namespace is None or _same_namespace(status_namespace(st.name), namespace)):
            return st
    return None


def diagnostics_values(msg, source: Optional[str] = None,
                       namespace: Optional[str] = None) -> Dict[str, float]:
    """The values of the first status (of `source`, in `namespace`) as floats; {} if none."""
    st = find_status(msg, source, namespace)
    return {} if st is None else status_values(st)


def names(topics: Iterable[Topic] = RUN_TOPICS, namespace: str = '/'):
    return tuple(t.resolve(namespace) for t in topics)
