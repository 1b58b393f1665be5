# controller node (fo_control_ros/nodes/controller.py). The controller's own gains default to
# config/<algorithm>.yaml; set them here (same names) or at run time with `ros2 param set`.
# `/**/controller`: applies in any namespace (config/suite.yaml: which entries win over `-p`).
/**/controller:
  ros__parameters:
    algorithm: asc                # asc | dsac | fodsac | sac | pid
    input_timeout: 0.02           # wall mode: inputs older than this (s) -> failsafe
    hold: zero                    # failsafe command: zero torque, or the last command
    trigger: pair                 # wall mode: step on attitude+imu pairs (pair) or on each attitude
    diagnostics_every: 50         # status on /diagnostics every N steps (20 Hz at 1 kHz)
