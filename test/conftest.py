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
