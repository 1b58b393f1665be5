"""attitude_plant node: hosts models.plant.AttitudePlant (built from a scenario) on ROS topics.

Publishes /fo/attitude and /fo/imu (and /clock in lockstep), subscribes /fo/torque_cmd.

mode=wall: a fixed-rate loop (rate Hz); each period it publishes the measurement stamped with the
  node clock, processes incoming commands until the period ends, then steps the model with the
  latest command (zero-order hold). Deadline misses (a measurement published more than one period
  after its release time, i.e. after the next step should have started) are counted and published
  on /diagnostics (status 'attitude_plant').
mode=lockstep: step k publishes attitude and imu stamped t_k = k dt (and /clock = t_k every
  clock_every steps, before them), and waits for a torque stamped t_k; only then the model
  advances. While waiting it re-publishes the step (same messages) every republish_period, so
  start-up discovery and lost messages never deadlock the loop.
"""
import math
import time

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from geometry_msgs.msg import Vector3Stamped
from diagnostic_msgs.msg import DiagnosticArray

from fo_control_ros import guards
from fo_control_ros.control.base import ParamSpec
from fo_control_ros.nodes import cdr, common as c
from fo_control_ros.nodes.loop import WaitSetLoop, wait_acked

PARAMS = (
    ParamSpec('scenario', 'thesis_tracking',
              'scenario name or YAML path (vehicle, initial state, plant options)',
              runtime=False),
    ParamSpec('mode', 'wall',
              'timing: wall (fixed-rate loop) or lockstep (sim time, waits for each command)',
              choices=c.MODES, runtime=False),
    ParamSpec('rate', 1000.0, 'step rate in Hz (model dt = 1/rate)', 100.0, 2000.0, runtime=False),
    ParamSpec('duration', 0.0,
              'stop after this much simulated time (s); 0 runs until shut down', 0.0, 1e6,
              runtime=False),
    ParamSpec('republish_period', 0.25,
              'lockstep: re-publish the current step after this wall time (s) without an '
              'answer (doubling up to 8x while unanswered; a bag then holds the step twice)',
              0.001, 10.0),
    ParamSpec('wait_subscribers', 0,
              'start stepping only once /fo/attitude has this many subscribers (e.g. '
              'controller, recorder; in wall-clock mode the reference model too) and '
              '/fo/torque_cmd a publisher: the run and its recording start together at t = 0',
              0, 100, runtime=False),
    ParamSpec('clock_every', 10,
              'lockstep: publish /clock every N steps (sim-time granularity N dt; every step '
              'costs each use_sim_time node a callback per step)', 1, 1000),
    ParamSpec('diagnostics_period', 1.0,
              'wall time between the plant\'s /diagnostics messages (s)', 0.01, 60.0),
    ParamSpec('command_timeout', 0.1, 'wall: no accepted torque command for this long (s) -> the '
              'command_timeout_action until commands come again (logged)', 0.001, 60.0),
    ParamSpec('command_timeout_action', 'zero',
              'wall: on command timeout apply zero torque or hold the '
              'last command', choices=('zero', 'hold')),
) + c.guard_specs()
TOPIC_PLANT_DIAGNOSTICS = c.TOPIC_DIAGNOSTICS   # statuses named 'attitude_plant'


def build_plant(scenario_name: str, dt: float):
    """(scenario, plant) with the plant at step dt (the scenario's own dt unless the rate
    differs)."""
    from fo_control_ros.simulation.scenario import load_scenario
    scenario = load_scenario(scenario_name)
    if abs(scenario.dt - dt) > 1e-12:
        scenario = scenario.with_dt(dt) if hasattr(scenario, 'with_dt') else _replace_dt(scenario,
                                                                                         dt)
    return scenario, scenario.build_plant()


def _replace_dt(scenario, dt):
    import dataclasses
    return dataclasses.replace(scenario, dt=dt)


class AttitudePlantNode(Node):
    def __init__(self):
        super().__init__('attitude_plant')
        self.params = c.ParameterSet(self, PARAMS)
        p = self.params.values()
        self.mode = p['mode']
        self.dt = 1.0 / p['rate']
        self.dt_ns = int(round(self.dt * 1e9))
        self.scenario, self.plant = build_plant(p['scenario'], self.dt)
        self.clock_every = p['clock_every']
        self.n_steps = int(round(p['duration'] / self.dt)) if p['duration'] > 0 else None
        qos = c.stream_qos(self.mode)
        self.pub_att = self.create_publisher(Vector3Stamped, c.TOPIC_ATTITUDE, qos)
        self.pub_imu = self.create_publisher(c.Imu, c.TOPIC_IMU, qos)
        self.pub_clock = self.create_publisher(Clock, c.TOPIC_CLOCK, c.CLOCK_QOS) \
            if self.mode == 'lockstep' else None
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_PLANT_DIAGNOSTICS,
                                              c.RELIABLE_QOS)
        # best effort in lockstep (common.LOCKSTEP_READER_QOS): a lost command is re-asked for
        self.torque_sub = self.create_subscription(Vector3Stamped, c.TOPIC_TORQUE, self._on_torque,
                                                   c.stream_reader_qos(self.mode), raw=True)
        self.guard = c.InputGuard()
        self._now_clock = self.get_clock()
        self.contract = c.time_contract(self.params, self.mode, self.dt)
        self.limits = c.guard_limits(self.params)
        # lockstep: the controller's commands (this layout) read with one unpack and accepted on
        # plain floats; anything else, and whatever these checks do not accept at once, goes the
        # general way (view, guard), which names and counts a rejection
        self._fast_torque = cdr.vector3_stamped_reader(c.FRAME_BODY) \
            if self.mode == 'lockstep' else None
        self.watch = guards.CommandTimeout(p['command_timeout'], p['command_timeout_action'])
        self.fault = None            # why the plant stopped (diverged), else None
        self.start_ns = self.get_clock().now().nanoseconds
        self.k = 0
        self.u = np.zeros(3)
        self.u_for_k = None          # lockstep: the command for the current step, once it arrived
        self.stale_commands = 0      # lockstep: commands for other steps (duplicates, late)
        self.republished = 0
        self.misses = 0
        self.lateness = []           # wall: completion time - release time (s), recent window
        self.cmd_count = 0
        self._sent = {}              # wall: stamp -> perf_counter when the measurement went out
        self.round_trips = []        # wall: measurement out -> its command back (s), recent window
        self.conflict = ''           # 'a, b': more than one publisher of the torque topic
        self.conflicts = 0           # times that began
        self.refused_steps = 0       # lockstep: commands not applied while there were several
        self.get_logger().info(c.summary_line(self.get_name(), p) + f' dt={self.dt:g}s')

    # -- one source per command stream
    def _check_sources(self) -> bool:
        """True while the torque topic has one publisher (or none). A second one (any node of the
        graph may publish there) makes the commands a mix of two controllers: ERROR naming both,
        logged once per episode. The matched count is cheap; names only when it is not 1. A
        publisher is matched before any of its messages can arrive, so no command of a second
        source is taken without this seeing it."""
        if self.torque_sub.get_publisher_count() <= 1:
            if self.conflict:
                self.get_logger().info(f'one publisher of {self.torque_sub.topic_name} again '
                                       f'(was: {self.conflict}): commands applied again')
                self.conflict = ''
            return True
        # a node's name reaches the graph a little after its endpoints ('_NODE_NAME_UNKNOWN_')
        # (a list: a restarted node's dead writer has the same name as the live one)
        names = sorted('(not named yet)' if 'UNKNOWN' in i.node_name else
                       f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in
                       self.get_publishers_info_by_topic(self.torque_sub.topic_name)) or ['?']
        conflict = ', '.join(names)
        if conflict != self.conflict:
            self.conflicts += 0 if self.conflict else 1     # one episode, its names completed
            self.conflict = conflict
            self.get_logger().error(
                f'{self.torque_sub.get_publisher_count()} publishers of '
                f'{self.torque_sub.topic_name}: {conflict}; '
                + ('steps refused until one is left' if self.mode == 'lockstep' else
                   'their commands are mixed'))
            self._diagnostics()
        return False

    # -- messages
    def _stamp_ns(self) -> int:
        if self.mode == 'lockstep':
            return c.step_time_ns(self.k, self.dt)
        # wall: the clock time the sample stands for (its release), not when it got out
        return self.start_ns + self.k * self.dt_ns

    def _publish_measurement(self):
        # plain floats (the values of measure()): no arrays on the loop's path
        angles, rates, quaternion, accel = self.plant.measure_floats()
        fault = guards.plant_fault(angles, rates, self.limits)
        if fault is not None:
            # Stop rather than integrate on to NaN: nothing diverged is ever published.
            self.fault = f'plant diverged at t={self.k * self.dt:.3f} s: {fault}'
            self.get_logger().error(self.fault + '; stopping')
            return False
        ns = self._stamp_ns()
        # serialised here (nodes/cdr.py): no message objects on the loop's path
        self._msgs = (cdr.vector3_stamped(ns, c.FRAME_BODY, angles[0], angles[1], angles[2]),
                      cdr.imu(ns, c.FRAME_BODY, quaternion, rates, accel),
                      ns)
        if self.mode == 'wall':
            # for the step round trip to the command answering it (noted before sending: the answer
            # may come back on the executor thread before _send returns)
            self._sent[ns] = time.perf_counter()
            if len(self._sent) > 200:
                for old in sorted(self._sent)[:100]:
                    self._sent.pop(old, None)
        self._send()
        return True

    def _send(self, clock_too=False):
        if self.pub_clock is not None and (clock_too or self.k % self.clock_every == 0):
            self.pub_clock.publish(cdr.clock(self._msgs[2]))
        self.pub_att.publish(self._msgs[0])
        self.pub_imu.publish(self._msgs[1])

    def _on_torque(self, data):
        got = self._fast_torque(data) if self._fast_torque is not None else None
        if got is not None:
            ns, x, y, z = got
            lim = self.limits['torque']
            # a comparison with NaN is False; the limit is finite (its ParamSpec's range)
            if -lim <= x <= lim and -lim <= y <= lim and -lim <= z <= lim and lim < math.inf \
                    and self.contract.check('torque_cmd', ns, c.now_ns(self._now_clock)) is None:
                self.guard.accept('torque_cmd')
                self.contract.accepted('torque_cmd', ns)
                self.cmd_count += 1
                if ns == self.k * self.dt_ns:      # common.step_time_ns(self.k, self.dt)
                    self.u_for_k = np.array((x, y, z))
                else:
                    self.stale_commands += 1
                return
        msg = c.view(data, cdr.read_vector3_stamped, Vector3Stamped)
        got = self.guard.torque(msg, self.contract, c.now_ns(self._now_clock), self.limits)
        if got is None:
            return  # rejected and counted; keep the last good command
        ns, u = got
        self.cmd_count += 1
        if self.mode == 'lockstep':
            if ns == c.step_time_ns(self.k, self.dt):
                self.u_for_k = u
            else:
                self.stale_commands += 1
        else:
            self.u = u
            self.watch.command(u, time.monotonic())
            sent = self._sent.pop(c.stamp_to_ns(msg.header.stamp), None)
            if sent is not None:
                self.round_trips.append(time.perf_counter() - sent)
                if len(self.round_trips) > 20000:
                    del self.round_trips[:10000]

    def _diagnostics(self):
        values = {'steps': self.k, 't': self.k * self.dt, 'commands': self.cmd_count,
                  'deadline_misses': self.misses, 'republished': self.republished,
                  'stale_commands': self.stale_commands, 'start_ns': self.start_ns,
                  'command_timeout.active': float(self.watch.timed_out),
                  'command_timeout.count': self.watch.count,
                  'diverged': float(self.fault is not None)}
        if self.lateness:
            lat = np.asarray(self.lateness)
            values.update({'lateness_p50_us': float(np.percentile(lat, 50) * 1e6),
                           'lateness_p99_us': float(np.percentile(lat, 99) * 1e6),
                           'miss_rate': self.misses / max(self.k, 1)})
        if self.round_trips:
            rtt = np.asarray(self.round_trips)
            values.update({'round_trip_p50_us': float(np.percentile(rtt, 50) * 1e6),
                           'round_trip_p99_us': float(np.percentile(rtt, 99) * 1e6),
                           'round_trips': len(rtt)})
        values.update(self.guard.diagnostics())
        new = self.guard.total_rejected - getattr(self, '_rejected_seen', 0)
        self._rejected_seen = self.guard.total_rejected
        values['torque_sources'] = self.torque_sub.get_publisher_count()
        values['torque_sources.conflicts'] = self.conflicts
        values['torque_sources.refused_steps'] = self.refused_steps
        if self.fault is not None:
            level, message = c.LEVEL_ERROR, self.fault
        elif self.conflict:
            level, message = c.LEVEL_ERROR, (
                f'{values["torque_sources"]} publishers of {self.torque_sub.topic_name}: '
                f'{self.conflict}' + ('; step refused' if self.mode == 'lockstep' else
                                      '; commands mixed'))
        elif self.watch.timed_out:
            level, message = c.LEVEL_ERROR, (
                f'no torque command for > {self.watch.timeout:g} s: applying '
                f'{"zero torque" if self.watch.action == "zero" else "the last command"}')
        elif new:
            level, message = c.LEVEL_WARN, \
                f'{new} commands rejected (last: {self.guard.last_reason})'
        else:
            level, message = c.LEVEL_OK, 'ok'
        # in lockstep on the loop's clock (sim time, as the controller's), else wall time
        stamp = self._stamp_ns() if self.mode == 'lockstep' else self.get_clock().now().nanoseconds
        self.pub_diag.publish(c.diagnostics_cdr(stamp, self.get_fully_qualified_name(), values,
                                                level, message))

    def _done(self) -> bool:
        return self.n_steps is not None and self.k >= self.n_steps

    # -- loops
    def run(self, executor):
        if self.mode == 'lockstep':
            self._run_lockstep(executor)
        else:
            self._run_wall(executor)
        self._diagnostics()
        if c.ok():
            # Stay until a lagging recorder has the last steps (it gets them from our DDS writers).
            wait_acked((self.pub_att, self.pub_imu, self.pub_clock, self.pub_diag))
        lat = ''
        if self.lateness:
            q = np.percentile(np.asarray(self.lateness) * 1e6, [50, 99, 100])
            lat = f' (lateness p50 {q[0]:.0f} us, p99 {q[1]:.0f} us, max {q[2]:.0f} us)'
        self.get_logger().info(f'finished after {self.k} steps (t={self.k * self.dt:.3f} s), '
                               f'{self.misses} deadline misses{lat}, {self.guard.total_rejected} '
                               'commands rejected')
        return 0 if self.fault is None else 3

    def _wait_subscribers(self, executor):
        want = self.params.value('wait_subscribers')
        if want:
            while c.ok() and (self.pub_att.get_subscription_count() < want
                              or self.torque_sub.get_publisher_count() < 1):
                executor.spin_once(timeout_sec=0.05)
            # their other subscriptions are discovered about together
            settle = time.monotonic() + 0.5
            while c.ok() and time.monotonic() < settle:
                executor.spin_once(timeout_sec=0.05)

    def _run_lockstep(self, executor):
        period = self.params.value('republish_period')
        diag_period = self.params.value('diagnostics_period')
        next_diag = time.monotonic() + diag_period
        self._wait_subscribers(executor)
        loop = WaitSetLoop(self, executor, drain=False)
        if not self._publish_measurement():
            return
        sent = time.monotonic()
        while not self._done() and c.ok():
            loop.spin_once(max(0.0, sent + period - time.monotonic()))
            if self.u_for_k is not None and not self._check_sources():
                # two controllers answer: apply neither (re-asked once a single one is left)
                self.u_for_k = None
                self.refused_steps += 1
            if self.u_for_k is not None:
                period = self.params.value('republish_period')
                self.plant.step(self.u_for_k)
                self.u = self.u_for_k
                self.u_for_k = None
                self.k += 1
                if self._done() or not self._publish_measurement():
                    break
                sent = time.monotonic()
                if sent > next_diag:
                    self._diagnostics()
                    next_diag = sent + diag_period
            elif time.monotonic() - sent >= period:
                if time.monotonic() > next_diag:      # waiting (e.g. refused steps): report too
                    self._diagnostics()
                    next_diag = time.monotonic() + diag_period
                # nobody answered step k yet: discovery still going, a message lost, or a restarted
                # controller that has no /clock yet (it would reject t_k as future): the clock too
                self._send(clock_too=True)
                self.republished += 1
                sent = time.monotonic()
                period = min(2.0 * period, 8.0 * self.params.value('republish_period'))

    def _run_wall(self, executor):
        # Incoming commands are taken in a second thread (it waits in rcl_wait without the GIL);
        # this thread keeps the schedule with sleeps, so its timing does not pay for the transport.
        import threading
        self._wait_subscribers(executor)
        self._stop_spinner = False
        spinner = threading.Thread(target=self._spin_quietly, args=(executor,), daemon=True)
        spinner.start()
        period = self.dt
        diag_period = self.params.value('diagnostics_period')
        start = time.monotonic()
        self.start_ns = self.get_clock().now().nanoseconds
        self._diagnostics()   # start_ns at once: a reference model realigns to a restarted plant
        next_diag = start + diag_period
        try:
            while not self._done() and c.ok():
                release = start + self.k * period
                wait = release - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                if not self._publish_measurement():
                    break
                # Deadline of step k = the next release: its measurement must be out before then.
                late = time.monotonic() - release
                self.lateness.append(late)
                if len(self.lateness) > 20000:
                    del self.lateness[:10000]
                if late > period:
                    self.misses += 1
                # The model steps at the end of the period with the newest command (zero-order
                # hold).
                wait = release + period - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                u, event = self.watch.output(time.monotonic())
                if event == 'timeout':
                    self.get_logger().warning(
                        f'no torque command for {self.watch.timeout * 1e3:.0f} ms: applying '
                        f'{"zero torque" if self.watch.action == "zero" else "the last command"} '
                        'until commands resume')
                elif event == 'resumed':
                    self.get_logger().info('torque commands again: applying them')
                self.plant.step(u)
                self.k += 1
                if self.k % 50 == 0:
                    self._check_sources()
                if time.monotonic() > next_diag:
                    self._diagnostics()
                    next_diag += diag_period
        finally:
            if not c.ok():
                # Stopped by a signal: the context is down, so spin() returns by itself. Let the
                # spinner leave the wait set before the executor is torn down under it (doing it
                # the other way round hung the process now and then).
                spinner.join(timeout=2.0)
            self._stop_spinner = True
            spinner.join(timeout=2.0)
            executor.shutdown(timeout_sec=1.0)

    def _spin_quietly(self, executor):
        try:
            loop = WaitSetLoop(self, executor, max_wait=0.05, drain=False)
            loop.spin_until(lambda: self._stop_spinner)
        except Exception:  # shutdown while stopping
            pass


def main(args=None):
    import sys
    sys.exit(c.run_node(AttitudePlantNode, args))


if __name__ == '__main__':
    main()
