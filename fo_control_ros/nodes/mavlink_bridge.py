"""mavlink_bridge: thin rclpy node around fo_control_ros.mavlink.bridge.BridgeCore.

Publishes  /fo/attitude (Vector3Stamped, Euler angles of each ATTITUDE), /fo/imu (Imu: quaternion
           and body rates of the same ATTITUDE sample, acceleration of the newest HIGHRES_IMU);
           wall mode with `yaw_relative`: from the offboard switch on, the yaw (and quaternion)
           relative to the heading at the switch, as the yaw reference is,
           /fo/vehicle_state (DiagnosticArray, reliable + transient local: armed, mode, link up and
           why, counters), /diagnostics (the same status at 1 Hz), /fo/reset (std_msgs/Header,
           wall mode): at the offboard switch, so the controller and the reference model restart
           there (t = 0), /fo/engaged (std_msgs/Bool, latched, on each change): whether the
           controller's output reaches the vehicle; the controller node is frozen while it is
           false.
Subscribes /fo/torque_cmd (Vector3Stamped): the controller output, forwarded as a setpoint
           (torque mode: N m, normalised by the vehicle's torque limit; body_rate mode: rad/s).
Services   ~/arm (std_srvs/SetBool: true arm, false disarm), ~/offboard (SetBool: true pre-streams
           neutral setpoints for `prestream_time` s of vehicle time if not yet streaming, requests
           OFFBOARD / GUIDED_NOGPS, then forwards the controller; false leaves it),
           ~/request_streams (Trigger), ~/takeoff (Trigger: arm and climb to `takeoff_alt` under
           the autopilot's altitude control: ArduCopter GUIDED + NAV_TAKEOFF, PX4 NAV_TAKEOFF;
           answered at the altitude), ~/land (Trigger: hold, LAND, disarm once the vehicle
           reports itself on the ground). Each sends COMMAND_LONG with resend and timeout and
           reports the ACK; a mode is reported only once the autopilot's HEARTBEAT shows it. The
           services run in their own callback group on a multi-threaded executor: while one waits
           for an ACK, attitude and torque messages keep flowing.
A controller that goes silent for `output_timeout` gets a neutral setpoint at once (zero torque,
or zero body rates streamed = hold) and /diagnostics says WARN with the reason. While the vehicle
is disarmed, on the ground or out of the attitude mode, outputs are replaced by neutral ones.
Non-finite torque commands are rejected and counted (never sent). The signing key is read from
`signing_key_file` and never logged or published (only an 8-hex-digit id of it).
"""
import math
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import Bool, Header
from std_srvs.srv import SetBool, Trigger

from fo_control_ros.control.base import ParamSpec
from fo_control_ros.mavlink import link
from fo_control_ros.mavlink.bridge import OUTPUT_MODES, BridgeConfig, BridgeCore, CommandFailed
from fo_control_ros.models.kinematics import euler_to_quaternion
from fo_control_ros.nodes import common
from fo_control_ros.topics import value_text

TOPIC_VEHICLE_STATE = common.TOPIC_VEHICLE_STATE
STATE_QOS = common.STATE_QOS



def _text(v) -> str:
    # numbers as the topic contract writes them ('1', not 'True'; counts without a fraction)
    return value_text(v) if isinstance(v, (bool, int, float)) else str(v)


PARAMS = (
    ParamSpec('connection', 'udpin:127.0.0.1:14540',
              'mavutil connection string (udpin:, udpout:, tcp:, tcpin:, serial)',
              runtime=False),
    ParamSpec('target_system', 1,
              'autopilot system id (frames from others are ignored and counted)', 1, 255,
              runtime=False),
    ParamSpec('target_component', 1, 'autopilot component id', 0, 255, runtime=False),
    ParamSpec('source_system', 1, 'our system id', 1, 255, runtime=False),
    ParamSpec('source_component', 191, 'our component id (191: onboard computer)', 0, 255,
              runtime=False),
    ParamSpec('flavour', 'px4', 'autopilot flavour', choices=link.FLAVOURS, runtime=False),
    ParamSpec('output_mode', 'torque',
              "'torque' (SET_ACTUATOR_CONTROL_TARGET) or 'body_rate' (SET_ATTITUDE_TARGET)",
              choices=OUTPUT_MODES, runtime=False),
    ParamSpec('setpoint_rate', 250.0, 'neutral pre-stream rate fallback (Hz)', 1.0, 2000.0,
              runtime=False),
    ParamSpec('stream_rate_attitude', 250.0, 'requested ATTITUDE rate (Hz, 0 disables)', 0.0,
              2000.0, runtime=False),
    ParamSpec('stream_rate_attitude_quaternion', 50.0, 'requested ATTITUDE_QUATERNION rate (Hz)',
              0.0, 2000.0, runtime=False),
    ParamSpec('stream_rate_highres_imu', 50.0, 'requested HIGHRES_IMU rate (Hz)', 0.0, 2000.0,
              runtime=False),
    ParamSpec('stream_rate_sys_status', 5.0, 'requested SYS_STATUS rate (Hz)', 0.0, 2000.0,
              runtime=False),
    ParamSpec('stream_rate_extended_sys_state', 5.0,
              'requested EXTENDED_SYS_STATE rate (Hz; landed state: on the ground or in the air)',
              0.0, 2000.0, runtime=False),
    ParamSpec('stream_rate_global_position_int', 10.0,
              'requested GLOBAL_POSITION_INT rate (Hz; altitude above home for ~/takeoff, ~/land)',
              0.0, 2000.0, runtime=False),
    ParamSpec('stream_rate_local_position_ned', 50.0,
              'requested LOCAL_POSITION_NED rate (Hz; the altitude hold of body-rate flights and '
              'the climb of ~/takeoff)', 0.0, 2000.0, runtime=False),
    ParamSpec('takeoff_alt', 5.0,
              '~/takeoff: altitude above home (m; ArduCopter NAV_TAKEOFF, PX4 NAV_TAKEOFF to '
              "home's AMSL + it)", 0.5, 100.0, runtime=False),
    ParamSpec('yaw_relative', True,
              'wall: from the offboard switch on, /fo/attitude and /fo/imu carry the yaw '
              'relative to the heading at the switch (the yaw reference is relative to it)',
              runtime=False),
    ParamSpec('request_streams_on_connect', True,
              'send MAV_CMD_SET_MESSAGE_INTERVAL once the autopilot is seen',
              runtime=False),
    ParamSpec('vehicle', 'iris',
              'vehicle (sim/vehicles) whose torque limit normalises torque-mode controls',
              runtime=False),
    ParamSpec('max_body_rate', [3.8, 3.8, 3.5], 'body_rate mode setpoint clip (rad/s)', 1e-3,
              100.0, runtime=False),
    ParamSpec('thrust', 0.5, 'normalised thrust sent with every setpoint', 0.0, 1.0,
              runtime=False),
    ParamSpec('heartbeat_timeout', 3.0, 'autopilot heartbeat silence -> link down (s)', 0.1, 60.0,
              runtime=False),
    ParamSpec('output_timeout', 0.1, 'controller output silence -> stop streaming (s)', 0.001,
              60.0, runtime=False),
    ParamSpec('command_timeout', 0.5, 'COMMAND_ACK wait per try (s)', 0.01, 10.0, runtime=False),
    ParamSpec('command_retries', 3, 'resends of an unacknowledged command', 0, 20, runtime=False),
    ParamSpec('rejected_retry_time', 5.0,
              's to keep asking again when arm / mode is answered TEMPORARILY_REJECTED', 0.0, 60.0,
              runtime=False),
    ParamSpec('prestream_time', 1.2,
              'neutral setpoints before OFFBOARD is requested (s of vehicle time)', 0.0, 10.0,
              runtime=False),
    ParamSpec('signing_key_file', '', 'MAVLink 2 signing key file (empty: no signing)',
              runtime=False),
    ParamSpec('mode', 'wall',
              "wall: topics stamped with the ROS clock; lockstep: stamped with flight time "
              "k dt (vehicle clock, 0 at the offboard switch) and published from then on, "
              "reliable QoS, for the lockstep controller/reference nodes and a lockstep SITL "
              "vehicle", choices=common.MODES, runtime=False),
    ParamSpec('tilt_limit', 0.8,
              'wall, attitude loop: |roll| or |pitch| beyond this (rad) ends it into the '
              "autopilot's hold (0: off)", 0.0, 3.2, runtime=False),
    ParamSpec('controller_lost_time', 0.25,
              'wall, attitude loop: controller output stale this long (s, after output_timeout) '
              "-> the autopilot's hold mode", 0.0, 60.0, runtime=False),
    ParamSpec('hold_land_timeout', 30.0,
              "s in the autopilot's hold after a guard, a lost controller or a stop before the "
              'bridge lands the vehicle itself (~/land lands at once)', 0.0, 3600.0,
              runtime=False),
    ParamSpec('altitude_hold', 'auto',
              'body_rate thrust in the attitude loop: auto (PX4 and ArduCopter raw throttle: '
              'altitude hold around MPC_THR_HOVER / MOT_THST_HOVER; ArduCopter climb-rate '
              'thrust: climb_rate), off (the constant `thrust`), thrust, climb_rate',
              choices=('auto', 'off', 'thrust', 'climb_rate'), runtime=False),
    ParamSpec('republish_period', 0.25,
              'lockstep: a flight step the controller has not answered after this long (wall s) '
              'is published again (attitude, imu, /clock; the period doubles up to 8x), as the '
              'attitude_plant node does: a lost sample costs a re-send, not the vehicle\'s '
              'lockstep wait', 0.01, 10.0, runtime=False),
    ParamSpec('rt_priority', 0,
              'SCHED_FIFO priority of the MAVLink reader thread (0: normal; needs CAP_SYS_NICE)',
              0, 99, runtime=False),
)


class MavlinkBridge(Node):
    def __init__(self):
        super().__init__('mavlink_bridge')
        self.params = common.ParameterSet(self, PARAMS)
        p = self.params.values()
        key = link.load_signing_key(p['signing_key_file']) if p['signing_key_file'] else None
        from fo_control_ros.models.vehicle import load_vehicle
        vehicle = load_vehicle(p['vehicle'])
        self.cfg = BridgeConfig(
            connection=p['connection'], target_system=p['target_system'],
            target_component=p['target_component'],
            source_system=p['source_system'], source_component=p['source_component'],
            flavour=p['flavour'],
            output_mode=p['output_mode'], setpoint_rate=p['setpoint_rate'],
            stream_rates={'ATTITUDE': p['stream_rate_attitude'],
                          'ATTITUDE_QUATERNION': p['stream_rate_attitude_quaternion'],
                          'HIGHRES_IMU': p['stream_rate_highres_imu'],
                          'SYS_STATUS': p['stream_rate_sys_status'],
                          'EXTENDED_SYS_STATE': p['stream_rate_extended_sys_state'],
                          'GLOBAL_POSITION_INT': p['stream_rate_global_position_int'],
                          'LOCAL_POSITION_NED': p['stream_rate_local_position_ned']},
            torque_limit=tuple(vehicle.torque_limit), max_body_rate=tuple(p['max_body_rate']),
            thrust=p['thrust'],
            heartbeat_timeout=p['heartbeat_timeout'], output_timeout=p['output_timeout'],
            command_timeout=p['command_timeout'], command_retries=p['command_retries'],
            rejected_retry_time=p['rejected_retry_time'],
            signing_key=key,
            rt_priority=p['rt_priority'], keep_rate=p['mode'] == 'wall',
            # wall: the controller steps on the newest measurement; under a starved CPU a backlog
            # of ATTITUDE samples would only be published late and delay the COMMAND_ACKs
            conflate_attitude=p['mode'] == 'wall')
        self.tilt_limit = p['tilt_limit']
        self.controller_lost_time = p['controller_lost_time']
        self.hold_land_timeout = p['hold_land_timeout']
        self.altitude_hold = p['altitude_hold']
        self.guard = ''                 # why the attitude loop was ended into the hold, if it was
        self._guard_lock = threading.Lock()
        self._held_since = None         # monotonic s the vehicle went to the hold by a guard
        self._stale_since = None
        self.torque_sources = []        # nodes publishing /fo/torque_cmd (more than one: ERROR)
        self.prestream_time = p['prestream_time']
        self.takeoff_alt = p['takeoff_alt']
        self.yaw_relative = bool(p['yaw_relative']) and p['mode'] == 'wall'
        self.yaw0 = None                # wall, yaw_relative: heading at the offboard switch
        self.mode = p['mode']
        self.t0_ms = None               # lockstep: vehicle time of flight step 0
        self._flight = False
        self.republish_period = p['republish_period']
        self._step_lock = threading.Lock()
        self._last_step = None          # lockstep: (ns, attitude msg, imu msg) last published
        self._answered_ns = -1          # lockstep: newest step stamp a torque answered
        self._resend = (0.0, 0.0)       # lockstep: (monotonic s of the last send, period)
        self.republished = 0
        qos = common.stream_qos(self.mode)
        self.pub_clock = self.create_publisher(Clock, common.TOPIC_CLOCK, common.CLOCK_QOS) \
            if self.mode == 'lockstep' else None
        self.pub_att = self.create_publisher(Vector3Stamped, common.TOPIC_ATTITUDE, qos)
        self.pub_imu = self.create_publisher(Imu, common.TOPIC_IMU, qos)
        self.pub_state = self.create_publisher(DiagnosticArray, TOPIC_VEHICLE_STATE, STATE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, common.TOPIC_DIAGNOSTICS,
                                              common.RELIABLE_QOS)
        self.rejected_torque = 0
        self.create_subscription(Vector3Stamped, common.TOPIC_TORQUE, self._on_torque, qos)
        self.pub_reset = self.create_publisher(Header, common.TOPIC_RESET, common.RELIABLE_QOS)
        # latched: a controller node started later still learns that it must stay frozen
        self.pub_engaged = self.create_publisher(Bool, common.TOPIC_ENGAGED, common.STATE_QOS)
        self._engaged_sent = None
        self.resets_sent = 0
        # one command at a time, apart from the data path
        srv = MutuallyExclusiveCallbackGroup()
        self.create_service(SetBool, '~/arm', self._srv_arm, callback_group=srv)
        self.create_service(SetBool, '~/offboard', self._srv_offboard, callback_group=srv)
        self.create_service(Trigger, '~/request_streams', self._srv_streams, callback_group=srv)
        self.create_service(Trigger, '~/land', self._srv_land, callback_group=srv)
        self.create_service(Trigger, '~/takeoff', self._srv_takeoff, callback_group=srv)
        self.core = BridgeCore(self.cfg, on_attitude=self._on_attitude,
                               on_state=self._publish_state)
        self._streams_requested = not p['request_streams_on_connect']
        self.create_timer(1.0, self._tick)
        if self.mode == 'wall':
            self.create_timer(0.05, self._watch, callback_group=MutuallyExclusiveCallbackGroup())
        else:
            self.create_timer(min(0.05, self.republish_period / 2), self._republish,
                              callback_group=MutuallyExclusiveCallbackGroup())
        self.core.start()
        shown = {k: v for k, v in p.items() if k != 'signing_key_file'}
        shown['signing'] = f'on (key id {self.core.key_id})' if key else 'off'
        self.get_logger().info(common.summary_line('mavlink_bridge', shown))

    # ------------------------------------------------------------ MAVLink -> ROS
    def _on_attitude(self, s):
        if self._flight and self.mode == 'wall' and self.tilt_limit > 0 and not self.guard:
            tilt = max(abs(float(s.angles[0])), abs(float(s.angles[1])))
            if tilt > self.tilt_limit:
                self._trip(f'tilt {tilt:.2f} rad beyond tilt_limit {self.tilt_limit:g} rad')
        if self.mode == 'lockstep':
            if not self._flight:
                return
            if self.t0_ms is None:
                self.t0_ms = s.time_boot_ms
            ns = (s.time_boot_ms - self.t0_ms) * 1_000_000
        else:
            ns = self.get_clock().now().nanoseconds
        angles, quat = s.angles, s.quaternion
        if self.yaw0 is not None:
            angles = angles.copy()
            angles[2] = math.remainder(angles[2] - self.yaw0, 2 * math.pi)
            quat = euler_to_quaternion(angles)
        att = common.vector3_msg(ns, angles)
        imu = common.imu_msg(ns, quat, s.body_rates, s.accel)
        if self.mode == 'lockstep':
            with self._step_lock:
                self._last_step = (ns, att, imu)
                self._resend = (time.monotonic(), self.republish_period)
                self._send_step(ns, att, imu)
        else:
            self.pub_att.publish(att)
            self.pub_imu.publish(imu)

    def _send_step(self, ns, att, imu):
        # The lockstep nodes run on sim time: the vehicle's flight clock is it.
        self.pub_clock.publish(Clock(clock=common.ns_to_stamp(ns)))
        self.pub_att.publish(att)
        self.pub_imu.publish(imu)

    def _republish(self):
        """Lockstep: the step nobody answered yet (a sample lost on a best-effort reader, a
        controller that restarted) is sent again, the same messages; the controller answers a
        step it already computed from its cache, and the recorded bag keeps the first copy."""
        with self._step_lock:
            if not self._flight or self._last_step is None:
                return
            ns, att, imu = self._last_step
            sent, period = self._resend
            now = time.monotonic()
            if ns <= self._answered_ns or now - sent < period:
                return
            self._resend = (now, min(2.0 * period, 8.0 * self.republish_period))
            self.republished += 1
            self._send_step(ns, att, imu)

    def _status(self, state) -> DiagnosticStatus:
        st = DiagnosticStatus()
        st.name = 'mavlink_bridge: vehicle'
        st.hardware_id = f'mavlink {state["target"]}'
        if not state['link_up']:
            st.level, st.message = bytes([common.LEVEL_ERROR]), \
                f'link down: {state["link_reason"]}'
        elif self.guard:
            st.level = bytes([common.LEVEL_ERROR])
            st.message = f'attitude loop ended into the autopilot\'s hold: {self.guard}'
        elif len(self.torque_sources) > 1:
            st.level = bytes([common.LEVEL_ERROR])
            st.message = (f'{len(self.torque_sources)} publishers of {common.TOPIC_TORQUE}: '
                          f'{", ".join(self.torque_sources)} (one source per command stream)')
        elif state['output_state'] == 'stale':
            st.level = bytes([common.LEVEL_WARN])
            st.message = f'controller output stale: {self.core.stale_reason}'
        elif state['source'] == 'controller' and not state['engaged']:
            st.level = bytes([common.LEVEL_OK])
            st.message = (f'{state["mode"]}, {"armed" if state["armed"] else "disarmed"}, landed '
                          f'state {state["landed_state"]}: outputs held neutral (not in the '
                          'attitude loop)')
        else:
            st.level = bytes([common.LEVEL_OK])
            st.message = (f'{state["mode"]}, {"armed" if state["armed"] else "disarmed"}, '
                          f'{state["output_state"]}')
        vals = dict(state)
        vals['rejected_torque_cmd'] = self.rejected_torque
        vals['republished'] = getattr(self, 'republished', 0)
        vals['resets_sent'] = getattr(self, 'resets_sent', 0)
        vals['guard'] = getattr(self, 'guard', '')
        vals['torque_sources'] = ','.join(getattr(self, 'torque_sources', []))
        st.values = [KeyValue(key=k, value=_text(v)) for k, v in vals.items()]
        return st

    def _publish_state(self, state=None):
        state = state or self.core.state()
        if state['engaged'] != self._engaged_sent:
            self._engaged_sent = state['engaged']
            self.pub_engaged.publish(Bool(data=bool(state['engaged'])))
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [self._status(state)]
        self.pub_state.publish(arr)
        return arr

    def _tick(self):
        infos = self.get_publishers_info_by_topic(common.TOPIC_TORQUE)
        names = sorted({(i.node_namespace.rstrip('/') + '/' + i.node_name) for i in infos})
        if len(names) > 1 and names != self.torque_sources:
            self.get_logger().error(f'{len(names)} publishers of {common.TOPIC_TORQUE}: '
                                    f'{", ".join(names)}')
        self.torque_sources = names
        if not self._streams_requested and self.core.link_up:
            self._streams_requested = True
            self._request_streams()
        self.pub_diag.publish(self._publish_state())

    # ------------------------------------------------------------ ROS -> MAVLink
    def _on_torque(self, msg):
        u = common.vector3_array(msg)
        if not np.all(np.isfinite(u)):
            self.rejected_torque += 1
            return
        if self.mode == 'lockstep':
            if self.t0_ms is None:
                return
            # Answer the sample the command was computed for (its stamp), as the vehicle expects.
            ns = common.stamp_to_ns(msg.header.stamp)
            self._answered_ns = max(self._answered_ns, ns)
            self.core.send_output(u, self.t0_ms + ns // 1_000_000)
        else:
            self.core.send_output(u)

    # ------------------------------------------------------------ guards (wall clock)
    def _watch(self):
        core = self.core
        now = time.monotonic()
        if self._flight and not self.guard and core.output_state == 'stale':
            if self._stale_since is None:
                self._stale_since = now
            elif now - self._stale_since >= self.controller_lost_time:
                self._trip(f'controller output lost for {core.cfg.output_timeout:g} + '
                           f'{self.controller_lost_time:g} s')
        else:
            self._stale_since = None
        if self._held_since is not None and self.hold_land_timeout > 0 \
                and now - self._held_since > self.hold_land_timeout and core.armed:
            self._held_since = None
            self.get_logger().warning(f'held {self.hold_land_timeout:g} s without a ~/land: '
                                      'landing')
            threading.Thread(target=self._land_now, daemon=True).start()

    def _trip(self, why):
        """End the attitude loop into the autopilot's hold (from any thread, once)."""
        with self._guard_lock:
            if self.guard:
                return
            self.guard = why
        self._flight = False
        self.core.start_streaming('neutral')     # zero rates at once, then the mode change
        self.get_logger().error(f'{why}: switching to the autopilot\'s hold')
        threading.Thread(target=self._hold_now, daemon=True).start()

    def _hold_now(self):
        from fo_control_ros.mavlink.flight import hold_mode, set_mode_confirmed
        try:
            set_mode_confirmed(self.core, hold_mode(self.cfg.flavour))
            self.get_logger().warning(f'holding in {self.core.mode}')
        except CommandFailed as exc:
            self.get_logger().error(f'hold mode not confirmed: {exc}')
        self._held_since = time.monotonic()
        self._publish_state()

    def _land_now(self):
        from fo_control_ros.mavlink.flight import finish
        finish(self.core, log=self.get_logger().warning)

    def _request_streams(self):
        res = self.core.request_streams()
        bad = {k: v for k, v in res.items() if v != self.core.d.MAV_RESULT_ACCEPTED}
        if bad:
            self.get_logger().warning(f'stream rate requests not accepted: {bad}')
        return res, bad

    def _srv_streams(self, request, response):
        try:
            res, bad = self._request_streams()
            response.success = not bad
            response.message = f'results {res}'
        except CommandFailed as exc:
            response.success, response.message = False, str(exc)
        return response

    def _srv_arm(self, request, response):
        try:
            self.core.arm(bool(request.data))
            response.success, response.message = True, 'armed' if request.data else 'disarmed'
        except CommandFailed as exc:
            response.success, response.message = False, str(exc)
        return response

    def _srv_offboard(self, request, response):
        core = self.core
        try:
            if request.data:
                with self._guard_lock:
                    self.guard = ''
                self._held_since = None
                self._set_thrust()
                if not core.streaming:
                    core.start_streaming('neutral')
                    start = core.latest.time_boot_ms if core.latest else None
                    t_end = time.monotonic() + 10 * self.prestream_time + 5
                    while time.monotonic() < t_end and (
                            core.latest is None or start is None or
                            core.latest.time_boot_ms - start < self.prestream_time * 1000):
                        if start is None and core.latest is not None:
                            start = core.latest.time_boot_ms
                        time.sleep(0.005)
                core.set_offboard(True)
                if not core.wait_mode(lambda b: b.offboard, 3.0):
                    raise CommandFailed('offboard accepted but the heartbeat still shows '
                                        f'{core.mode}')
                if self.mode == 'wall':
                    if self.yaw_relative and core.latest is not None:
                        self.yaw0 = float(core.latest.angles[2])
                    self._reset_loop('offboard')
                core.start_streaming('controller')
                self._flight = True
                response.message = f'offboard ({core.mode}); forwarding {common.TOPIC_TORQUE}'
            else:
                # The flight ends before the mode change is sent: from the switch on the
                # autopilot's hold flies, and its samples (a free-running vehicle while the
                # ACK travels) are not the loop's (in lockstep they would be stamped as flight).
                self._flight = False
                core.start_streaming('neutral')
                core.set_offboard(False)
                if not core.wait_mode(lambda b: not b.offboard, 3.0):
                    raise CommandFailed('leave offboard accepted but the heartbeat still shows '
                                        f'{core.mode}')
                response.message = f'left offboard ({core.mode})'
            response.success = True
        except CommandFailed as exc:
            response.success, response.message = False, str(exc)
        return response

    def _reset_loop(self, why):
        # Wall clock: controller and reference model restart here (t = 0 at the switch): what the
        # controller adapted before, on the ground or in another mode, is not this loop's, and the
        # reference would otherwise be seconds into its scenario already. (Lockstep restarts its
        # flight clock at the switch instead.)
        msg = Header(frame_id=why)
        msg.stamp = self.get_clock().now().to_msg()
        self.pub_reset.publish(msg)
        self.resets_sent += 1

    def _set_thrust(self):
        # body rates on the wall clock (a real autopilot): thrust around the hover estimate
        # with the altitude hold, as fly --connect (mavlink/external.py)
        if self.cfg.output_mode != 'body_rate' or self.mode != 'wall' \
                or self.altitude_hold == 'off':
            return
        from fo_control_ros.mavlink.external import _thrust
        hover, hold = _thrust(self.core, self.get_logger().info)
        if self.altitude_hold != 'auto':
            hold = self.altitude_hold
        self.core.cfg.thrust = hover
        self.core.vertical.configure(hover, hold)

    def _srv_land(self, request, response):
        from fo_control_ros.mavlink.flight import finish
        msgs = []
        self._held_since = None
        self._flight = False
        response.success = finish(self.core, log=msgs.append)
        self.yaw0 = None
        response.message = '; '.join(msgs)
        return response

    def _srv_takeoff(self, request, response):
        # Arm and climb under the autopilot's own altitude control (ArduCopter GUIDED +
        # NAV_TAKEOFF, PX4 NAV_TAKEOFF); answered once the altitude is reached. Then ~/offboard.
        from fo_control_ros.mavlink.flight import takeoff
        msgs = []
        try:
            out = takeoff(self.core, self.takeoff_alt, log=msgs.append)
            # success only when the climb was measured: no altitude reported is no answer
            response.success = out['reached'] is not None
            msgs.append(f'take-off: {out["altitude"]:g} m, armed after {out["arm_s"]:.1f} s, '
                        + (f'climbed in {out["climb_s"]:.1f} s' if response.success else
                           'altitude not reported by the autopilot (no GLOBAL_POSITION_INT): '
                           'take-off not confirmed'))
        except CommandFailed as exc:
            response.success = False
            msgs.append(str(exc))
        response.message = '; '.join(msgs)
        return response

    def run(self, executor):
        # A multi-threaded executor of our own: service callbacks (own group) wait for ACKs on one
        # thread while the data path runs on another. spin_once in a loop (not spin()): Python
        # signal handlers get to run between callbacks.
        import rclpy
        from rclpy.executors import MultiThreadedExecutor
        executor.remove_node(self)
        mt = MultiThreadedExecutor(num_threads=3, context=self.context)
        mt.add_node(self)
        try:
            while rclpy.ok(context=self.context):
                mt.spin_once(timeout_sec=0.1)
        finally:
            mt.remove_node(self)
            mt.shutdown(timeout_sec=1.0)
        return 0

    def close(self):
        # Stopped (SIGINT/SIGTERM) with the vehicle in the air in the attitude loop: hand it to
        # the autopilot's hold before the link goes, never leave it on our last setpoint.
        core = self.core
        if core.link_up and core.armed and not core.on_ground and \
                (self._flight or core.offboard):
            self._flight = False
            self.guard = self.guard or 'bridge stopped'
            core.start_streaming('neutral')
            self._hold_now()
        core.close()


def main(args=None):
    return common.run_node(MavlinkBridge, args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
