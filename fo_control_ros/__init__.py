"""fo_control_ros: adaptive attitude control of quadrotors (DSAC, FO-DSAC, ASC) for ROS 2.

The subpackages fractional, models, control and simulation are ROS-free; only nodes/ imports rclpy.
"""
import os as _os
import sys as _sys

__version__ = '0.1.0'


def _derive_ament_prefix():
    # After `pip install` the package's share/ lives under the venv prefix; make ament_index find
    # it
    # (a sourced ROS workspace already sets AMENT_PREFIX_PATH and keeps precedence).
    marker = _os.path.join(_sys.prefix, 'share', 'ament_index', 'resource_index', 'packages')
    if not _os.path.isdir(marker):
        return
    paths = [p for p in _os.environ.get('AMENT_PREFIX_PATH', '').split(_os.pathsep) if p]
    if _sys.prefix not in paths:
        _os.environ['AMENT_PREFIX_PATH'] = _os.pathsep.join(paths + [_sys.prefix])


_derive_ament_prefix()
