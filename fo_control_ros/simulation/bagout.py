"""Write an offline run as a rosbag2 MCAP bag with the topics and layouts of a ROS run (no ROS needed).

Uses helper D's BagWriter (fo_control_ros.bag) for the rosbag2 container and mcap_ros2's CDR encoder
for the messages. Per step k (header stamp t_k = k dt in sim time, log_time = start_ns + t_k):
    /fo/attitude                 geometry_msgs/Vector3Stamped   measured Euler angles y
    /fo/imu                      sensor_msgs/Imu                quaternion (w,x,y,z) of y, body rates
                                                                (N(y) y_rate), no acceleration (cov -1)
    /fo/setpoint                 geometry_msgs/Vector3Stamped   u_m
    /fo/reference                sensor_msgs/JointState         position y_m, velocity y_m_dot, effort u_m
    /fo/torque_cmd               geometry_msgs/Vector3Stamped   u
    /fo/controller/diagnostics   diagnostic_msgs/DiagnosticArray one status, KeyValue(key, repr(float))
                                                                per finite diagnostic of the step
as the nodes publish them (fo_control_ros/nodes/common.py); frame_id 'base_link'.
"""
import os
import time

import numpy as np

from fo_control_ros.models.kinematics import body_rates_from_euler_rates, euler_to_quaternion

AXES = ('roll', 'pitch', 'yaw')
FRAME = 'base_link'
TOPICS = {
    '/fo/attitude': 'geometry_msgs/msg/Vector3Stamped',
    '/fo/imu': 'sensor_msgs/msg/Imu',
    '/fo/setpoint': 'geometry_msgs/msg/Vector3Stamped',
    '/fo/reference': 'sensor_msgs/msg/JointState',
    '/fo/torque_cmd': 'geometry_msgs/msg/Vector3Stamped',
    '/fo/controller/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}
RELIABLE = ('/fo/controller/diagnostics',)


def _header(ns):
    return {'stamp': {'sec': ns // 1_000_000_000, 'nanosec': ns % 1_000_000_000}, 'frame_id': FRAME}


def _v3(ns, v):
    return {'header': _header(ns), 'vector': {'x': float(v[0]), 'y': float(v[1]), 'z': float(v[2])}}


def write_run_bag(result, path: str, start_ns: int | None = None, controller_name: str | None = None) -> str:
    """Write `result` (RunResult) to the bag directory `path` (must not exist); returns the path."""
    from mcap_ros2._dynamic import serialize_dynamic

    from fo_control_ros.bag import BagWriter
    from fo_control_ros.bag import msgdef
    from fo_control_ros.bag.rosbag2_yaml import make_qos

    if os.path.exists(path):
        raise ValueError(f'--bag: output {path} already exists (remove it or choose another --output)')
    enc = {}
    for typ in set(TOPICS.values()):
        enc[typ] = serialize_dynamic(typ, msgdef.full_text(typ))[typ]
    start = time.time_ns() if start_ns is None else int(start_ns)
    name = controller_name or result.name or 'controller'
    q = euler_to_quaternion(result.angles)
    rates = body_rates_from_euler_rates(result.angles, result.y_rate)
    stamps = np.round(np.asarray(result.t) * 1e9).astype(np.int64)
    diag_keys = sorted(result.diagnostics)
    diag = {k: np.asarray(result.diagnostics[k], float) for k in diag_keys}
    best_effort = make_qos(depth=1, reliability='best_effort')
    reliable = make_qos(depth=10, reliability='reliable')
    cov = [0.0] * 9
    no_acc = [-1.0] + [0.0] * 8
    with BagWriter(path) as bag:
        for topic, typ in TOPICS.items():
            bag.add_topic(topic, typ, [reliable if topic in RELIABLE else best_effort])
        for k, ns in enumerate(stamps.tolist()):
            log = start + ns
            w = bag.write
            w('/fo/attitude', enc[TOPICS['/fo/attitude']](_v3(ns, result.angles[k])), log, ns or None)
            w('/fo/imu', enc[TOPICS['/fo/imu']]({
                'header': _header(ns),
                'orientation': {'w': float(q[k, 0]), 'x': float(q[k, 1]), 'y': float(q[k, 2]), 'z': float(q[k, 3])},
                'orientation_covariance': cov,
                'angular_velocity': {'x': float(rates[k, 0]), 'y': float(rates[k, 1]), 'z': float(rates[k, 2])},
                'angular_velocity_covariance': cov,
                'linear_acceleration': {'x': 0.0, 'y': 0.0, 'z': 0.0},
                'linear_acceleration_covariance': no_acc}), log, ns or None)
            w('/fo/setpoint', enc[TOPICS['/fo/setpoint']](_v3(ns, result.u_m[k])), log, ns or None)
            w('/fo/reference', enc[TOPICS['/fo/reference']]({
                'header': _header(ns), 'name': list(AXES),
                'position': [float(v) for v in result.x_m[k, 0:3]],
                'velocity': [float(v) for v in result.x_m[k, 3:6]],
                'effort': [float(v) for v in result.u_m[k]]}), log, ns or None)
            w('/fo/torque_cmd', enc[TOPICS['/fo/torque_cmd']](_v3(ns, result.u[k])), log, ns or None)
            values = [{'key': key, 'value': repr(float(diag[key][k]))} for key in diag_keys
                      if np.isfinite(diag[key][k])]
            w('/fo/controller/diagnostics', enc[TOPICS['/fo/controller/diagnostics']]({
                'header': _header(ns),
                'status': [{'level': 0, 'name': f'controller: {name}', 'message': 'ok',
                            'hardware_id': 'fo_control_ros', 'values': values}]}), log, ns or None)
    return path
