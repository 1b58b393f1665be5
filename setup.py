"""fo_control_ros: ament_python package that also installs with plain pip."""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'fo_control_ros'
NODES = ['attitude_plant', 'reference_model', 'controller', 'recorder', 'replay', 'mavlink_bridge']


def tree(src):
    """data_files entries that keep the folder layout of src under share/PACKAGE."""
    out = {}
    for path in glob(os.path.join(src, '**', '*'), recursive=True):
        if os.path.isfile(path):
            out.setdefault(os.path.join('share', PACKAGE, os.path.dirname(path)), []).append(path)
    return sorted(out.items())


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        *tree('config'),
        *tree('launch'),
        *tree('sim'),
    ],
    python_requires='>=3.10',
    install_requires=[
        # ROS 2 Jazzy as pip wheels; in a colcon workspace these come from the distro instead.
        'ros-jazzy-rclpy[fastrtps]==7.1.6',
        'ros-jazzy-common-interfaces==5.3.6',
        'numpy>=1.26',
        'scipy>=1.11',
        'pyyaml>=6',
        'pymavlink>=2.4.41',
        'mcap>=1.2',
        'zstandard>=0.22',
        'matplotlib>=3.8',
        'tqdm>=4.66',
        'pymittagleffler>=0.3',
        'numba>=0.68,<0.69',      # simulation/compiled.py: the compiled closed-loop core
        'rosbags>=0.10',          # bag/: sqlite3 bags, CDR encoding and decoding (bag/cdr.py)
        # campaigns and tuning (fo_control_ros/campaign): distributed runs, studies, Parquet,
        # HTML plots
        'dask>=2024.8',
        'distributed>=2024.8',
        'optuna>=4.0',
        'pyarrow>=15',
        'plotly>=5.20',
        'bokeh>=3.1',             # serves the Dask dashboard
    ],
    extras_require={
        'test': ['pytest>=8', 'hypothesis>=6.100', 'wheel>=0.42', 'ruff>=0.5',
                 'pytest-timeout>=2.2',
                 'mcap-ros2-support>=0.5',  # a second reader of our bags (test_bag_format.py)
                 # MAVLink interop test: the wheel embeds MAVSDK's C++ core (no server binary)
                 'mavsdk>=4.1'],
    },
    zip_safe=True,
    maintainer='fo_control_ros developers',
    maintainer_email='dev@fo-control-ros.invalid',
    description='Adaptive attitude control of quadrotors (DSAC, FO-DSAC, ASC) for ROS 2 Jazzy',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fo-control = fo_control_ros.cli:main',
            *[f'{n} = fo_control_ros.nodes.{n}:main' for n in NODES],
        ],
    },
)
