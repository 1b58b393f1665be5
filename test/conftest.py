"""Test session set-up: DDS on loopback only, a ROS domain of this session's own."""
import os

# Set before anything imports rclpy; subprocesses started by tests inherit it.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if 'FO_TEST_DOMAIN_ID' in os.environ:
    os.environ['ROS_DOMAIN_ID'] = os.environ['FO_TEST_DOMAIN_ID']
else:
    # 1..100: valid on Linux for Fast DDS port mapping; the pid keeps parallel sessions apart.
    os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ.setdefault('MAVLINK20', '1')
os.environ.setdefault('MPLBACKEND', 'Agg')
# Small matrices only: BLAS worker threads just fight the nodes for the 2 cores (ms-long stalls).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')
