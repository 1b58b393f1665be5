# attitude_plant node (fo_control_ros/nodes/attitude_plant.py)
# `/**/attitude_plant`: applies in any namespace (config/suite.yaml: which entries win over `-p`).
/**/attitude_plant:
  ros__parameters:
    scenario: thesis_tracking     # sim/scenarios/<name>.yaml: vehicle, initial state, plant options
    duration: 0.0                 # simulated seconds until the plant stops (0 = run until shut down)
    republish_period: 0.25        # lockstep: re-publish an unanswered step after this wall time (s), doubling
    diagnostics_period: 1.0       # period of the plant's status on /diagnostics (s, wall)
