"""The ROS 2 install is real: two processes from this venv talk over DDS on loopback."""
import os
import subprocess
import sys
import textwrap

PUBLISHER = textwrap.dedent('''
    import sys, time, rclpy
    from std_msgs.msg import String
    rclpy.init()
    try:
        node = rclpy.create_node('fo_install_talker')
        pub = node.create_publisher(String, 'fo_install_chatter', 10)
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        for i in range(50):
            pub.publish(String(data=f'hello {i}'))
            rclpy.spin_once(node, timeout_sec=0.02)
    finally:
        rclpy.try_shutdown()
''')

SUBSCRIBER = textwrap.dedent('''
    import os, sys, time, rclpy
    from std_msgs.msg import String
    rclpy.init()
    got = []
    try:
        node = rclpy.create_node('fo_install_listener')
        node.create_subscription(String, 'fo_install_chatter', lambda m: got.append(m.data), 50)
        deadline = time.monotonic() + 30.0
        while len(got) < 10 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        print(os.getpid(), len(got), got[0] if got else '', flush=True)
    finally:
        rclpy.try_shutdown()
''')


def test_two_processes_exchange_messages_over_dds():
    env = dict(os.environ)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    sub = subprocess.Popen([sys.executable, '-c', SUBSCRIBER], env=env, stdout=subprocess.PIPE, text=True)
    pub = subprocess.Popen([sys.executable, '-c', PUBLISHER], env=env)
    out, _ = sub.communicate(timeout=60)
    pub.wait(timeout=60)
    pid, count, first = out.split(maxsplit=2)
    assert int(pid) != pub.pid  # really two processes
    assert int(count) >= 10, out
    assert first.startswith('hello ')
    assert sub.returncode == 0 and pub.returncode == 0
