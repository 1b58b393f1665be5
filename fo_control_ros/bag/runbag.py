"""Write an offline run as a rosbag2 MCAP bag with the topics and layouts of a ROS run (no ROS
needed).

fo_control_ros.bag.BagWriter writes the rosbag2 container. Per step k (header stamp t_k = k dt in
sim time, log_time = start_ns + t_k) one message on each of fo_control_ros.topics.RUN_TOPICS, with
the layouts given there (the nodes publish the same); the controller's status on /diagnostics holds
every finite diagnostic of the step; frame_id 'base_link'. The IMU carries no acceleration
(covariance[0] = -1).
"""
import os
import time

import numpy as np

from fo_control_ros import topics
from fo_control_ros.models.kinematics import body_rates_from_euler_rates, euler_to_quaternion
from fo_control_ros.topics import AXES, FRAME_BODY as FRAME, value_text

ATT, IMU, SP, REF, TQ, DIAG = (t.default for t in topics.RUN_TOPICS)
TOPICS = {t.default: t.type for t in topics.RUN_TOPICS}
RELIABLE = tuple(t.default for t in topics.RUN_TOPICS if t.qos != 'stream')


def _header(ns):
    return {'stamp': {'sec': ns // 1_000_000_000, 'nanosec': ns % 1_000_000_000},
            'frame_id': FRAME}


def _v3(ns, v):
    return {'header': _header(ns),
            'vector': {'x': float(v[0]), 'y': float(v[1]), 'z': float(v[2])}}


def write_run_bag(result, path: str, start_ns: int | None = None,
                  controller_name: str | None = None) -> str:
    """Write `result` (RunResult) to the bag directory `path` (must not exist); returns the path.
    """
    from fo_control_ros.bag import BagWriter
    from fo_control_ros.bag.cdr import encode
    from fo_control_ros.bag.rosbag2_yaml import make_qos

    if os.path.exists(path):
        raise ValueError(
            f'--bag: output {path} already exists (remove it or choose another --output)')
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
            w(ATT, encode(TOPICS[ATT], _v3(ns, result.angles[k])), log, ns or None)
            w(IMU, encode(TOPICS[IMU], {
                'header': _header(ns),
                'orientation': {'w': float(q[k, 0]), 'x': float(q[k, 1]), 'y': float(q[k, 2]),
                                'z': float(q[k, 3])},
                'orientation_covariance': cov,
                'angular_velocity': {'x': float(rates[k, 0]), 'y': float(rates[k, 1]),
                                     'z': float(rates[k, 2])},
                'angular_velocity_covariance': cov,
                'linear_acceleration': {'x': 0.0, 'y': 0.0, 'z': 0.0},
                'linear_acceleration_covariance': no_acc}), log, ns or None)
            w(SP, encode(TOPICS[SP], _v3(ns, result.u_m[k])), log, ns or None)
            w(REF, encode(TOPICS[REF], {
                'header': _header(ns), 'name': list(AXES),
                'position': [float(v) for v in result.x_m[k, 0:3]],
                'velocity': [float(v) for v in result.x_m[k, 3:6]],
                'effort': [float(v) for v in result.u_m[k]]}), log, ns or None)
            w(TQ, encode(TOPICS[TQ], _v3(ns, result.u[k])), log, ns or None)
            values = [{'key': key, 'value': value_text(float(diag[key][k]))} for key in diag_keys
                      if np.isfinite(diag[key][k])]
            w(DIAG, encode(TOPICS[DIAG], {
                'header': _header(ns),
                'status': [{'level': 0, 'name': topics.status_name(topics.CONTROLLER, name),
                            'message': 'ok',
                            'hardware_id': 'fo_control_ros', 'values': values}]}), log, ns or None)
    return path
