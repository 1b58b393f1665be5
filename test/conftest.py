"""Test session set-up: DDS on loopback only, a ROS domain of this session's own.

The domain: FO_TEST_DOMAIN_ID if set, else an exported ROS_DOMAIN_ID (the user chose it), else a
free id 1..100 claimed with a lock file, so parallel sessions on one machine never share one.
"""
import fcntl
import os
import random
import tempfile

import pytest


def _claim_domain_id() -> str:
    """A ROS_DOMAIN_ID no other live test session on this machine holds (flock'ed lock files)."""
    ids = list(range(1, 101))  # valid on Linux with Fast DDS's default port mapping
    random.Random(os.getpid()).shuffle(ids)
    for domain in ids:
        path = os.path.join(tempfile.gettempdir(), f'fo_control_ros-domain-{domain}.lock')
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _HELD.append(fd)  # held until this process exits; the kernel releases it even after SIGKILL
        return str(domain)
    raise RuntimeError('all ROS domain ids 1..100 are held by other test sessions')


_HELD: list = []
# Set before anything imports rclpy; subprocesses started by tests inherit it.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def session_domain_id(environ) -> str:
    """The ROS_DOMAIN_ID of this test session (see the module docstring)."""
    return (environ.get('FO_TEST_DOMAIN_ID') or environ.get('ROS_DOMAIN_ID') or '').strip() \
        or _claim_domain_id()


os.environ['ROS_DOMAIN_ID'] = session_domain_id(os.environ)
os.environ.setdefault('MAVLINK20', '1')
os.environ.setdefault('MPLBACKEND', 'Agg')
# Small matrices only: BLAS worker threads just fight the nodes for the 2 cores (ms-long stalls).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')


@pytest.fixture
def ros_context():
    """An rclpy context of the test's own, shut down afterwards (rclpy imported only when used)."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


# ---------------------------------------------------------------- test tiers
# Markers (registered in setup.cfg, --strict-markers) are given here, by file and by test name,
# not in the test files. `make test` runs `-m 'not slow'`: the fast tier, a few minutes on a busy
# 2-core machine, with real DDS and real UDP tests in it; `make test-all` runs everything.
# Slow means long on a busy machine (closed-loop cells of tens of simulated seconds, node suites,
# flights); a slow property keeps a short copy in the fast tier where that keeps its coverage.

# file -> markers of every test in it
FILE_MARKS = {
    'test_bag_recorder.py': ('ros', 'slow'),
    'test_hostile_inputs.py': ('ros', 'slow'),
    'test_nodes_common.py': ('ros', 'slow'),
    'test_nodes_failsafe_log.py': ('ros', 'slow'),
    'test_nodes_lockstep.py': ('ros', 'slow'),
    'test_nodes_wall.py': ('ros', 'slow'),
    'test_replay.py': ('ros', 'slow'),
    'test_restart.py': ('ros', 'slow'),
    'test_ros_install.py': ('ros',),
    'test_suite.py': ('ros', 'slow'),
    'test_mavlink.py': ('mavlink', 'slow'),
    'test_mavlink_ardupilot.py': ('mavlink', 'ros', 'slow'),
    'test_mavlink_gcs.py': ('mavlink', 'slow'),
    'test_mavlink_node.py': ('mavlink', 'ros', 'slow'),
    'test_mavlink_up.py': ('mavlink', 'ros', 'slow'),
    'test_signing_poison.py': ('mavlink', 'slow'),
    'test_sitl.py': ('mavlink', 'slow'),
    'test_campaign_engine.py': ('dask', 'slow'),
}
# 'file::test' -> markers added to that test
TEST_MARKS = {
    'test_topics.py::test_namespace_moves_every_topic_of_a_node': ('ros',),
    'test_results.py::test_lockstep_controller_node_applies_the_scenario_dead_zone_inverse':
        ('ros', 'slow'),
    'test_cdr.py::test_diagnostic_array_as_rclpy_reads_it': ('ros',),
    'test_cdr.py::test_bad_bytes_named': ('ros',),
    'test_config_errors.py::test_up_checks_every_file_once_before_any_node_starts': ('ros', 'slow'),
    'test_control_asc_actuators.py::test_asc_actuator_set_flies_the_sitl_vehicle_over_mavlink':
        ('mavlink', 'slow'),
    'test_campaign_tune.py::test_tune_pid_and_asc_same_budget_resumed_after_interrupt':
        ('dask', 'slow'),
    'test_campaign_report.py::test_report_opens_in_headless_chromium': ('browser', 'slow'),
    'test_campaign_report.py::test_console_probe_sees_errors': ('browser', 'slow'),
    'test_packaging.py::test_regular_install_ships_share_data_and_ament_index': ('slow',),
}
# tests of a slow file kept in the fast tier (the real-DDS and real-UDP representatives)
FAST = {
    'test_mavlink.py::test_keep_rate_answers_every_attitude_sample_when_outputs_come_unevenly',
    'test_mavlink.py::test_bridge_config_rejects_bad_values_with_reasons',
    'test_nodes_common.py::test_core_and_nodes_share_one_validator',
    'test_nodes_common.py::test_input_guard_rejects_and_counts',
    'test_nodes_common.py::test_message_conversions_round_trip',
    'test_suite.py::test_session_domain_id_honours_an_exported_ros_domain_id',
    'test_suite.py::test_launch_file_builds_its_nodes_with_the_shared_builder',
}
SLOW_TESTS = set()   # filled below: 'file::test' measured long on a busy machine


def _key(item):
    return f'{item.path.name}::{getattr(item, "originalname", None) or item.name}'


def pytest_collection_modifyitems(config, items):
    seen_files = {item.path.name for item in items}
    seen = {_key(item) for item in items}
    stale = sorted(k for k in set(TEST_MARKS) | FAST | SLOW_TESTS
                   if k.split('::')[0] in seen_files and k not in seen)
    whole_files = not any('::' in a for a in config.args) and not config.getoption('keyword')
    if stale and whole_files:
        raise pytest.UsageError(f'test/conftest.py names tests that do not exist: {stale}')
    for item in items:
        key = _key(item)
        marks = set(FILE_MARKS.get(item.path.name, ())) | set(TEST_MARKS.get(key, ()))
        if key in SLOW_TESTS:
            marks.add('slow')
        if key in FAST:
            marks.discard('slow')
        for name in sorted(marks):
            item.add_marker(getattr(pytest.mark, name))
