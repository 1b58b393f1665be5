"""How long a SIGKILLed writer stays matched, over real DDS (numbers printed, never asserted).

A reader in this process, a writer of the same topic in a child process; the child is SIGKILLed
and the reader's matched-publisher count (what the plant's one-source check reads) and, with a
liveliness lease, its alive count (the liveliness-changed event) are polled every 10 ms. Cases:
the shipped Fast DDS profile (participant lease 20 s by default), the same with a shorter
participant lease (--lease S, announcements every S/4), and a writer / reader liveliness lease
(QoS AUTOMATIC, --liveliness S) on the shipped profile, the reader requesting the default
(infinite, so any writer matches) or the same lease.

Usage: python benchmarks/writer_lease.py [--lease 2] [--liveliness 0.5] [--repeat 2]
"""
import argparse
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

TOPIC = '/fo_lease_probe'

WRITER = r'''
import sys, time, rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, LivelinessPolicy, ReliabilityPolicy
from std_msgs.msg import Header
rclpy.init()
n = rclpy.create_node('fo_lease_writer')
lease = float(sys.argv[1])
qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
if lease > 0:
    qos.liveliness = LivelinessPolicy.AUTOMATIC
    qos.liveliness_lease_duration = Duration(seconds=lease)
pub = n.create_publisher(Header, sys.argv[2], qos)
print('ready', flush=True)
while True:
    pub.publish(Header())
    rclpy.spin_once(n, timeout_sec=0.01)
'''


def profile_with_lease(lease_s: float) -> str:
    """The shipped profile plus a participant profile with this lease (announcements lease/4)."""
    with open(os.path.join(ROOT, 'config', 'fastdds_profile.xml')) as f:
        text = f.read()
    sec, nsec = int(lease_s), int(round((lease_s % 1) * 1e9))
    ann = lease_s / 4
    asec, ansec = int(ann), int(round((ann % 1) * 1e9))
    part = f'''  <participant profile_name="fo_lease" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <leaseDuration><sec>{sec}</sec><nanosec>{nsec}</nanosec></leaseDuration>
      <leaseAnnouncement><sec>{asec}</sec><nanosec>{ansec}</nanosec></leaseAnnouncement>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>'''
    path = os.path.join(tempfile.mkdtemp(), 'profile.xml')
    with open(path, 'w') as f:
        f.write(text.replace('</profiles>', part))
    return path


def measure(profile: str, liveliness: float, reader_lease: float = 0.0, timeout: float = 40.0):
    """(s until the matched count drops to 0, s until the alive count does) after the SIGKILL."""
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=profile)
    code = (f'import os; os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = {profile!r}\n'
            + _READER)
    r = subprocess.run([sys.executable, '-c', code, str(liveliness), TOPIC, WRITER,
                        str(timeout), str(reader_lease)], env=env, capture_output=True, text=True,
                       timeout=timeout + 60)
    last = (r.stdout.strip().splitlines() or ['nan nan'])[-1].split()
    return float(last[0]), float(last[1])


_READER = r'''
import os, signal, subprocess, sys, time, rclpy
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import QoSProfile, LivelinessPolicy, ReliabilityPolicy
from std_msgs.msg import Header
lease, topic, writer, timeout = float(sys.argv[1]), sys.argv[2], sys.argv[3], float(sys.argv[4])
reader_lease = float(sys.argv[5])
rclpy.init()
n = rclpy.create_node('fo_lease_reader')
qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
alive = [None]
# the reader's requested lease: infinite (the default) accepts a writer of any lease
if reader_lease > 0:
    qos.liveliness = LivelinessPolicy.AUTOMATIC
    qos.liveliness_lease_duration = Duration(seconds=reader_lease)
cbs = SubscriptionEventCallbacks(liveliness=lambda e: alive.__setitem__(0, e.alive_count))
sub = n.create_subscription(Header, topic, lambda m: None, qos, event_callbacks=cbs)
child = subprocess.Popen([sys.executable, '-c', writer, str(lease), topic], stdout=subprocess.PIPE)
child.stdout.readline()
end = time.monotonic() + 60
while sub.get_publisher_count() < 1 and time.monotonic() < end:
    rclpy.spin_once(n, timeout_sec=0.01)
for _ in range(100):                      # a second of messages, liveliness asserted
    rclpy.spin_once(n, timeout_sec=0.01)
child.send_signal(signal.SIGKILL)
child.wait()
t0 = time.monotonic()
matched = dead = float('nan')
while time.monotonic() - t0 < timeout:
    rclpy.spin_once(n, timeout_sec=0.01)
    now = time.monotonic() - t0
    if matched != matched and sub.get_publisher_count() == 0:
        matched = now
    if dead != dead and lease > 0 and alive[0] == 0:
        dead = now
    if matched == matched and (dead == dead or lease <= 0):
        break
print(f'{matched:.3f} {dead:.3f}')
'''


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--lease', type=float, default=2.0, help='participant lease to try (s)')
    ap.add_argument('--liveliness', type=float, default=0.5, help='writer liveliness lease (s)')
    ap.add_argument('--repeat', type=int, default=2)
    args = ap.parse_args()
    shipped = os.path.join(ROOT, 'config', 'fastdds_profile.xml')
    short = profile_with_lease(args.lease)
    print(f'load {os.getloadavg()[0]:.1f}; seconds after SIGKILL until the reader sees the '
          f'writer gone (matched count 0 / alive count 0)')
    for name, profile, live, rl in (
            ('shipped profile', shipped, 0.0, 0.0),
            (f'participant lease {args.lease:g} s', short, 0.0, 0.0),
            (f'writer liveliness {args.liveliness:g} s', shipped, args.liveliness, 0.0),
            (f'both liveliness {args.liveliness:g} s', shipped, args.liveliness,
             args.liveliness)):
        for _ in range(args.repeat):
            matched, dead = measure(profile, live, rl)
            print(f'  {name:28s} matched -> 0 after {matched:7.3f} s'
                  + (f'; alive -> 0 after {dead:6.3f} s' if live > 0 else ''), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
