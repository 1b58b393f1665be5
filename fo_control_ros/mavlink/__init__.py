"""MAVLink bridge logic and the SITL-style vehicle, ROS-free (the ROS flight, bridge/controller/
reference/recorder as node processes, is nodes/fly.py; the bridge node nodes/mavlink_bridge.py).

    link.py         dialects, PX4/ArduPilot mode numbers, counters, signing, frame intake (the
                    filter every received datagram goes through)
    vehicle.py      SitlVehicle: the attitude plant behind a PX4/ArduPilot-like MAVLink endpoint
    ratecontrol.py  the vehicle's PX4-structure attitude P -> body-rate PID
    bridge.py       BridgeCore: the companion side (heartbeat, streams, commands with ACK/resend,
                    setpoint output in torque or body_rate mode, failsafes)
    flight.py       loopback flight with the controller hosted on the bridge core; offline twin
    fuzz.py         hostile input for tests and benchmarks
    (cli/mavlink.py: `fo-control sitl`, `fo-control fly --sitl`)

MAVLink 2 is selected here, before anything imports pymavlink: mavutil reads MAVLINK20 when it
picks a dialect module. The parsers use the v20 dialect modules directly anyway, so a pymavlink
imported earlier in MAVLink 1 mode cannot downgrade our links.
"""
import os

os.environ['MAVLINK20'] = '1'
