"""Pacing of a bag replay (ROS-free): when each message and each /clock tick is due.

Both follow fixed schedules laid out from the start of playback, never from the time the previous
one went out: a loop that wakes a little late each time (a busy machine, the executor's own
latency) would otherwise stretch every period by that lateness, so `--clock 100` gave about
68 Hz. A tick that is more than a whole period late is not made up with a burst of stale ticks;
the schedule restarts from now.
"""


class ClockSchedule:
    """Ticks at `hz` on a fixed grid: `due(now)` is True once per grid point reached."""

    def __init__(self, hz: float):
        if not hz > 0:
            raise ValueError(f'clock: {hz!r} Hz is not > 0')
        self.period = 1.0 / float(hz)
        self.next = None

    def due(self, now: float) -> bool:
        if self.next is None:
            self.next = now
        if now < self.next:
            return False
        self.next += self.period
        if self.next <= now - self.period:   # fell more than a period behind: no burst
            self.next = now + self.period
        return True

    def wait(self, now: float) -> float:
        """Seconds until the next tick (0 if due)."""
        return 0.0 if self.next is None else max(0.0, self.next - now)


def message_due(wall0: float, bag0_ns: int, log_time_ns: int, rate: float) -> float:
    """Wall time at which a message recorded at log_time_ns is due (playback started at wall0)."""
    return wall0 + (log_time_ns - bag0_ns) * 1e-9 / rate
