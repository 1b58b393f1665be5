# mavlink_bridge for current PX4 (>= 1.14) OFFBOARD or ArduPilot GUIDED_NOGPS: body rates + thrust.
# Pair with the controller parameters of config/body_rate.yaml (its output is a rate setpoint).
mavlink_bridge:
  ros__parameters:
    output_mode: body_rate
    stream_rate_attitude: 250.0
    setpoint_rate: 250.0
