"""controller node: hosts any controller of fo_control_ros.control (asc|dsac|fodsac|sac|pid).

Subscribes fo/attitude, fo/imu (y and body rates -> y_rate = kinematics.euler_rates(y, omega)) and
fo/reference (x_m and u_m of one step, see reference_model.py); publishes fo/torque_cmd stamped
with the measurement's stamp, and its status 'controller: <algorithm>' on /diagnostics
(fo_control_ros.topics; relative names resolve to /fo/... in the root namespace).

Parameters: the node's own (below) plus the chosen controller's PARAMS under their own names, with
defaults from config/<algorithm>.yaml; runtime ones can be set while running and take effect on the
next step (controller.set_param), others are read-only.

mode=lockstep: steps exactly once per measurement stamp t_k, when attitude, imu and reference
  stamped t_k are all there (reference may have arrived earlier). A repeated measurement for a
  step already answered (the plant re-publishing) gets the cached command again, never a second
  controller step.
mode=wall: steps on each new measurement (attitude and imu with the same stamp, or, with
  trigger=attitude, each attitude with the latest imu) using the newest reference, its y_m moved to
  the measurement's stamp with y_m_dot (align_reference; both are stamped with the time they stand
  for). A watchdog (every input_timeout/4) checks input ages (receive time, monotonic clock):
  attitude, imu or reference older than input_timeout -> failsafe: the hold command (zero torque,
  or the last command with hold=last) is published every watchdog tick and the diagnostics report
  the fault at level ERROR; control resumes on fresh data. While fo/engaged (the MAVLink bridge,
  latched) is false, the node is frozen: each measurement is answered with zero and counted
  (`held`), the controller is not stepped, so nothing adapts on the ground or out of the attitude
  mode. In lockstep there is no watchdog: sim
  time only advances when the loop does, so nothing goes stale.
NaN/Inf or wrongly sized inputs are rejected and counted (diagnostics rejected.*), never used.
The controller is stepped with t_k = k dt (k from the stamp), y, y_rate, x_m, u_m exactly as in the
offline runner (simulation/runner.py). With `scenario` set, the scenario's host settings apply as
in every host (Scenario.host_controller: the dead-zone inverse in front of the output).
"""
import math
import time

import numpy as np
from rclpy.node import Node
from geometry_msgs.msg import Vector3Stamped
from diagnostic_msgs.msg import DiagnosticArray

from fo_control_ros import guards
from fo_control_ros.control.base import ParamSpec
from fo_control_ros.nodes import cdr, common as c
from fo_control_ros.nodes.loop import WaitSetLoop, wait_matched
from fo_control_ros.topics import status_name

ALGORITHMS = ('asc', 'dsac', 'fodsac', 'sac', 'pid')
NODE_PARAMS = (
    ParamSpec('algorithm', 'asc', 'controller to host', choices=ALGORITHMS, runtime=False),
    ParamSpec('mode', 'wall', 'timing: wall or lockstep (see attitude_plant)', choices=c.MODES,
              runtime=False),
    ParamSpec('rate', 1000.0,
              'control rate in Hz (controller dt = 1/rate; equal to the plant rate)',
              100.0, 2000.0, runtime=False),
    ParamSpec('input_timeout', 0.02,
              'wall: attitude/imu/reference older than this (s) -> failsafe', 0.001, 10.0),
    ParamSpec('hold', 'zero', 'failsafe command: zero torque or the last command',
              choices=('zero', 'last')),
    ParamSpec('trigger', 'pair',
              'wall: step on attitude+imu with equal stamps (pair) or on each attitude',
              choices=('pair', 'attitude'), runtime=False),
    ParamSpec('align_reference', True,
              'wall: move y_m to the measurement stamp with y_m_dot (the reference '
              'sample is up to a period plus transport older than the measurement)'),
    ParamSpec('vehicle', 'iris',
              'vehicle the controller flies (sim/vehicles/ name or YAML path): a normalised '
              'parameter file (scaling: vehicle) is turned into physical gains for it',
              runtime=False),
    ParamSpec('diagnostics_every', 50, 'publish diagnostics every N control steps', 1, 100000),
    ParamSpec('scenario', '', "scenario whose host settings apply (dead-zone inverse); '' = none",
              runtime=False),
    ParamSpec('track_error_warn', 0.5,
              'diagnostics WARN when |y_m - y| on any axis exceeds this (rad)',
              1e-6, 1e3),
    ParamSpec('track_error_error', 2.0,
              'diagnostics ERROR when |y_m - y| on any axis exceeds this (rad)',
              1e-6, 1e3),
    ParamSpec('gain_limit', 1e6,
              'diagnostics ERROR when any adaptive gain |K| exceeds this (diverging)',
              1.0, 1e300),
    ParamSpec('wait_subscribers', 0,
              'lockstep: answer the first step only once /fo/torque_cmd has this many '
              'matched subscribers (the plant and a recorder: 2), besides every one the graph '
              'shows; a recorder whose participant this node has not discovered yet is not in the '
              'graph',
              0, 100, runtime=False),
    ParamSpec('restart_gap', 1.0,
              'wall: after a failsafe longer than this (s) the controller resets its '
              'adaptive state and restarts its time from the live measurement', 0.0, 3600.0),
) + c.guard_specs()


def controller_specs(algorithm: str, given=None):
    """The ParamSpecs the node declares for the controller, with defaults from
    config/<algorithm>.yaml where it has them: those of the stages that the file and `given` (the
    start-up values of 'stages' and the earlier stage flags, control/stages.py) choose. With
    given None: every parameter the controller accepts, every stage's and the flags too (what a
    parameter file may name)."""
    import dataclasses
    from fo_control_ros import control
    from fo_control_ros.control import stages as cst
    cls = control.controller_class(algorithm)
    defaults = _file_params(algorithm)
    if given is None:
        specs = cls.param_specs(tuple(cst.STAGES)) + cst.NAME_SPECS[1:]
    else:
        defaults = cst.overlay(defaults, given, algorithm)
        specs = cls.param_specs(defaults.pop('stages'))
    return tuple(dataclasses.replace(s, default=_as_default(s.default, defaults[s.name]))
                 if s.name in defaults else s for s in specs)


def _file_params(algorithm):
    from fo_control_ros import control
    try:
        return dict(control.load_params(algorithm))
    except FileNotFoundError:
        return {}


def _as_default(template, value):
    if isinstance(template, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value

# wall: a 'recover' request is sent again while unanswered, first after 0.1 s, the wait doubling
# up to 2 s
RECOVER_ASK_FIRST_S, RECOVER_ASK_MAX_S = 0.1, 2.0
LOG_THROTTLE_S = 5.0   # at most one failsafe warning (and one resume line) per 5 s


class ControllerNode(Node):
    def __init__(self):
        super().__init__('controller', automatically_declare_parameters_from_overrides=False)
        self.node_params = c.ParameterSet(self, NODE_PARAMS)
        p = self.node_params.values()
        self.algorithm = p['algorithm']
        self.mode = p['mode']
        self.dt = 1.0 / p['rate']
        self.dt_ns = int(round(self.dt * 1e9))
        from fo_control_ros import control
        from fo_control_ros.models import kinematics
        self.euler_rates = kinematics.euler_rates_floats
        # the stages are chosen at start-up ('stages' or the earlier flags, from the files and -p);
        # the parameters of those stages are declared, nothing else
        from fo_control_ros.control import stages as cst
        overrides = getattr(self, '_parameter_overrides', {})
        chosen = {k: c._plain(overrides[k].value) for k in set(cst.CHOOSING) | set(cst.STAGE_OF)
                  if k in overrides}
        specs = controller_specs(self.algorithm, chosen)
        self.stages = cst.overlay(_file_params(self.algorithm), chosen, self.algorithm)['stages']
        # an earlier file's flags, and its parameters of stages those flags leave off, were read
        # here (translated or dropped): not unknown parameters
        self.consumed_parameters = sorted(set(chosen) - {s.name for s in specs})
        if self.stages:
            from rcl_interfaces.msg import ParameterDescriptor
            self.declare_parameter('stages', list(self.stages), ParameterDescriptor(
                description='the stages around the law (construction time)', read_only=True))
        # Declared without a change hook first; the controller is built from the declared values
        # (parameter file overrides included), then later sets go through controller.set_param.
        self.ctrl_params = c.ParameterSet(self, specs, on_change=None)
        cp = dict(self.ctrl_params.values(), stages=list(self.stages))
        self.controller = self.law = control.make_controller(self.algorithm, cp, self.dt,
                                                             vehicle=p['vehicle'])
        if self.controller.vehicle is not None:     # the physical values the normalised file gave
            q = self.controller.physical()
            self.get_logger().debug(
                f'{self.algorithm} for vehicle {self.controller.vehicle.name}: ' + ', '.join(
                    f'{k}={q[k]}' for k in ('torque_limit', 'gamma_i_e', 'k_i0_e', 'pfc_D',
                                            'rate_p') if k in q))
        scenario = self.node_params.value('scenario')
        if scenario:
            from fo_control_ros.simulation.scenario import load_scenario
            self.controller = load_scenario(scenario).host_controller(self.controller)
        self.controller.reset()
        # the closed-loop core's controller step (control/loop.py), as the offline runner calls
        # it: this node's measurement and reference come over topics, its output goes to one
        from fo_control_ros.control.loop import controller_step
        self._control = controller_step(self.controller)
        self.ctrl_params.on_check = self._check_gains
        self.ctrl_params.on_change = self._set_gain
        self.node_params.on_change = self._set_node_param

        qos = c.stream_qos(self.mode)
        self.pub_u = self.create_publisher(Vector3Stamped, c.TOPIC_TORQUE, qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, c.TOPIC_DIAGNOSTICS, c.RELIABLE_QOS)
        # raw: CDR bytes decoded by nodes/cdr.py, no message objects per step; best effort in
        # lockstep (common.LOCKSTEP_READER_QOS): the plant re-publishes a step left unanswered
        rq = c.stream_reader_qos(self.mode)
        self.create_subscription(Vector3Stamped, c.TOPIC_ATTITUDE, self._on_attitude, rq,
                                 raw=True)
        self.create_subscription(c.Imu, c.TOPIC_IMU, self._on_imu, rq, raw=True)
        self.create_subscription(c.JointState, c.TOPIC_REFERENCE, self._on_reference, rq,
                                 raw=True)
        if self.mode == 'wall':
            # u_m for a reference without effort; in lockstep the reference model's message
            # always carries u_m, so /fo/setpoint would be one more delivery per step for nothing
            self.create_subscription(Vector3Stamped, c.TOPIC_SETPOINT, self._on_setpoint, qos)
            from std_msgs.msg import Bool, Header
            self.create_subscription(Header, c.TOPIC_RESET, self._on_reset, c.RELIABLE_QOS)
            self.create_subscription(Bool, c.TOPIC_ENGAGED, self._on_engaged, c.STATE_QOS)
            # 'recover': this controller starts afresh on a loop that may have drifted
            self.pub_reset = self.create_publisher(Header, c.TOPIC_RESET, c.RELIABLE_QOS)

        self.guard = c.InputGuard()
        self.contract = c.time_contract(self.node_params, self.mode, self.dt)
        self.limits = c.guard_limits(self.node_params)
        # lockstep: the loop's own layouts (what the plant and the reference model send) read with
        # one unpack each and accepted on plain floats; anything else, and every input the fast
        # checks do not accept at once, goes the general way (view, guard), which names and
        # counts a rejection: the same inputs are accepted and rejected either way
        self._fast = self.mode == 'lockstep'
        self._fast_att = cdr.vector3_stamped_reader(c.FRAME_BODY)
        self._fast_imu = cdr.imu_reader(c.FRAME_BODY)
        self._fast_ref = cdr.joint_state_reader('', c.AXES, (3, 3, 3))
        self.health = (c.LEVEL_OK, 'ok')
        self.resets = 0
        # wall: False while the MAVLink bridge says the output does not reach the vehicle
        # (/fo/engaged); without a bridge nothing says so and the node always steps
        self.engaged = True
        self.bridged = False         # a MAVLink bridge said fo/engaged: it resets the loop itself
        self._recover_ask = None     # [fo/reset 'recover', next send, wait] while unanswered
        self._answered_ns = None     # the stamp of the last request answered (its id)
        self.held = 0
        self._last_step_mono = None
        self._rejected_seen = 0
        # newest accepted input of each kind: stamp_ns -> data (lockstep keeps a few stamps)
        self.att, self.imu, self.ref = {}, {}, {}
        self.recv = {'attitude': None, 'imu': None, 'reference': None}   # monotonic receive times
        self.u_m_hold = None
        self.last_k_ns = None        # stamp of the last step computed
        self.last_u = [0.0, 0.0, 0.0]
        self._diagnostics_every = p['diagnostics_every']
        self._now_clock = self.get_clock()
        self.t0_ns = None
        self.steps = 0
        self.republished = 0
        self.failsafe = False
        self.failsafe_count = 0
        self.failsafe_reason = ''
        self.failsafe_age = 0.0
        self.step_us = 0.0
        self.last_diag = {}
        self.set_count = 0
        if self.mode == 'wall':
            # Watchdog at a quarter of the timeout: the failsafe fires at most timeout/4 late.
            self.watchdog = self.create_timer(p['input_timeout'] / 4.0, self._on_watchdog)
        self.get_logger().info(c.summary_line(self.get_name(), {**p, **cp}, limit=16))

    def run(self, executor):
        # The subscriptions are taken through one wait set (nodes/loop.py); the executor only
        # handles the watchdog timer and the parameter services.
        if self.mode == 'lockstep':
            # Answer the first step only once every known torque subscriber (the plant, a recorder)
            # is matched, so a recording holds the commands from step 0 on.
            want = self.node_params.value('wait_subscribers')
            # a named count (the suite's, with a recorder) is worth a long wait; the graph's own
            # count only a short one (a subscriber that never matches must not hold the loop)
            if not wait_matched(self, self.pub_u, c.TOPIC_TORQUE, minimum=want,
                                timeout=60.0 if want > 1 else 5.0):
                self.get_logger().warning(
                    f'{c.TOPIC_TORQUE}: {self.pub_u.get_subscription_count()} matched '
                    f'subscriber(s), wanted {want}: stepping anyway (a recording may miss the '
                    'first commands)')
        WaitSetLoop(self, executor, drain=False, sweep=True).spin_until(lambda: False)
        return 0

    # -- parameters
    def _set_node_param(self, name, value):
        if name == 'diagnostics_every':
            self._diagnostics_every = value
        if name == 'input_timeout' and self.mode == 'wall':
            # keep ticking at a quarter of it
            self.watchdog.timer_period_ns = int(value / 4.0 * 1e9)

    def _check_gains(self, changes):
        # Dry run of the controller's own cross-parameter checks (e.g. a PFC that must stay
        # minimum-phase) on a fresh instance: ValueError -> the batch is refused, nothing changed.
        type(self.law)({**self.law.params(), **changes}, self.dt)

    def _set_gain(self, name, value):
        self.controller.set_param(name, value)   # post-set: already checked by _check_gains
        self.set_count += 1

    # -- inputs
    def _now_ns(self) -> int:
        return c.now_ns(self._now_clock)

    def _fast_accept(self, name, ns) -> bool:
        # the stamp part of the guard for a fast-read input whose values are in range
        contract = self.contract
        if contract.check(name, ns, self._now_ns()) is not None:
            return False
        self.guard.accept(name)
        contract.accepted(name, ns)
        return True

    def _on_attitude(self, data):
        if self._fast:
            got = self._fast_att(data)
            if got is not None:
                ns, x, y, z = got
                lim = self.limits['angle']
                # a comparison with NaN is False; the limit is finite (its ParamSpec's range)
                if -lim <= x <= lim and -lim <= y <= lim and -lim <= z <= lim and lim < math.inf \
                        and self._fast_accept('attitude', ns):
                    self._store(self.att, ns, [x, y, z], 'attitude')
                    self._try_step_lockstep(ns)
                    return
        msg = c.view(data, cdr.read_vector3_stamped, Vector3Stamped)
        got = self.guard.attitude(msg, self.contract, self._now_ns(), self.limits)
        if got is not None:
            self._store(self.att, got[0], got[1], 'attitude')
            self._try_step(got[0], source='attitude')

    def _on_imu(self, data):
        if self._fast:
            got = self._fast_imu(data)
            if got is not None:
                ns, d = got
                qx, qy, qz, qw = d[0], d[1], d[2], d[3]
                wx, wy, wz = d[13], d[14], d[15]
                lim = self.limits['rate']
                if math.isfinite(qx + qy + qz + qw) and (
                        d[4] == -1.0 or abs(math.hypot(qw, qx, qy, qz) - 1.0)
                        <= guards.QUATERNION_NORM_TOL) \
                        and -lim <= wx <= lim and -lim <= wy <= lim and -lim <= wz <= lim \
                        and lim < math.inf and self._fast_accept('imu', ns):
                    self._store(self.imu, ns, [wx, wy, wz], 'imu')
                    self._try_step_lockstep(ns)
                    return
        msg = c.view(data, cdr.read_imu, c.Imu)
        got = self.guard.imu(msg, self.contract, self._now_ns(), self.limits)
        if got is not None:
            self._store(self.imu, got[0], got[1], 'imu')
            self._try_step(got[0], source='imu')

    def _on_reference(self, data):
        if self._fast:
            got = self._fast_ref(data)
            if got is not None:
                ns, (p0, p1, p2), (v0, v1, v2), (e0, e1, e2) = got
                la, lr = self.limits['angle'], self.limits['rate']
                if -la <= p0 <= la and -la <= p1 <= la and -la <= p2 <= la \
                        and -lr <= v0 <= lr and -lr <= v1 <= lr and -lr <= v2 <= lr \
                        and -la <= e0 <= la and -la <= e1 <= la and -la <= e2 <= la \
                        and la < math.inf and lr < math.inf \
                        and self.contract.check('reference', ns, self._now_ns()) is None:
                    accept = self.guard.accept     # position, velocity, effort: as the guard does
                    accept('reference')
                    accept('reference')
                    accept('reference')
                    self.contract.accepted('reference', ns)
                    self._store(self.ref, ns, ([p0, p1, p2, v0, v1, v2], [e0, e1, e2]),
                                'reference')
                    self._try_step_lockstep(ns)
                    return
        msg = c.view(data, cdr.read_joint_state, c.JointState)
        got = self.guard.reference(msg, self.contract, self._now_ns(), self.limits)
        if got is None:
            return
        ns, x_m, u_m = got
        self._store(self.ref, ns, (x_m, u_m), 'reference')
        if self.mode == 'lockstep':
            self._try_step(ns, source='reference')

    def _on_setpoint(self, msg):
        u = self.guard.check('setpoint', c.vector3_array(msg), 3, self.limits['angle'])
        if u is not None:
            self.u_m_hold = u

    def _on_reset(self, msg):
        # The loop restarts (the MAVLink bridge at the offboard switch): what was adapted before
        # (on the ground, in another mode) is not this loop's; references of before are dropped,
        # the reference model restarts at the same stamp. 'recovered': the reference model
        # restarted from the live attitude: start afresh on it, no reference of the old model
        # kept. Answers to this controller's 'recover' carry the request's stamp: a repeated
        # answer to a request answered already changes nothing, and 'recover_skipped' (not
        # needed: the loop had just started) only ends the request.
        if msg.frame_id == 'recover':
            return           # a request (ours)
        ns = c.stamp_to_ns(msg.stamp)
        if msg.frame_id in ('recovered', 'recover_skipped'):
            if self._answered_ns == ns:
                return       # the answer again, to a request sent again before the first came
            if self._recover_ask is not None and c.stamp_to_ns(self._recover_ask[0].stamp) == ns:
                self._recover_ask = None
                self._answered_ns = ns
            if msg.frame_id == 'recover_skipped':
                return
        self.controller.reset()
        self.t0_ns = None
        self.ref = {} if msg.frame_id == 'recovered' else {
            k: v for k, v in self.ref.items() if k >= ns}
        self.resets += 1
        self.get_logger().info(f'reset ({msg.frame_id or "requested"}): adaptive state reset, '
                               'controller time restarts at the next sample')

    def _ask_recover(self, ns):
        """Starting afresh (a new process, or after an outage) on a loop that may have drifted:
        ask the reference model to restart from the live attitude (fo/reset 'recover', stamped
        with this sample: the request's id). It answers every request, with the request's stamp:
        'recovered' (restarted), or 'recover_skipped' within recover_after of the loop's start."""
        if self.mode != 'wall' or self.bridged:
            return
        from std_msgs.msg import Header
        msg = Header(frame_id='recover')
        msg.stamp = c.ns_to_stamp(ns)
        # Sent again until answered: a request published before the reference model's reader
        # has matched this writer (a new process; discovery takes seconds under load) is lost,
        # and a reliable, volatile writer does not send it to a reader that matches later.
        self._recover_ask = [msg, 0.0, RECOVER_ASK_FIRST_S]
        self._ask_again()

    def _ask_again(self):
        ask = self._recover_ask
        if ask is None:
            return
        now = time.monotonic()
        if now >= ask[1]:
            self.pub_reset.publish(ask[0])
            ask[1] = now + ask[2]
            ask[2] = min(2.0 * ask[2], RECOVER_ASK_MAX_S)

    def _on_engaged(self, msg):
        self.bridged = True
        if bool(msg.data) != self.engaged:
            self.engaged = bool(msg.data)
            self.get_logger().info('engaged: stepping the controller' if self.engaged else
                                   'not engaged (disarmed, on the ground or out of the attitude '
                                   'mode): frozen, no adaptation, zero output')

    def _store(self, buf, ns, value, kind):
        self.recv[kind] = time.monotonic()
        buf[ns] = value
        if len(buf) > 64:  # bounded: drop the oldest stamps
            for old in sorted(buf)[:-32]:
                del buf[old]

    # -- stepping
    def _try_step(self, ns, source):
        if self.mode == 'lockstep':
            self._try_step_lockstep(ns)
        else:
            self._try_step_wall(ns, source)

    def _try_step_lockstep(self, ns):
        if self.last_k_ns is not None and ns <= self.last_k_ns:
            # A measurement for a step we answered: the plant is waiting again (lost command or
            # late-joining subscriber). Answer with the cached command; never step twice.
            if ns == self.last_k_ns and ns in self.att and ns in self.imu:
                self._publish_u(ns, self.last_u)
                self.republished += 1
            return
        # The step to do is the oldest stamp newer than the last one that has all three inputs.
        cand = sorted(s for s in self.att if (self.last_k_ns is None or s > self.last_k_ns))
        for s in cand:
            if s in self.imu and s in self.ref:
                self._step(s, self.att[s], self.imu[s], self.ref[s])
                for buf in (self.att, self.imu, self.ref):
                    for old in [x for x in buf if x < s]:
                        del buf[old]
                break

    def _try_step_wall(self, ns, source):
        if self.last_k_ns is not None and ns <= self.last_k_ns:
            return
        trigger = self.node_params.value('trigger')
        if trigger == 'pair':
            if ns not in self.att or ns not in self.imu:
                return
            y, w = self.att[ns], self.imu[ns]
        else:
            if source != 'attitude' or not self.imu:
                return
            y, w = self.att[ns], self.imu[max(self.imu)]
        if not self.ref:
            return
        if not self._fresh():
            return  # the watchdog publishes the hold command
        if not self.engaged:
            # Frozen: what the vehicle does now is not this controller's doing, so learning from
            # it would only wind the gains up; the adaptive state waits as it is.
            self.held += 1
            # fresh inputs answered: not an outage (no restart-gap reset when it engages)
            self._answer(ns, np.zeros(3))
            self._drop_upto(ns)
            if self.held % self.node_params.value('diagnostics_every') == 0:
                self._publish_diag(ns)
            return
        ref_ns = max(self.ref)
        x_m, u_m = self.ref[ref_ns]
        if self.node_params.value('align_reference'):
            lag = min(max((ns - ref_ns) * 1e-9, -0.05), 0.05)
            x_m = np.concatenate([x_m[:3] + x_m[3:] * lag, x_m[3:]])
        self._step(ns, y, w, (x_m, u_m))
        self._drop_upto(ns)

    def _drop_upto(self, ns):
        for buf in (self.att, self.imu):
            for old in [x for x in buf if x <= ns]:
                del buf[old]
        for old in [x for x in self.ref if x < max(self.ref)]:
            del self.ref[old]

    def _step(self, ns, y, w, ref):
        x_m, u_m = ref
        if u_m is None:
            u_m = self.u_m_hold if self.u_m_hold is not None else x_m[:3]
        if self.failsafe and self.mode == 'wall' and self._last_step_mono is not None and \
                time.monotonic() - self._last_step_mono > self.node_params.value('restart_gap'):
            # Back after a long outage (a restarted plant, or a reference or sensor gap): the
            # adaptive state learnt before is stale, so start again as a fresh controller on the
            # live state.
            self.controller.reset()
            self.t0_ns = None
            self.resets += 1
            self.get_logger().warning('inputs back after '
                                      f'{time.monotonic() - self._last_step_mono:.2f} s: adaptive '
                                      'state reset, controller time restarted at this sample')
            self._ask_recover(ns)
        elif self.steps == 0:
            self._ask_recover(ns)
        elif self._recover_ask is not None:
            self._ask_again()
        if self.t0_ns is None:
            self.t0_ns = ns if self.mode == 'wall' else 0
        # t_k = k dt exactly as the offline runner computes it (k from the stamp)
        t = round((ns - self.t0_ns) / self.dt_ns) * self.dt
        # lists from the fast path (lockstep), arrays from the guard
        yl = y if type(y) is list else y.tolist()
        wl = w if type(w) is list else w.tolist()
        xl = x_m if type(x_m) is list else x_m.tolist()
        ul = u_m if type(u_m) is list else u_m.tolist()
        y_rate = self.euler_rates(yl[0], yl[1], wl[0], wl[1], wl[2])
        t_start = time.perf_counter()
        u, keys, vals = self._control(t, yl, y_rate, xl, ul)
        self.last_diag = (keys, vals)
        self.step_us = (time.perf_counter() - t_start) * 1e6
        # (a sum of finite floats that overflows takes the long check, which accepts it)
        if len(u) != 3 or not (isinstance(u[0], float) and isinstance(u[1], float)
                               and isinstance(u[2], float) and math.isfinite(u[0] + u[1] + u[2])):
            u = np.asarray(u, dtype=float).reshape(-1).tolist()
            if len(u) != 3 or not all(map(math.isfinite, u)):
                # The controllers guard themselves; this is the node's last line: never NaN.
                self.guard.reject('controller_output', 'non_finite')
                u = [0.0, 0.0, 0.0]
        self.last_u = u
        self.steps += 1
        self._answer(ns, u)
        self._track = (x_m[0] - yl[0], x_m[1] - yl[1], x_m[2] - yl[2])
        if self.steps % self._diagnostics_every == 0:
            self._publish_diag(ns)

    def _answer(self, ns, u):
        # the sample at ns is answered with u: inputs are live, so a failsafe is over
        self.last_k_ns = ns
        self._last_step_mono = time.monotonic()
        if self.failsafe:
            # Throttled: on a loaded machine inputs can flap around input_timeout many times a
            # second; failsafe.count in the diagnostics keeps the exact number.
            self.get_logger().info('fresh inputs again: control resumed after failsafe '
                                   f'({self.failsafe_reason}; {self.failsafe_count} failsafe(s) '
                                   'so far)',
                                   throttle_duration_sec=LOG_THROTTLE_S)
            self.failsafe = False
        self._publish_u(ns, u)

    def _publish_u(self, ns, u):
        self.pub_u.publish(cdr.vector3_stamped(ns, c.FRAME_BODY, float(u[0]), float(u[1]),
                                               float(u[2])))

    # -- failsafe
    def _ages(self):
        now = time.monotonic()
        return {k: (math.inf if v is None else now - v) for k, v in self.recv.items()}

    def _fresh(self) -> bool:
        timeout = self.node_params.value('input_timeout')
        return all(a <= timeout for a in self._ages().values())

    def _on_watchdog(self):
        timeout = self.node_params.value('input_timeout')
        ages = self._ages()
        stale = {k: a for k, a in ages.items() if a > timeout}
        if not stale:
            return
        if self.steps == 0 and all(math.isinf(a) for a in ages.values()):
            return  # nothing received yet: not flying, nothing to fail safe from
        # the reason names what is stale now (an input may go stale during a failsafe begun by
        # another)
        self.failsafe_reason = ', '.join(
            f'{k} {"never received" if math.isinf(a) else f"stale {a * 1e3:.1f} ms"}'
            for k, a in stale.items())
        if not self.failsafe:
            self.failsafe = True
            self.failsafe_count += 1
            self.failsafe_age = max(a for a in stale.values() if not math.isinf(a)) if any(
                not math.isinf(a) for a in stale.values()) else math.inf
            self.get_logger().warning(f'failsafe: {self.failsafe_reason} (input_timeout '
                                      f'{timeout * 1e3:.1f} ms): publishing '
                                      f'{self.node_params.value("hold")} command',
                                      throttle_duration_sec=LOG_THROTTLE_S)
        hold = self.last_u if self.node_params.value('hold') == 'last' else [0.0, 0.0, 0.0]
        self._publish_u(self.get_clock().now().nanoseconds, hold)
        self._publish_diag(self.get_clock().now().nanoseconds)

    # -- diagnostics
    def _publish_diag(self, ns):
        values = {'t': (ns - (self.t0_ns or 0)) * 1e-9 if self.mode == 'lockstep'
                  else self.steps * self.dt,
                  'steps': self.steps, 'step_time_us': self.step_us,
                  'failsafe.active': float(self.failsafe), 'failsafe.count': self.failsafe_count,
                  'failsafe.age_ms': self.failsafe_age * 1e3 if math.isfinite(self.failsafe_age)
                  else -1.0,
                  'republished': self.republished, 'param_sets': self.set_count,
                  'resets': self.resets, 'engaged': float(self.engaged), 'held': self.held}
        for i, ax in enumerate(c.AXES):
            values[f'u.{ax}'] = float(self.last_u[i])
            if hasattr(self, '_track'):
                values[f'track_error.{ax}'] = float(self._track[i])
        values.update(self.guard.diagnostics())
        diag = self.last_diag
        if isinstance(diag, tuple):          # (keys, values) of the list path
            diag = dict(zip(*diag))
        values.update(c.flatten_diagnostics(diag))
        P = self.node_params.value
        health = guards.assess_controller(values, getattr(self, '_track', None),
                                          P('track_error_warn'),
                                          P('track_error_error'), P('gain_limit'))
        new_rejections = self.guard.total_rejected - self._rejected_seen
        self._rejected_seen = self.guard.total_rejected
        if self.failsafe:
            level, message = c.LEVEL_ERROR, f'failsafe: {self.failsafe_reason}'
        elif health[0] == c.LEVEL_ERROR:
            level, message = health
        elif new_rejections:
            level, message = c.LEVEL_WARN, (f'{new_rejections} inputs rejected since the last '
                                            f'report (last: {self.guard.last_reason})')
        else:
            level, message = health
        if level != self.health[0]:
            # (rclpy wants one severity per call site)
            text = f'diagnostics {("OK", "WARN", "ERROR")[level]}: {message}'
            if level == c.LEVEL_ERROR:
                self.get_logger().error(text, throttle_duration_sec=2.0)
            elif level == c.LEVEL_WARN:
                self.get_logger().warning(text, throttle_duration_sec=2.0)
            else:
                self.get_logger().info(text, throttle_duration_sec=2.0)
        self.health = (level, message)
        # as CDR bytes (some 70 values every diagnostics_every steps)
        self.pub_diag.publish(c.diagnostics_cdr(ns, status_name(self.get_fully_qualified_name(),
                                                            self.algorithm),
                                                values, level, message))


def main(args=None):
    import sys
    sys.exit(c.run_node(ControllerNode, args))


if __name__ == '__main__':
    main()
