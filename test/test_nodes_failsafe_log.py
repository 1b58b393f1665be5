"""The controller's failsafe warn / resume log lines are throttled, the count stays exact.

The node runs in-process and its inputs flap stale / fresh 50 times. The throttle's time source
is a fake clock the test moves by hand, so what is asserted (the number of lines emitted) does
not depend on how fast the machine runs the burst.
"""
import time

import numpy as np
import rclpy
from rclpy.clock import Clock
from rclpy.impl import rcutils_logger
from rclpy.time import Time

from fo_control_ros.nodes import controller as ctl


class FakeClock(Clock):
    ns = 1_700_000_000 * 10**9   # like system time: the first throttled call logs

    def now(self):
        return Time(nanoseconds=self.ns)


class LogCounter:
    """Stands in for the C logging call of rclpy's logger: records (severity, text), passes on."""

    def __init__(self, real):
        self.real = real
        self.lines = []

    def rclpy_logging_rcutils_log(self, severity, name, message, *rest):
        self.lines.append((severity, message))
        return self.real.rclpy_logging_rcutils_log(severity, name, message, *rest)

    def __getattr__(self, name):
        return getattr(self.real, name)


def _flap(node, k):
    now = time.monotonic()
    node.recv = {key: now - 10.0 for key in node.recv}      # every input stale
    node._on_watchdog()
    assert node.failsafe
    node.recv = {key: time.monotonic() for key in node.recv}  # fresh again: one step resumes
    x_m = np.zeros(6)
    node._step((k + 1) * node.dt_ns, np.zeros(3), np.zeros(3), (x_m, np.zeros(3)))
    assert not node.failsafe


def test_failsafe_burst_logs_one_warning_and_one_resume_per_throttle_period(monkeypatch):
    clock = FakeClock()
    monkeypatch.setitem(rcutils_logger.Throttle.params, 'throttle_time_source_type', clock)
    counter = LogCounter(rcutils_logger._rclpy)
    monkeypatch.setattr(rcutils_logger, '_rclpy', counter)
    rclpy.init(args=['--ros-args', '-p', 'mode:=wall', '-p', 'algorithm:=pid'])
    try:
        node = ctl.ControllerNode()
        for k in range(50):
            _flap(node, k)
        warned = [m for _, m in counter.lines if m.startswith('failsafe:')]
        resumed = [m for _, m in counter.lines if 'control resumed after failsafe' in m]
        assert node.failsafe_count == 50            # the diagnostics keep the exact number
        assert len(warned) == 1 and len(resumed) == 1
        assert '1 failsafe(s) so far' in resumed[0]
        # one throttle period later (fake time): one more line of each, the count still exact
        clock.ns += int(ctl.LOG_THROTTLE_S * 1e9)
        for k in range(50, 60):
            _flap(node, k)
        warned = [m for _, m in counter.lines if m.startswith('failsafe:')]
        resumed = [m for _, m in counter.lines if 'control resumed after failsafe' in m]
        assert len(warned) == 2 and len(resumed) == 2
        assert '51 failsafe(s) so far' in resumed[1]
        assert node.failsafe_count == 60
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
