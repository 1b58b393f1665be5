"""reference_model node: hosts models.reference.ReferenceModel, publishes /fo/reference.

/fo/reference (sensor_msgs/JointState) carries, for ONE step k and stamped t_k: position =
y_m(t_k), velocity = y_m_dot(t_k) (x_m channel-interleaved) and effort = u_m(t_k), the model input
of that step. The controller therefore gets x_m and u_m of the same step from one message, as the
offline runner uses them (u_m = setpoint(t_k), x_m = reference.x_m, then reference.step(u_m)).

Input: `scenario` set -> u_m(t) = scenario.setpoint(t) and /fo/setpoint is published too (stamped
t_k); `scenario` empty -> u_m = the latest /fo/setpoint received (held).

mode=wall: a timer at `rate` publishes x_m, u_m then steps the model (catching up late ticks, so
  model time follows the wall clock); with wait_for_attitude it starts at the first /fo/attitude,
  so the reference and the plant begin together as in the offline run.
mode=lockstep: driven by the plant's steps. With a scenario (an open-loop reference) it follows
/clock, which the plant publishes every few steps (clock_every): on each /clock t_k it makes
sure the references of steps k..k+lead have been published, lead at least twice the steps
between two /clock messages seen.
So it runs ahead of the plant, off the critical path of the plant -> controller -> plant
handshake, and wakes once per /clock, not once per step. Without a scenario (u_m = the latest
/fo/setpoint, not known ahead) it follows every /fo/attitude stamp with no lead. A step that does
not advance (the same stamp again) means the plant is re-publishing a step nobody answered (it
sends /clock with it): then the cached window k..k+lead is published again, so a controller that
joined late still gets step k.
"""
import collections
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from geometry_msgs.msg import Vector3Stamped
from diagnostic_msgs.msg import DiagnosticArray

from fo_control_ros import guards
from fo_control_ros.control.base import ParamSpec
from fo_control_ros.nodes import cdr, common as c
from fo_control_ros.nodes.loop import WaitSetLoop

PARAMS = (
    ParamSpec('scenario', 'thesis_tracking',
              "scenario whose setpoint(t) drives the model; '' = follow /fo/setpoint",
              runtime=False),
    ParamSpec('mode', 'wall', 'timing: wall (timer at rate) or lockstep (follows the plant steps)',
              choices=c.MODES, runtime=False),
    ParamSpec('rate', 1000.0, 'step rate in Hz (model dt = 1/rate)', 100.0, 2000.0, runtime=False),
    ParamSpec('alpha', 1.0,
              "reference-model order (1 = integer G_m; <1 fractional, used when scenario is '')",
              0.05, 1.0, runtime=False),
    ParamSpec('wait_for_attitude', True,
              'wall: start the model (t = 0) at the first /fo/attitude, i.e. when the '
              'plant or vehicle starts, instead of at node start', runtime=False),
    ParamSpec('wait_subscribers', 1,
              'follow the plant only once /fo/reference has this many subscribers (the '
              'controller, a recorder): the references from step 0 on reach them all', 0, 100,
              runtime=False),
    ParamSpec('lead', 20,
              'lockstep: steps the reference may run ahead of the plant (scenario mode; at least '
              'twice the steps between two /clock messages seen, the plant\'s clock_every)',
              0, 1000),
    ParamSpec('realign', True,
              'wall: follow the plant\'s start time (start_ns in the plant\'s /diagnostics '
              'status): when the plant restarts, or this node joins a running plant, the model '
              'restarts at the plant\'s t = 0', runtime=False),
    ParamSpec('recover_after', 1.0,
              'wall: a reference model joining a plant that has run longer than this (s), or '
              'told by a controller that reset after an outage (fo/reset, frame_id recover), '
              'restarts its state from the live attitude and rates on the plant\'s time, not '
              'from the scenario\'s t = 0 state: the loop resumes without a jump in the error',
              0.0, 3600.0, runtime=False),
    ParamSpec('limit_angle', 50.0,
              'declared range |setpoint| (rad); beyond it rejected as out_of_range', 0.1, 1e4),
)
TOPIC_PLANT_DIAGNOSTICS = c.TOPIC_DIAGNOSTICS   # the plant's status: 'attitude_plant'
WAIT_PLANT_S = 2.0   # wall: how long a starting model waits for the plant's start time


class ReferenceModelNode(Node):
    def __init__(self):
        super().__init__('reference_model')
        self.params = c.ParameterSet(self, PARAMS)
        p = self.params.values()
        self.mode = p['mode']
        self.dt = 1.0 / p['rate']
        self.scenario = None
        if p['scenario']:
            from fo_control_ros.simulation.scenario import load_scenario
            self.scenario = load_scenario(p['scenario'])
            if abs(self.scenario.dt - self.dt) > 1e-12:
                from fo_control_ros.nodes.attitude_plant import _replace_dt
                self.scenario = (self.scenario.with_dt(self.dt) if hasattr(self.scenario,
                                                                           'with_dt')
                                 else _replace_dt(self.scenario, self.dt))
        self.model = self._build_model()
        # the scenario's setpoint(t) is np.array([axis(t) for each axis]): the axes directly
        self._setpoints = None
        if self.scenario is not None:
            from fo_control_ros.simulation.scenario import Scenario
            if type(self.scenario).setpoint is Scenario.setpoint \
                    and 'setpoint' not in vars(self.scenario):
                self._setpoints = tuple(self.scenario.setpoints)
        qos = c.stream_qos(self.mode)
        self.pub_ref = self.create_publisher(c.JointState, c.TOPIC_REFERENCE, qos)
        self.pub_sp = self.create_publisher(Vector3Stamped, c.TOPIC_SETPOINT, qos) \
            if self.scenario else None
        if self.scenario is None:
            self.create_subscription(Vector3Stamped, c.TOPIC_SETPOINT, self._on_setpoint, qos)
        self.guard = c.InputGuard()
        self.plant_start_ns = None
        self.realigned = 0
        if self.mode == 'wall' and p['realign']:
            self.create_subscription(DiagnosticArray, TOPIC_PLANT_DIAGNOSTICS,
                                     self._on_plant_diagnostics,
                                     c.RELIABLE_QOS)
        self.u_hold = np.zeros(3)
        self._attitude = None          # wall: the newest fo/attitude (CDR bytes), for recoveries
        self.recovered = 0
        self._answer = None            # wall: the last answer to a 'recover' request
        if self.mode == 'wall':
            from std_msgs.msg import Header
            self.create_subscription(Header, c.TOPIC_RESET, self._on_reset, c.RELIABLE_QOS)
            self.pub_reset = self.create_publisher(Header, c.TOPIC_RESET, c.RELIABLE_QOS)
            # kept as bytes (no decoding per message): read only when the model restarts from it
            self.create_subscription(Vector3Stamped, c.TOPIC_ATTITUDE, self._keep_attitude,
                                     c.SENSOR_QOS, raw=True)
            self._imu = None
            self.create_subscription(c.Imu, c.TOPIC_IMU, self._keep_imu, c.SENSOR_QOS, raw=True)
        self.j = 0                                    # step of self.model.x_m
        # lockstep: (k, ref msg, setpoint msg) published
        self.window = collections.deque()
        self.last_clock_k = -1
        self.clock_spacing = 0                        # steps between the last two /clock seen
        self.qos = qos
        self.start = None
        self.waiting = self.mode == 'wall' and p['wait_for_attitude']
        # wall: _on_timer runs every dt from run()'s loop (an rclpy timer at 1 kHz would cost an
        # executor turn per tick)
        # Subscribe to the plant only once the controller listens to us (discovery of each topic
        # pair takes its own time): a plant waiting for its subscribers then starts a connected
        # loop. A steady-clock timer: in lockstep (use_sim_time) no /clock comes before the plant
        # starts.
        self._follow_timer = self.create_timer(0.05, self._follow_when_ready,
                                               clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(c.summary_line(self.get_name(), p) + f' dt={self.dt:g}s')

    def run(self, executor):
        loop = WaitSetLoop(self, executor, drain=False)
        if self.mode == 'wall':
            loop.every(self.dt, self._on_timer)
        loop.spin_until(lambda: False)
        return 0

    def _build_model(self):
        if self.scenario is not None:
            return self.scenario.build_reference()
        from fo_control_ros.models.reference import ReferenceModel
        model = ReferenceModel(dt=self.dt, alpha=self.params.value('alpha'))
        model.reset()
        return model

    def _on_plant_diagnostics(self, msg):
        start = c.diagnostics_dict(msg, 'attitude_plant', self.get_namespace()).get('start_ns')
        if start is None:
            return
        start = int(start)
        if self.start is None:
            self.plant_start_ns = start      # the model starts on it (_on_timer)
            return
        known = self.plant_start_ns
        self.plant_start_ns = start
        if known is None:
            if abs(start - self.start_ns) < 100_000_000:
                return               # started with the plant: aligned already
        elif abs(start - known) < 1_000_000:
            return
        now_ns = self.get_clock().now().nanoseconds
        if known is None and (now_ns - start) * 1e-9 > self.params.value('recover_after'):
            # Joined a plant that has been flying (this node restarted): its reference of now
            # would be the scenario's, however far the vehicle drifted meanwhile.
            self.plant_start_ns = start
            self._restart_from_state(start, f'plant running since {(now_ns - start) * 1e-9:.2f} s')
            return
        # The plant (re)started at `start`: restart the model at its t = 0, caught up to now.
        self.model = self._build_model()
        self.j = 0
        self.start_ns = start
        self.start = time.monotonic() - (now_ns - start) * 1e-9
        self.realigned += 1
        self.get_logger().warning(f'plant {"restarted" if known is not None else "running"} since '
                                  f'{(now_ns - start) * 1e-9:.2f} s: reference restarted at its t '
                                  '= 0')

    def _keep_attitude(self, data):
        self._attitude = data

    def _keep_imu(self, data):
        self._imu = data

    def _live_rates(self, y) -> list:
        """The vehicle's Euler-angle rates from the newest imu (zeros without one)."""
        if self._imu is None:
            return [0.0, 0.0, 0.0]
        from fo_control_ros.models import kinematics
        w = c.imu_arrays(c.view(self._imu, cdr.read_imu, c.Imu))[1].tolist()
        rates = list(kinematics.euler_rates_floats(y[0], y[1], w[0], w[1], w[2]))
        return rates if all(np.isfinite(rates)) and max(map(abs, rates)) < \
            guards.LIMITS['rate'] else [0.0, 0.0, 0.0]

    def _restart_from_state(self, start_ns: int, why: str, answer_ns=None) -> bool:
        """The model from the live attitude and its rates, at the current step of the time base
        start_ns (the plant's t, so the scenario's setpoints go on where they are); then the
        reference of now goes out at once and fo/reset 'recovered' says so (stamped answer_ns, the
        request's stamp, or now). False without an attitude yet."""
        if self._attitude is None:
            self.get_logger().warning(f'{why}: no attitude yet, reference restarted at its t = 0')
            return False
        msg = c.view(self._attitude, cdr.read_vector3_stamped, Vector3Stamped)
        y = c.vector3_array(msg).tolist()
        if not all(np.isfinite(y)):
            return False
        rates = self._live_rates(y)
        now_ns = self.get_clock().now().nanoseconds
        self.model = self._build_model()
        self.model.reset(x0=y + rates)
        self.start_ns = start_ns
        self.start = time.monotonic() - (now_ns - start_ns) * 1e-9
        self.j = max(0, int((now_ns - start_ns) / (self.dt * 1e9)))
        self.waiting = False
        self.recovered += 1
        ref, sp = self._make(self.start_ns + c.step_time_ns(self.j, self.dt))
        self._publish(ref, sp)
        from std_msgs.msg import Header
        ack = Header(frame_id='recovered')
        ack.stamp = c.ns_to_stamp(now_ns if answer_ns is None else answer_ns)
        self.pub_reset.publish(ack)
        self._answer = ack
        angles = ', '.join(f'{v:.3f}' for v in y)
        self.get_logger().warning(f'{why}: reference restarted from the live attitude ({angles} '
                                  f'rad) and its rates at t = {self.j * self.dt:.3f} s')
        return True

    def _on_reset(self, msg):
        if msg.frame_id in ('recovered', 'recover_skipped'):
            return   # our own answer
        if msg.frame_id == 'recover':
            # A controller reset after an outage: the vehicle drifted meanwhile. Not at the start
            # of the loop (within recover_after of it): that is the scenario's initial state.
            # Every request is answered with its stamp (its id); the same request again (sent
            # before our answer reached the controller) gets the same answer, no second restart.
            at = c.stamp_to_ns(msg.stamp)
            if self._answer is not None and c.stamp_to_ns(self._answer.stamp) == at:
                self.pub_reset.publish(self._answer)
                return
            if self.start is not None and \
                    (at - self.start_ns) * 1e-9 > self.params.value('recover_after'):
                self._restart_from_state(self.start_ns, 'controller reset after an outage', at)
            elif self.start is not None:
                from std_msgs.msg import Header
                skip = Header(frame_id='recover_skipped')
                skip.stamp = msg.stamp
                self.pub_reset.publish(skip)
                self._answer = skip
            return   # no answer before the model runs: the controller asks again
        # The loop restarts at the stamp (the MAVLink bridge at the offboard switch): the model
        # starts again from its initial state at t = 0 there, caught up to now.
        start = c.stamp_to_ns(msg.stamp)
        now_ns = self.get_clock().now().nanoseconds
        self.model = self._build_model()
        self.j = 0
        self.start_ns = start
        self.start = time.monotonic() - max(0, now_ns - start) * 1e-9
        self.waiting = False
        self.realigned += 1
        self.get_logger().info(
            f'reset ({msg.frame_id or "requested"}): reference restarted at its t = 0')

    def _on_setpoint(self, msg):
        u = self.guard.check('setpoint', c.vector3_array(msg), 3, self.params.value('limit_angle'))
        if u is not None:
            self.u_hold = u

    def _u_m(self, k: int) -> list:
        """u_m(t_k) as 3 floats, as the offline runner forms it (simulation/runner.py)."""
        if self.scenario is not None:
            t = k * self.dt
            if self._setpoints is not None:
                sp0, sp1, sp2 = self._setpoints
                return [float(sp0(t)), float(sp1(t)), float(sp2(t))]
            return np.asarray(self.scenario.setpoint(t), dtype=float).reshape(3).tolist()
        return self.u_hold.tolist()

    def _make(self, stamp_ns: int):
        """Messages for the current step j, then advance the model one step (the runner's list
        path: the same floats as x_m and step() without arrays)."""
        u_m = self._u_m(self.j)
        x = self.model._x
        # serialised here (nodes/cdr.py); the layout of c.reference_msg
        ref = cdr.joint_state(stamp_ns, '', c.AXES, x[0:3], x[3:6], u_m)
        sp = (cdr.vector3_stamped(stamp_ns, c.FRAME_BODY, u_m[0], u_m[1], u_m[2])
              if self.pub_sp is not None else None)
        self.model.advance(u_m)
        self.j += 1
        return ref, sp

    def _publish(self, ref, sp):
        if sp is not None:
            self.pub_sp.publish(sp)
        self.pub_ref.publish(ref)

    def _follow_when_ready(self):
        if self.pub_ref.get_subscription_count() < self.params.value('wait_subscribers'):
            return
        self._follow_timer.cancel()
        if self.mode == 'lockstep' and self.scenario is not None:
            from rosgraph_msgs.msg import Clock as ClockMsg
            # The first window goes out at the plant's first /clock, not now: by then every
            # reader of the run (a recorder's /fo/setpoint too) is matched, as the plant waits for
            # them. Should that /clock come before this subscription is matched, the plant sends
            # it again with the unanswered step.
            self.create_subscription(ClockMsg, c.TOPIC_CLOCK, self._on_clock, c.CLOCK_QOS,
                                     raw=True)
        elif self.mode == 'lockstep':
            self.create_subscription(Vector3Stamped, c.TOPIC_ATTITUDE, self._on_attitude,
                                     c.stream_reader_qos(self.mode), raw=True)
        elif self.waiting:
            self.create_subscription(Vector3Stamped, c.TOPIC_ATTITUDE,
                                     self._on_first_attitude, self.qos)

    def _on_first_attitude(self, msg):
        self.waiting = False

    def _on_timer(self):
        if self.waiting:
            return
        # Keep model time = elapsed time: a late or skipped timer tick (loaded machine) is caught
        # up with extra steps instead of slowing the reference down against the plant.
        now = time.monotonic()
        if self.start is None and not self._start_on_plant(now):
            return
        due = int((now - self.start) / self.dt) + 1   # steps that should have been made by now
        ref = sp = None
        while self.j < due:
            # stamped with the clock time x_m(t_j) stands for, so a controller can align it
            ref, sp = self._make(self.start_ns + c.step_time_ns(self.j, self.dt))
        if ref is not None:
            self._publish(ref, sp)

    def _start_on_plant(self, now: float) -> bool:
        """Start the model (wall); False to wait a little longer. With realign, on the plant's
        time: a plant that started just now gives t = 0 (the scenario's initial state), one that
        has been flying longer than recover_after the live attitude (this node restarted). Without
        a plant status within WAIT_PLANT_S (e.g. a MAVLink vehicle), on this node's own time."""
        now_ns = self.get_clock().now().nanoseconds
        if self.mode == 'wall' and self.params.value('realign'):
            if self.plant_start_ns is None:
                self._ready_at = getattr(self, '_ready_at', None) or now
                if now - self._ready_at < WAIT_PLANT_S:
                    return False
            else:
                start = self.plant_start_ns
                if (now_ns - start) * 1e-9 > self.params.value('recover_after') and \
                        self._restart_from_state(start, f'plant running since '
                                                        f'{(now_ns - start) * 1e-9:.2f} s'):
                    return True
                if now_ns >= start:
                    self.start_ns = start
                    self.start = now - (now_ns - start) * 1e-9
                    return True
        self.start = now
        self.start_ns = now_ns
        return True

    def _on_attitude(self, data):
        msg = c.view(data, cdr.read_vector3_stamped, Vector3Stamped)
        self._advance_to(int(round(c.stamp_to_ns(msg.header.stamp) / (self.dt * 1e9))))

    def _on_clock(self, data):
        try:
            sec, nanosec = cdr.read_clock(data)
        except cdr.CdrError:
            from rclpy.serialization import deserialize_message
            from rosgraph_msgs.msg import Clock as ClockMsg
            clock = deserialize_message(data, ClockMsg).clock
            sec, nanosec = clock.sec, clock.nanosec
        k = int(round((sec * 1_000_000_000 + nanosec) / (self.dt * 1e9)))
        if k > self.last_clock_k >= 0:
            self.clock_spacing = k - self.last_clock_k
        self._advance_to(k)

    def _advance_to(self, k: int):
        """The plant is at step k: references of k..k+lead published (again, if k repeats)."""
        lead = (max(self.params.value('lead'), 2 * self.clock_spacing)
                if self.scenario is not None else 0)
        repeat = k <= self.last_clock_k
        self.last_clock_k = max(k, self.last_clock_k)
        while self.window and self.window[0][0] < k:
            self.window.popleft()
        if repeat:
            for _, ref, sp in self.window:
                self._publish(ref, sp)
        # the plant moved on further than we published (a lost message): catch up
        while self.j < k:
            self._make(c.step_time_ns(self.j, self.dt))
        while self.j <= k + lead:
            kk = self.j
            ref, sp = self._make(c.step_time_ns(kk, self.dt))
            self.window.append((kk, ref, sp))
            self._publish(ref, sp)


def main(args=None):
    import sys
    sys.exit(c.run_node(ReferenceModelNode, args))


if __name__ == '__main__':
    main()
