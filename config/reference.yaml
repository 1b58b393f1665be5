# reference_model node (fo_control_ros/nodes/reference_model.py)
# `/**/reference_model`: applies in any namespace (config/suite.yaml: which entries win over `-p`).
/**/reference_model:
  ros__parameters:
    scenario: thesis_tracking     # its setpoint(t) drives G_m; '' = follow /fo/setpoint instead
    alpha: 1.0                    # model order when following /fo/setpoint (1 = integer G_m)
    lead: 20                      # lockstep: steps the open-loop reference may run ahead (>= 2x the plant's clock_every)
