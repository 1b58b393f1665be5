# mavlink_bridge for current PX4 (>= 1.14) OFFBOARD or ArduPilot GUIDED_NOGPS: body rates + thrust.
# Pair with the controller parameters of config/body_rate.yaml (its output is a rate setpoint).
/**/mavlink_bridge:
  ros__parameters:
    output_mode: body_rate
    stream_rate_attitude: 250.0
    setpoint_rate: 250.0
    # Yaw 0.5 rad/s as fly --connect: ArduCopter's yaw follows a rate target with a lag of a few
    # tenths of a second, and against a 3.5 rad/s clip the adaptive yaw loop limit-cycles there
    # (up --connect --fly on ArduCopter 4.5.7 SITL: yaw RMS 1.62 rad at 3.5, see docs/mavlink.md).
    max_body_rate: [3.8, 3.8, 0.5]
