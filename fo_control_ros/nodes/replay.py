"""`replay` node: plays a bag back by publishing the recorded CDR bytes (rclpy accepts bytes).

Reads our bags and those of rosbag2 and `rosbags` (fo_control_ros.bag.BagReader). Timing follows
the messages' log (receive) times scaled by `rate`; `start_offset` skips the first seconds; `loop`
repeats; `topics` selects, `remap` ('from:=to') renames; `clock` > 0 publishes /clock at that
frequency with the bag time (for use_sim_time subscribers).

Publisher QoS comes from the recorded offers the way `ros2 bag play` does it
(rosbag2 Rosbag2QoS::adapt_offer_to_recorded_offers): if all recorded publishers of a topic offered
the same compatibility-relevant policies, that profile with a keep-last history, else the default
(reliable, volatile). `qos_overrides` names a YAML file in rosbag2's override format
(topic: {reliability: best_effort, depth: 1, ...}) whose entries replace single policies.
"""
import sys
import time

import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from fo_control_ros.bag import BagCorruptWarning, BagReader
from fo_control_ros.bag import rosbag2_yaml
from fo_control_ros.bag.playback import ClockSchedule, message_due
from fo_control_ros.control.base import ParamSpec
from fo_control_ros.nodes.common import (CLOCK_QOS, ParameterSet, ns_to_stamp, run_node,
                                         summary_line)
from fo_control_ros.nodes.recorder import load_msg_class

PARAMS = (
    ParamSpec('bag', '', 'bag directory or .mcap file to play', runtime=False),
    ParamSpec('rate', 1.0, 'playback speed factor', lo=0.01, hi=1000.0, runtime=False),
    ParamSpec('loop', False, 'play again from the start when the bag ends', runtime=False),
    ParamSpec('start_offset', 0.0, 'skip the first seconds of the bag', lo=0.0, hi=1e9,
              runtime=False),
    ParamSpec('clock', 0.0, 'publish /clock at this frequency in Hz (0: off)', lo=0.0, hi=10000.0,
              runtime=False),
    ParamSpec('queue_depth', 100, 'publisher history depth', lo=1, hi=1_000_000, runtime=False),
    ParamSpec('qos_overrides', '', 'YAML file of per-topic QoS overrides (rosbag2 format)',
              runtime=False),
    ParamSpec('wait_for_subscribers', 1, 'before playing, wait until every topic has this many '
              'subscribers (up to wait_timeout; 0: publish at once)', lo=0, hi=1000,
              runtime=False),
    ParamSpec('wait_timeout', 10.0, 'longest wait for subscribers (s)', lo=0.0, hi=3600.0,
              runtime=False),
)
_HISTORY = {'keep_last': HistoryPolicy.KEEP_LAST, 'keep_all': HistoryPolicy.KEEP_ALL,
            'system_default': HistoryPolicy.SYSTEM_DEFAULT}
_RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
                'best_effort': ReliabilityPolicy.BEST_EFFORT,
                'system_default': ReliabilityPolicy.SYSTEM_DEFAULT}
_DURABILITY = {'volatile': DurabilityPolicy.VOLATILE,
               'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
               'system_default': DurabilityPolicy.SYSTEM_DEFAULT}
_LIVELINESS = {'automatic': LivelinessPolicy.AUTOMATIC,
               'manual_by_topic': LivelinessPolicy.MANUAL_BY_TOPIC,
               'system_default': LivelinessPolicy.SYSTEM_DEFAULT}
_COMPAT_KEYS = ('reliability', 'durability', 'deadline', 'liveliness', 'liveliness_lease_duration')


def _finite(d):
    return d != rosbag2_yaml.INFINITE and (d['sec'], d['nsec']) != (0, 0)


def offer_profile(offers, depth):
    """rosbag2_yaml profile dicts recorded for a topic -> the profile dict replay offers."""
    default = rosbag2_yaml.make_qos(depth=depth)
    if not offers:
        return default
    first = offers[0]
    if any(any(o[k] != first[k] for k in _COMPAT_KEYS) for o in offers[1:]):
        return default  # mixed offers: rosbag2 falls back to its default too
    prof = dict(first)
    prof['history'], prof['depth'] = 'keep_last', depth
    return prof


def apply_overrides(profile, override, topic):
    out = dict(profile)
    for k, v in (override or {}).items():
        if k not in rosbag2_yaml.QOS_KEYS:
            raise ValueError(f'qos_overrides: topic {topic}: unknown QoS key {k!r}; '
                             f'allowed {list(rosbag2_yaml.QOS_KEYS)}')
        out[k] = v
    return rosbag2_yaml.normalize_qos(out)


def to_qos(profile):
    """rosbag2_yaml profile dict -> rclpy QoSProfile (unknown/best_available policies ->
    defaults)."""
    q = QoSProfile(history=_HISTORY.get(profile['history'], HistoryPolicy.KEEP_LAST),
                   depth=max(1, int(profile['depth'])),
                   reliability=_RELIABILITY.get(profile['reliability'],
                                                ReliabilityPolicy.RELIABLE),
                   durability=_DURABILITY.get(profile['durability'], DurabilityPolicy.VOLATILE))
    if profile['liveliness'] in _LIVELINESS:
        q.liveliness = _LIVELINESS[profile['liveliness']]
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        d = profile[key]
        if _finite(d):
            setattr(q, key, Duration(seconds=d['sec'], nanoseconds=d['nsec']))
    q.avoid_ros_namespace_conventions = bool(profile['avoid_ros_namespace_conventions'])
    return q


def parse_remaps(items):
    out = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep:
            src, sep, dst = item.partition('=')
        if not sep or not src or not dst:
            raise ValueError(f"parameter 'remap': {item!r} is not 'from:=to'")
        out[src] = dst
    return out


class Replay(Node):
    def __init__(self):
        super().__init__('replay')
        self.params = ParameterSet(self, PARAMS)
        v = self.v = self.params.values()
        for name, desc in (('topics', 'play only these topics (default all)'),
                           ('remap', "rename topics: 'from:=to' entries")):
            self.declare_parameter(name, Parameter.Type.STRING_ARRAY, ParameterDescriptor(
                name=name, type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
                description=desc))
        if not v['bag']:
            raise ValueError("parameter 'bag' is required: a bag directory or .mcap file")
        self.select = [t for t in self._list('topics') if t]
        self.remap = parse_remaps([r for r in self._list('remap') if r])
        overrides = {}
        if v['qos_overrides']:
            with open(v['qos_overrides'], encoding='utf-8') as f:
                overrides = yaml.safe_load(f) or {}
            if not isinstance(overrides, dict):
                raise ValueError(
                    f"parameter 'qos_overrides': {v['qos_overrides']} is not a topic map")
        try:
            self.reader = BagReader(v['bag'], on_error='warn', topics=self.select or None)
        except FileNotFoundError as exc:
            raise ValueError(f"parameter 'bag': {exc}") from None
        import warnings
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always', BagCorruptWarning)
            topics = self.reader.topics()
        for w in caught:
            self.get_logger().warning(str(w.message))
        self.pubs = {}
        self.out_names = {}
        for name, info in sorted(topics.items()):
            if self.select and name not in self.select:
                continue
            out = self.remap.get(name, name)
            try:
                cls = load_msg_class(info.type)
            except (ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warning(
                    f'skipping {name}: type {info.type} not importable ({exc})')
                continue
            prof = offer_profile(info.offered_qos_profiles, v['queue_depth'])
            prof = apply_overrides(prof, overrides.get(out, overrides.get(name)), name)
            self.pubs[name] = self.create_publisher(cls, out, to_qos(prof))
            self.out_names[name] = out
        missing = [t for t in self.select if t not in topics]
        if missing:
            self.get_logger().warning(f'topics not in bag: {missing}')
        self.clock_pub = self.create_publisher(
            load_msg_class('rosgraph_msgs/msg/Clock'), '/clock',
            CLOCK_QOS) if v['clock'] > 0 else None
        self.published = 0
        self.get_logger().info(
            summary_line('replay', v) + f' topics={list(self.out_names.values())}')

    def _list(self, name):
        try:
            return list(self.get_parameter(name).value or [])
        except rclpy.exceptions.ParameterUninitializedException:
            return []

    def _wait_subscribers(self, executor):
        n = self.v['wait_for_subscribers']
        if n <= 0 or not self.pubs:
            return
        deadline = time.monotonic() + self.v['wait_timeout']
        while time.monotonic() < deadline and rclpy.ok():
            if all(p.get_subscription_count() >= n for p in self.pubs.values()):
                return
            executor.spin_once(timeout_sec=0.05)
        self.get_logger().warning(f'not every topic had {n} subscriber(s) after '
                                  f'{self.v["wait_timeout"]} s')

    def _publish_clock(self, bag_ns):
        msg = self.clock_pub.msg_type()
        msg.clock = ns_to_stamp(bag_ns)
        self.clock_pub.publish(msg)

    def play_once(self, executor):
        """One pass over the bag; returns False if stopped."""
        rate = self.v['rate']
        offset_ns = int(self.v['start_offset'] * 1e9)
        t_first = None
        wall0 = None
        clock = ClockSchedule(self.v['clock']) if self.clock_pub else None
        for m in self.reader:
            if not rclpy.ok():
                return False
            if t_first is None:
                t_first = m.log_time
            if m.log_time < t_first + offset_ns:
                continue
            pub = self.pubs.get(m.topic)
            if pub is None:
                continue
            if wall0 is None:
                wall0 = time.monotonic()
                bag0 = t_first + offset_ns
            due = message_due(wall0, bag0, m.log_time, rate)
            while True:
                now = time.monotonic()
                if clock is not None and clock.due(now):
                    self._publish_clock(bag0 + int((now - wall0) * rate * 1e9))
                wait = due - now
                if wait <= 0:
                    break
                if clock is not None:
                    wait = min(wait, clock.wait(now))
                executor.spin_once(timeout_sec=min(wait, 0.05))
                if not rclpy.ok():
                    return False
            pub.publish(bytes(m.data))
            self.published += 1
        return True

    def run(self, executor):
        self._wait_subscribers(executor)
        while rclpy.ok():
            if not self.play_once(executor) or not self.v['loop']:
                break
        # Reliable subscribers must have every sample before the publishers vanish: wait for
        # their acknowledgements (bounded), then a moment for best-effort ones.
        for pub in self.pubs.values():
            if rclpy.ok() and pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                if not pub.wait_for_all_acked(Duration(seconds=self.v['wait_timeout'])):
                    self.get_logger().warning(f'{pub.topic_name}: not every subscriber '
                                              'acknowledged the last messages')
        end = time.monotonic() + 0.5
        while time.monotonic() < end and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        self.get_logger().info(f'replay: published {self.published} messages')
        return 0


def main(args=None):
    return run_node(Replay, args)


if __name__ == '__main__':
    sys.exit(main())
