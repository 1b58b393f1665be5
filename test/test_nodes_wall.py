"""Wall-clock mode over real DDS, nodes in separate processes: input hygiene, parameter refusal,
and the failsafe when the plant dies (and recovery when it comes back).

One suite run serves all checks (starting ROS processes is the expensive part on a 2-core machine).
Only behaviour is asserted: the tracking quality and the failsafe's latency in wall-clock mode
depend on scheduling and are measured by benchmarks/wall_tracking.py and printed here.
"""
import re
import signal
import subprocess
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rcl_interfaces.srv import SetParameters

from fo_control_ros.nodes import common as c
from fo_control_ros.nodes.monitor import Monitor
from fo_control_ros.nodes.suite import Suite, SuiteOptions, node_command, spawn

RATE = 500.0
TIMEOUT = 0.02      # the controller's default input_timeout


def _set(node, ctx, name, value):
    client = node.create_client(SetParameters, '/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=30.0)
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.spin_until_future_complete(future, timeout_sec=30.0)
    executor.remove_node(node)
    executor.shutdown()
    assert future.done(), 'set_parameters service did not answer'
    node.destroy_client(client)
    return future.result().results[0]


def test_wall_clock_hygiene_parameters_failsafe_and_recovery(ros_context, tmp_path):
    ctx = ros_context
    monitor = Monitor('wall', name='fo_test_wall_monitor2', context=ctx, imu=False)
    opts = SuiteOptions(mode='wall', rate=RATE, algorithm='asc', scenario='thesis_tracking')
    suite = Suite(opts, log_dir=str(tmp_path / 'logs'))
    plant2 = None
    try:
        suite.start()
        assert monitor.wait_for(lambda m: len(m.torque_by_stamp) > 100, 60), 'no torque command from the controller'
        node = rclpy.create_node('fo_test_wall_client', context=ctx)
        # -- 2. a bad parameter set is refused with the reason; a good one is taken
        r = _set(node, ctx, 'gamma_p_e', [-1.0, 20.0, 20.0])
        assert not r.successful and 'gamma_p_e' in r.reason and '[0, 1e+09]' in r.reason, r.reason
        r = _set(node, ctx, 'gamma_p_e', 'large')
        assert not r.successful and 'gamma_p_e' in r.reason and 'list of 3 numbers' in r.reason, r.reason
        r = _set(node, ctx, 'input_timeout', 50.0)
        assert not r.successful and 'input_timeout' in r.reason and '10' in r.reason, r.reason
        r = _set(node, ctx, 'algorithm', 'pid')
        assert not r.successful and 'algorithm' in r.reason, r.reason
        r = _set(node, ctx, 'gamma_p_e', [25.0, 25.0, 25.0])
        assert r.successful, r.reason
        assert monitor.wait_for(lambda m: m.diagnostics and m.diagnostics[-1][3].get('param_sets', 0) >= 1, 10)

        # -- 3. NaN and wrongly sized attitude are rejected and counted, never used
        pub = node.create_publisher(c.Vector3Stamped, c.TOPIC_ATTITUDE, c.SENSOR_QOS)
        time.sleep(1.0)  # discovery of the new publisher
        # Keep sending: with depth-1 sensor QoS the plant's next sample may replace one in the queue.
        rejected = lambda m: m.diagnostics and m.diagnostics[-1][3].get('rejected.attitude', 0) >= 1  # noqa: E731
        end = time.monotonic() + 15
        while not rejected(monitor) and time.monotonic() < end:
            pub.publish(c.vector3_msg(time.time_ns(), [float('nan'), 0.0, 0.0]))
            time.sleep(0.02)
        assert monitor.wait_for(rejected, 5), monitor.diagnostics[-1][3] if monitor.diagnostics else 'no diagnostics'
        with monitor.lock:
            torques = [u for _, _, u in monitor.torque]
        assert np.all(np.isfinite(torques))

        # -- 4. kill the plant: zero torque and a reported fault after input_timeout
        suite.procs['attitude_plant'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        assert monitor.wait_for(lambda m: any(tr > killed and not np.any(u) for tr, _, u in m.torque), 10), \
            'no zero torque after the plant died'
        with monitor.lock:
            last_att = max(tr for tr, _ in monitor.attitude_recv)
            first_zero = min(tr for tr, _, u in monitor.torque if tr > killed and not np.any(u))
        stale_attitude = lambda msg: re.search(r'attitude stale ([0-9.]+) ms', msg)  # noqa: E731
        assert monitor.wait_for(lambda m: any(lvl == c.LEVEL_ERROR and stale_attitude(msg)
                                              for tr, lvl, msg, d, _ in m.diagnostics if tr > killed), 10)
        with monitor.lock:
            # the report that names the dead plant's attitude (under load another input may have
            # gone stale first and opened the failsafe; its reason then lists attitude too)
            msg, fault = [(msg, d) for tr, lvl, msg, d, _ in monitor.diagnostics
                          if tr > killed and lvl == c.LEVEL_ERROR and stale_attitude(msg)][0]
        age_ms = float(stale_attitude(msg).group(1))
        gap = first_zero - last_att
        print(f'failsafe: zero torque {gap * 1e3:.1f} ms after the last attitude (input_timeout '
              f'{TIMEOUT * 1e3:.0f} ms), reported at data age {age_ms:.1f} ms')
        assert fault['failsafe.active'] == 1.0
        # Never before the data is older than input_timeout (how much later depends on scheduling)
        assert age_ms >= TIMEOUT * 1e3, msg

        # -- 5. the plant comes back: control resumes (non-zero torque, fault cleared)
        plant2 = spawn(node_command('attitude_plant', opts, str(tmp_path)), env=suite.env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        back = time.monotonic()
        assert monitor.wait_for(lambda m: any(tr > back and np.any(u) for tr, _, u in m.torque), 60)
        assert monitor.wait_for(lambda m: any(tr > back and lvl != c.LEVEL_ERROR and d.get('failsafe.active') == 0.0
                                              for tr, lvl, msg, d, _ in m.diagnostics), 30)
        node.destroy_node()
    finally:
        if plant2 is not None:
            plant2.send_signal(signal.SIGINT)
            plant2.wait(timeout=20)
        codes = suite.stop()
        monitor.close()
    assert codes['controller'] == 0 and codes['reference_model'] == 0, codes
