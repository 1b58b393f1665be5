"""The topic contract (fo_control_ros.topics): ROS-free, relative names that a namespace moves,
diagnostics as numbers' text, and the nodes really using it over DDS."""
import os
import subprocess
import sys
import time

import numpy as np

from fo_control_ros import topics

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_contract_imports_without_ros():
    code = 'import sys, fo_control_ros.topics; assert "rclpy" not in sys.modules'
    subprocess.run([sys.executable, '-c', code], check=True, cwd=ROOT)


def test_default_names_and_namespacing():
    assert topics.names() == ('/fo/attitude', '/fo/imu', '/fo/setpoint', '/fo/reference', '/fo/torque_cmd',
                              '/diagnostics')
    assert topics.ATTITUDE.resolve('/uav1') == '/uav1/fo/attitude'
    assert topics.TORQUE.resolve('/fleet/uav2/') == '/fleet/uav2/fo/torque_cmd'
    assert topics.DIAGNOSTICS.resolve('/uav1') == '/diagnostics'    # the aggregator's topic
    assert topics.CLOCK.resolve('/uav1') == '/clock'
    assert all(t.qos in topics.QOS_INTENTS for t in topics.RUN_TOPICS)
    import re
    rx = re.compile(topics.record_regex('/uav1'))
    assert rx.search('/uav1/fo/imu') and rx.search('/diagnostics')
    assert not rx.search('/fo/imu') and not rx.search('/uav10/fo/imu') and not rx.search('/diagnostics_agg')


def test_value_text_counts_without_fraction_and_reals_exact():
    assert topics.value_text(10890) == '10890'
    assert topics.value_text(np.int64(10890)) == '10890'
    assert topics.value_text(True) == '1'
    assert topics.value_text(0.1) == '0.1' and float(topics.value_text(1 / 3)) == 1 / 3
    assert topics.value_text(float('nan')) == 'nan'
    assert dict(topics.key_values({'steps': 10890, 'K': np.array([1.5, 2.0]), 'name': 'x'})) == \
        {'steps': '10890', 'K[0]': '1.5', 'K[1]': '2.0'}
    assert topics.status_source('controller: asc') == 'controller'
    assert topics.status_source('/uav1/attitude_plant') == 'attitude_plant'


def test_namespace_moves_every_topic_of_a_node(ros_context, tmp_path):
    """`__ns:=/uav1` puts the controller's streams under /uav1/fo/; diagnostics stay on /diagnostics."""
    import rclpy
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    log = open(tmp_path / 'controller.log', 'w+')
    proc = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.nodes.controller', '--ros-args',
                             '-r', '__ns:=/uav1', '-p', 'mode:=wall'], env=env,
                            stdout=log, stderr=subprocess.STDOUT)
    node = rclpy.create_node('fo_test_ns_probe', context=ros_context)
    try:
        pubs, subs = set(), set()
        end = time.monotonic() + 60
        while time.monotonic() < end and not ({'/uav1/fo/torque_cmd', '/diagnostics'} <= pubs and
                                              '/uav1/fo/attitude' in subs):
            try:
                pubs = {n for n, _ in node.get_publisher_names_and_types_by_node('controller', '/uav1')}
                subs = {n for n, _ in node.get_subscriber_names_and_types_by_node('controller', '/uav1')}
            except Exception:   # not discovered yet
                pass
            time.sleep(0.2)
    finally:
        node.destroy_node()
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            log.seek(0)
            raise AssertionError(f'the controller did not stop within 30 s of SIGTERM (topics '
                                 f'seen: {sorted(pubs | subs)}); its output:\n{log.read()}')
        finally:
            log.close()
    assert {'/uav1/fo/torque_cmd', '/diagnostics'} <= pubs, pubs
    assert {'/uav1/fo/attitude', '/uav1/fo/imu', '/uav1/fo/reference'} <= subs, subs
    assert not any(n.startswith('/fo/') for n in pubs | subs), (pubs, subs)
