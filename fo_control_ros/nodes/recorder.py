"""`recorder` node: records topics to a rosbag2-compatible MCAP bag (fo_control_ros.bag.BagWriter).

Subscribes with raw=True (the CDR bytes go to the bag untouched) and a two-argument callback, whose
message info gives the source timestamp (-> publish_time) and the receive timestamp (-> log_time).
Topics: an explicit list (parameter `topics`) or every topic matching `regex` (default the
vehicle's fo/* topics in the node's namespace and /diagnostics),
discovered over the ROS graph and re-checked every `discovery_period` s (steady clock). The
publishers' offered QoS (get_publishers_info_by_topic, taken at the topic's first message) goes
into the bag's offered_qos_profiles; the subscription asks for what those offers can all satisfy
(rosbag2's adapt_request_to_offers), or, for a topic seen only through its subscribers so far, for
what those subscribers ask (any publisher they match, it matches too). SIGINT/SIGTERM finalise
the bag (summary, metadata.yaml); after SIGKILL at most the open chunk is lost. A chunk closes on
its age only between two take passes of the loop (every closed chunk holds everything received
before the last pass on every topic), checked every 50 ms at most.

Parameters: output, topics, regex, chunk_size, compression, chunk_interval, discovery_period,
queue_depth (see PARAMS). Example:
    recorder --ros-args -p output:=/tmp/run1 -p regex:='^/fo/(attitude|torque_cmd)$'
"""
import datetime
import importlib
import os
import re
import signal
import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fo_control_ros.bag import BagWriter
from fo_control_ros.bag.writer import COMPRESSION, DEFAULT_CHUNK_SIZE
from fo_control_ros.control.base import ParamSpec
from fo_control_ros.nodes.common import ParameterSet, run_node, summary_line
from fo_control_ros.nodes.loop import WaitSetLoop
from fo_control_ros import topics
from fo_control_ros.topics import record_regex

PARAMS = (
    ParamSpec('output', '', 'bag directory to create (default ./fo_bag_<UTC time>)',
              runtime=False),
    ParamSpec('regex', '',
              "record every topic matching this regular expression (when topics is empty); "
              "'' = this vehicle's: ^<namespace>/fo/ and /diagnostics", runtime=False),
    ParamSpec('chunk_size', DEFAULT_CHUNK_SIZE,
              'MCAP chunk size in bytes (a SIGKILL loses at most one chunk)',
              lo=1024, hi=64 * 1024 * 1024, runtime=False),
    ParamSpec('compression', 'zstd', 'chunk compression', choices=tuple(sorted(COMPRESSION)),
              runtime=False),
    ParamSpec('chunk_interval', 1.0, 'close the open chunk when it is older than this (s)',
              lo=0.01, hi=60.0, runtime=False),
    ParamSpec('discovery_period', 0.2, 'how often the ROS graph is checked for new topics (s)',
              lo=0.05, hi=60.0, runtime=False),
    ParamSpec('batch_period', 0.005,
              'pause after taking messages so the next wake-up takes a batch (s); '
              'queue_depth must hold what arrives meanwhile', lo=0.0, hi=0.1, runtime=False),
    ParamSpec('queue_depth', 10000,
              'subscription history depth (messages buffered while the recorder is busy)',
              lo=1, hi=1_000_000, runtime=False),
)


STAMPED = {t.type for t in (topics.ATTITUDE, topics.IMU, topics.SETPOINT, topics.REFERENCE,
                            topics.TORQUE, topics.DIAGNOSTICS, topics.RESET)}
RECENT = 256   # a re-sent message is one of the last this many of its topic (the plant re-sends
# its current step; the reference model its lead window of some 20 steps)


def _resent(recent, data: bytes) -> bool:
    """Whether `data` is byte for byte one of the last RECENT messages of its topic (recent: the
    topic's (counts, order)); else it becomes one of them. A message carries its stamp, so an
    identical one is the same sample sent again, never a new one."""
    counts, order = recent
    if data in counts:
        return True
    counts[data] = 1
    order.append(data)
    if len(order) > RECENT:
        counts.pop(order.pop(0), None)
    return False


class _Handover:
    """Two subscriptions of one topic recording at once (old, new): each message is stored by
    whichever takes it first. After close() (the old one drained and dropped) the new one skips
    what the old one stored and it has yet to see, until it sees a later source stamp."""

    def __init__(self):
        self.seen = {}           # (source stamp, data) -> 'old' | 'new' (stored by that one)
        self.closed = False

    def _first(self, who, stamp, data) -> bool:
        key = (stamp, bytes(data))
        if key in self.seen and self.seen[key] != who:
            del self.seen[key]
            return False
        if not self.closed:
            self.seen[key] = who
        elif self.seen and stamp > max(k[0] for k in self.seen):
            self.seen.clear()
        return True

    def old(self, stamp, data) -> bool:
        return self._first('old', stamp, data)

    def new(self, stamp, data) -> bool:
        return self._first('new', stamp, data)

    def close(self):
        self.closed = True
        self.seen = {k: v for k, v in self.seen.items() if v == 'old'}


def load_msg_class(type_name):
    """'pkg/msg/Type' (or the two-part 'pkg/Type' that rosbag2 also writes and reads) -> the
    generated Python class (import of the module pkg.msg). ValueError for any other form."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'type name {type_name!r}: expected pkg/msg/Type or pkg/Type')
    pkg, kind, name = parts
    module = importlib.import_module(f'{pkg}.{kind}')
    return getattr(module, name)


def _duration(d):
    ns = int(d.nanoseconds)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_to_dict(q):
    """rclpy QoSProfile -> rosbag2 v9 profile dict."""
    return {
        'history': q.history.name.lower(), 'depth': int(q.depth),
        'reliability': q.reliability.name.lower(), 'durability': q.durability.name.lower(),
        'deadline': _duration(q.deadline), 'lifespan': _duration(q.lifespan),
        'liveliness': q.liveliness.name.lower(),
        'liveliness_lease_duration': _duration(q.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions),
    }


def request_qos(offers, depth):
    """What a subscription may ask so every offer matches (rosbag2 adapt_request_to_offers)."""
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(
        o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


class Recorder(Node):
    def __init__(self):
        super().__init__('recorder')
        # From here on SIGTERM only asks the loop to stop, so it can never interrupt the set-up or
        # a write and leave the bag unfinalised (see run()).
        self._stop = False
        signal.signal(signal.SIGTERM, self._on_signal)
        self.params = ParameterSet(self, PARAMS)
        v = self.params.values()
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            name='topics', type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description='record exactly these topics (overrides regex)'))
        try:
            topics = self.get_parameter('topics').value or []
        except rclpy.exceptions.ParameterUninitializedException:
            topics = []  # not given: use the regex
        self.topics = [t for t in topics if t]
        try:
            self.regex = re.compile(v['regex'] or record_regex(self.get_namespace()))
        except re.error as exc:
            raise ValueError(
                f"parameter 'regex' = {v['regex']!r} is not a regular expression: {exc}") from None
        out = v['output'] or os.path.join(
            os.getcwd(),
            'fo_bag_' + datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%d_%H%M%S'))
        self.writer = BagWriter(out, chunk_size=v['chunk_size'], compression=v['compression'],
                                chunk_interval=v['chunk_interval'], flush_on_write=False)
        self.depth = v['queue_depth']
        self.subs = {}
        # topics subscribed from their subscribers' QoS (no publisher known yet) -> the QoS asked
        self._provisional = {}
        self._handovers = {}          # topic -> (old subscription, class, _Handover, publishers)
        self.received = 0
        self.duplicates = 0          # byte-identical re-sent messages not written again
        self._recent = {}            # topic -> the last RECENT messages (see _resent)
        self._own = f'{self.get_namespace().rstrip("/")}/{self.get_name()}'
        # Steady-clock timers: with use_sim_time the node clock stands still until /clock runs, and
        # the lockstep plant only starts once the recorder has subscribed.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timers = [self.create_timer(v['discovery_period'], self.discover, clock=steady),
                        self.create_timer(min(0.05, v['chunk_interval']), self.writer.maybe_flush,
                                          clock=steady)]
        self.discover()
        self.get_logger().info(
            summary_line('recorder', dict(v, topics=self.topics)) + f' -> {self.writer.dir}')

    def wanted(self, topic):
        return topic in self.topics if self.topics else bool(self.regex.search(topic))

    def discover(self):
        self._finish_handovers()
        for topic, types in self.get_topic_names_and_types():
            if topic in self._provisional and types:
                self._settle(topic, types[0])
            if topic in self.subs or not self.wanted(topic) or not types:
                continue
            offers = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            provisional = not offers
            if offers:
                qos = request_qos(offers, self.depth)
            else:
                # Known only from its subscribers (e.g. the plant listening for /fo/torque_cmd
                # before the controller is up): any publisher they accept, a subscription with
                # their QoS accepts too, so subscribe now and miss nothing of the first steps.
                others = [i.qos_profile for i in self.get_subscriptions_info_by_topic(topic)
                          if (i.node_name, i.node_namespace) != (self.get_name(),
                                                                 self.get_namespace())]
                if not others:
                    continue
                qos = request_qos(others, self.depth)
            type_name = types[0]
            try:
                cls = load_msg_class(type_name)
            except (ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warning(f'not recording {topic}: type {type_name} not '
                                          f'importable ({exc})')
                self.subs[topic] = None
                continue
            self.subs[topic] = self.create_subscription(
                cls, topic, self._callback(topic, type_name, cls), qos, raw=True)
            if provisional:
                self._provisional[topic] = qos
            self.get_logger().info(
                f'recording {topic} [{type_name}] ({len(offers)} publisher(s) so far)')

    def _settle(self, topic, type_name):
        """A topic subscribed from its subscribers' QoS, once its publishers show: if their offers
        allow more (e.g. reliable writers seen first through a best-effort reader of the loop),
        subscribe again with that. Both subscriptions record until the new one is matched with
        every publisher, then the first one is dropped (_Handover: a message both got is stored
        once)."""
        offers = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
        if not offers:
            return
        asked = self._provisional.pop(topic)
        qos = request_qos(offers, self.depth)
        old = self.subs.get(topic)
        if old is None or (qos.reliability, qos.durability) == (asked.reliability,
                                                                asked.durability):
            return
        cls = load_msg_class(type_name)
        handover = _Handover()
        old.callback = self._callback(topic, type_name, cls, handover.old, own=old)
        self.subs[topic] = self.create_subscription(
            cls, topic, self._callback(topic, type_name, cls, handover.new), qos, raw=True)
        self._handovers[topic] = (old, cls, handover, len(offers))
        self.get_logger().info(f'recording {topic} [{type_name}] {qos.reliability.name.lower()} '
                               f'now that {len(offers)} publisher(s) offer it')

    def _finish_handovers(self):
        for topic, (old, cls, handover, publishers) in list(self._handovers.items()):
            if self.subs[topic].get_publisher_count() < publishers:
                continue
            with old.handle:
                while True:
                    got = old.handle.take_message(cls, True)
                    if got is None:
                        break
                    old.callback(*got)
            handover.close()
            self.destroy_subscription(old)
            del self._handovers[topic]

    def _register(self, topic, type_name):
        """Add the topic to the bag at its first message, with the offers of its publishers
        then."""
        offers = [qos_to_dict(i.qos_profile) for i in self.get_publishers_info_by_topic(topic)]
        self.writer.add_topic(topic, type_name, offers)

    def _callback(self, topic, type_name, cls, first=None, own=None):
        """The subscription's callback; `own` (a subscription) when it is not self.subs[topic]."""
        write = self.writer.write
        topics = self.writer.topics

        # only stamped types: an unstamped message (std_msgs/Bool) may legitimately repeat
        recent = self._recent.setdefault(topic, ({}, [])) if type_name in STAMPED else None

        def store(data, info):
            if first is not None and not first(info['source_timestamp'], data):
                return   # stored already through the other subscription of a handover
            if recent is not None and _resent(recent, bytes(data)):
                self.duplicates += 1
                return   # a message re-sent unchanged (a lockstep step nobody answered yet)
            if topic not in topics:
                self._register(topic, type_name)
            recv = info['received_timestamp'] or time.time_ns()  # 0 if the rmw does not provide it
            write(topic, data, recv, info['source_timestamp'] or recv)

        def callback(data, info):
            store(data, info)
            n = 1
            # Drain what else is queued on this subscription in one go: the executor's per-callback
            # overhead would otherwise bound the recording rate.
            handle = (own or self.subs[topic]).handle
            with handle:
                while True:
                    got = handle.take_message(cls, True)
                    if got is None:
                        break
                    store(*got)
                    n += 1
            self.received += n
        return callback

    def run(self, executor):
        # SIGTERM (and SIGINT, through rclpy's handler shutting the context down) end the loop
        # between callbacks, never inside a write; close() then finalises the bag.
        # One wait set over all recorded topics (nodes/loop.py); after a wake-up that found
        # messages it pauses `batch_period`, so it wakes a few hundred times a second, not once per
        # message, and takes what queued meanwhile in one go (queue_depth bounds what may queue).
        loop = WaitSetLoop(self, executor)
        # discovery and chunk flushing from the loop itself (steady clock), not through the
        # executor
        for timer in self._timers:
            loop.every(timer.timer_period_ns * 1e-9, timer.callback)
            self.destroy_timer(timer)
        batch = self.params.value('batch_period')
        while not self._stop and rclpy.ok():
            if loop.spin_once(0.1) and batch > 0:
                time.sleep(batch)
        try:
            loop.take_all()  # what arrived during the last pause
        except Exception:  # the context is already down (SIGINT): the handles may be gone
            pass
        return 0

    def _on_signal(self, signum, frame):
        self._stop = True

    def close(self):
        self.writer.close()
        counts = ', '.join(f'{n}: {t["count"]}' for n, t in self.writer.topics.items())
        print(f'recorder: wrote {self.writer.message_count} messages to {self.writer.dir} '
              f'({counts}); {self.duplicates} re-sent duplicates not written',
              file=sys.stderr, flush=True)


def main(args=None):
    return run_node(Recorder, args)


if __name__ == '__main__':
    sys.exit(main())
