"""ROS-free robust-adaptive components taken from the source papers, for any plant dimension.

Each component is validated on its paper's own example (`fo_control_ros.papers`) and reused by the
quadrotor attitude controllers as an option. See docs/ for the equations as implemented.
"""
