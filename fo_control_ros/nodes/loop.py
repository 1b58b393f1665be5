"""Driving a node's subscriptions with one rclpy wait set instead of the executor.

The classic executor rebuilds a wait set, enters every handle, makes a task and a coroutine for
each callback and returns after ONE callback per spin_once: on a 2-core machine that Python work
costs more per message than DDS itself (profiled: 50-90 % of the nodes' CPU). WaitSetLoop keeps
one rcl wait set, waits on every subscription, timer and service of the node, and after a wake-up
takes every queued message of every subscription and calls the subscription's own callback
(the same callbacks the executor would call, in arrival order per subscription). Timers and
services (parameter services, rclpy timers) are rare: when one of them is ready the executor is
asked to handle it (spin_once(0)), and it also gets a turn every `service_period` for waitables
(QoS events) the wait set does not hold. Own periodic callbacks (`every`) run from the loop
without an rclpy timer. Waiting is always bounded, so a shutdown is noticed within max_wait.
"""
import time

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription

WITH_INFO = Subscription.CallbackType.WithMessageInfo
LAYOUT_PERIOD = 0.05     # s: how often a loop looks for entities added or dropped meanwhile
SERVICE_PERIOD = 0.02    # s: how often a busy loop's wait includes the services


def _take(handle, msg_type, raw, callback, with_info, drain: bool) -> int:
    """Take the subscription's queued messages (drain) or at most one, running the callback on
    each (with its message info when the callback wants it); returns how many were taken."""
    n = 0
    while True:
        got = handle.take_message(msg_type, raw)
        if got is None:
            return n
        n += 1
        if with_info:
            callback(*got)
        else:
            callback(got[0])
        if not drain:
            return n


class WaitSetLoop:
    def __init__(self, node, executor, service_period: float = 1.0, max_wait: float = 0.1,
                 drain: bool = True, sweep: bool = False):
        self.node = node
        self.executor = executor
        self.context = node.context
        self.service_period = service_period
        self.max_wait = max_wait
        # drain: after a wake-up take every queued message (a batching reader: the recorder);
        # else one message per ready subscription per turn, so no take comes back empty (the
        # next wait returns at once while more are queued)
        self.drain = drain
        # sweep (with drain=False): after those, one take from every subscription, round after
        # round until a round takes nothing: what arrived while the callbacks ran (the imu just
        # after the attitude) is handled in this turn, not after another wait (a wait costs
        # some 20 us of CPU even when something is ready, an empty take about 1 us)
        self.sweep = sweep
        self._next_service = time.monotonic() + service_period
        self._layout = None
        self._check_layout = 0.0     # monotonic time of the next look for new or gone entities
        self._dirty = True           # a callback that may add or drop entities ran
        self._services_due = 0.0     # next turn whose wait includes the services
        self._busy = False           # the last turn took messages
        self._periodic = []          # [next_due, period, fn]
        self.wakeups = 0
        self.taken = 0

    # -- entities
    def _rebuild(self, now: float):
        # Entities change from periodic calls and executor turns (timers, services), which mark
        # the loop dirty, else rarely: looked for every LAYOUT_PERIOD otherwise.
        if not self._dirty and now < self._check_layout:
            return
        self._dirty = False
        self._check_layout = now + LAYOUT_PERIOD
        node = self.node
        subs, timers, services = list(node.subscriptions), list(node.timers), list(node.services)
        layout = (tuple(id(s) for s in subs), tuple(id(t) for t in timers), len(services))
        if layout == self._layout:
            return
        self._layout = layout
        self.subs = [(s.handle, s.msg_type, s.raw, s.callback,
                      s._callback_type is WITH_INFO) for s in subs]
        self.timer_handles = [t.handle for t in timers]
        self.service_handles = [s.handle for s in services]
        self.ws = _rclpy.WaitSet(len(subs), 0, len(timers), 0, len(services), 0,
                                 self.context.handle)

    def every(self, period: float, fn):
        """Call fn() every `period` s (monotonic) from the loop; returns the entry (its period may
        change)."""
        entry = [time.monotonic() + period, period, fn]
        self._periodic.append(entry)
        return entry

    # -- one turn
    def spin_once(self, timeout: float) -> int:
        """Wait up to `timeout` s (bounded by max_wait and by own periodic calls) for work; handle
        all of it. Returns the number of messages taken."""
        now = time.monotonic()
        for entry in self._periodic:
            if now >= entry[0]:
                entry[0] = max(entry[0] + entry[1], now)  # late: skip missed ticks, keep the phase
                entry[2]()
                self._dirty = True
        self._rebuild(now)   # after them: they may create or destroy subscriptions
        if self._periodic:
            timeout = min(timeout, max(0.0, min(e[0] for e in self._periodic) - now))
        timeout = min(max(timeout, 0.0), self.max_wait, max(0.0, self._next_service - now))
        ws = self.ws
        ws.clear_entities()
        for h, *_ in self.subs:
            ws.add_subscription(h)
        for h in self.timer_handles:
            ws.add_timer(h)
        # Services (parameters) in the wait only every SERVICE_PERIOD while messages keep coming
        # (each entity costs every wait), always when idle: a request waits at most that long.
        services = bool(self.service_handles) and (not self._busy or now >= self._services_due)
        if services:
            self._services_due = now + SERVICE_PERIOD
            for h in self.service_handles:
                ws.add_service(h)
        ws.wait(int(timeout * 1e9))
        if not self.context.ok():
            return 0
        self.wakeups += 1
        n = (self.take_all() if self.drain else self.take_ready()) if self.subs else 0
        self._busy = n > 0
        others = ((self.timer_handles and ws.get_ready_entities('timer'))
                  or (services and ws.get_ready_entities('service')))
        if others or time.monotonic() >= self._next_service:
            self.service()
        return n

    def take_all(self) -> int:
        """Take every queued message of every subscription and run its callback."""
        n = 0
        for sub in self.subs:
            n += _take(*sub, drain=True)
        self.taken += n
        return n

    def take_ready(self) -> int:
        """Take one message of each subscription the last wait found ready; run its callback.
        With sweep, then one of every subscription per round while a round takes any."""
        n = 0
        ws = self.ws
        for i, sub in enumerate(self.subs):
            if ws.is_ready('subscription', i):
                n += _take(*sub, drain=False)
        if self.sweep:
            more = n
            while more:
                more = 0
                for sub in self.subs:
                    more += _take(*sub, drain=False)
                n += more
        self.taken += n
        return n

    def service(self, turns: int = 2):
        """Let the executor handle ready timers, services and waitables (never blocks). spin_once
        handles at most one callback and does not tell whether it did: a few turns, rarely."""
        self._next_service = time.monotonic() + self.service_period
        self._dirty = True
        for _ in range(turns):
            self.executor.spin_once(timeout_sec=0.0)

    def spin_until(self, done, timeout: float = 0.1):
        while not done() and rclpy.ok(context=self.context):
            self.spin_once(timeout)


def wait_matched(node, publisher, topic: str, timeout: float = 5.0, settle: float = 0.2,
                 minimum: int = 1) -> bool:
    """Wait (without taking anything) until `publisher` is matched with every subscription of
    `topic` the graph shows, and with at least `minimum` (1 if 0), and has stayed so for `settle`
    s. False on timeout."""
    deadline = time.monotonic() + timeout
    since = None
    while time.monotonic() < deadline and rclpy.ok(context=node.context):
        matched = publisher.get_subscription_count()
        if matched >= max(1, minimum, node.count_subscribers(topic)):
            since = since or time.monotonic()
            if time.monotonic() - since >= settle:
                return True
        else:
            since = None
        time.sleep(0.01)
    return False


def wait_acked(publishers, timeout: float = 5.0) -> bool:
    """Wait until every reliable subscriber (a lagging recorder too) acknowledged everything these
    publishers sent, so a node that ends after its last message loses nothing of it. False on
    timeout."""
    from rclpy.duration import Duration
    deadline = time.monotonic() + timeout
    ok = True
    for pub in publishers:
        if pub is None:
            continue
        try:
            ok = pub.wait_for_all_acked(
                Duration(seconds=max(0.0, deadline - time.monotonic()))) and ok
        except Exception:  # context already down (stopped by a signal)
            return False
    return ok
