# reference_model node (fo_control_ros/nodes/reference_model.py)
# Node-specific entries: they win over `-p name:=value` (see config/suite.yaml for how to override).
reference_model:
  ros__parameters:
    scenario: thesis_tracking     # its setpoint(t) drives G_m; '' = follow /fo/setpoint instead
    alpha: 1.0                    # model order when following /fo/setpoint (1 = integer G_m)
    lead: 20                      # lockstep: steps the open-loop reference may run ahead (>= 2x the plant's clock_every)
