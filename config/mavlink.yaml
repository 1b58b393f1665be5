# mavlink_bridge node (fo_control_ros/nodes/mavlink_bridge.py). Defaults suit PX4 SITL / the built-in
# SITL vehicle (`fo-control sitl --remote 127.0.0.1:14540`): the autopilot sends to our udpin port.
# For a Pixhawk on a companion UART use e.g. connection: /dev/ttyAMA0,921600 (mavutil syntax).
/**/mavlink_bridge:
  ros__parameters:
    connection: udpin:127.0.0.1:14540
    target_system: 1
    target_component: 1
    source_system: 1
    source_component: 191          # MAV_COMP_ID_ONBOARD_COMPUTER
    flavour: px4                   # px4 | ardupilot
    output_mode: torque            # torque (SET_ACTUATOR_CONTROL_TARGET) | body_rate (SET_ATTITUDE_TARGET)
    setpoint_rate: 250.0
    stream_rate_attitude: 250.0
    stream_rate_attitude_quaternion: 50.0
    stream_rate_highres_imu: 50.0
    stream_rate_sys_status: 5.0
    stream_rate_extended_sys_state: 5.0   # landed state (on the ground / in the air)
    stream_rate_global_position_int: 10.0 # altitude above home (~/takeoff, ~/land)
    takeoff_alt: 5.0               # ~/takeoff: m above home (ArduCopter; PX4 climbs to MIS_TAKEOFF_ALT)
    yaw_relative: true             # wall: yaw relative to the heading at the offboard switch
    request_streams_on_connect: true
    vehicle: iris                  # torque limit used to normalise torque-mode controls
    max_body_rate: [3.8, 3.8, 3.5]
    thrust: 0.5
    heartbeat_timeout: 3.0
    output_timeout: 0.1
    command_timeout: 0.5
    command_retries: 3
    rejected_retry_time: 5.0       # s of re-asking an arm / mode command answered TEMPORARILY_REJECTED
    prestream_time: 1.2
    signing_key_file: ''           # 32 raw bytes, 64 hex digits, or a passphrase (SHA-256)
    rt_priority: 0                 # SCHED_FIFO priority of the reader thread (benchmarks: p99 0.24 ms at 10 vs 3 ms at 0 on a loaded 2-core box)
