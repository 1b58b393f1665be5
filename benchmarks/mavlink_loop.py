"""MAVLink bridge benchmark (one run prints everything):

1. Added latency of the bridge at 250 Hz: ATTITUDE datagram read from the socket -> setpoint
   datagram handed to the socket (parse, sample decode, callback, setpoint pack + send), with the
   SITL vehicle streaming ATTITUDE at 250 Hz in real time over UDP loopback. Measured once with a
   pass-through controller (the bridge's own cost) and once with the ASC controller in the loop.
2. Real-time loopback flight (no lockstep: vehicle process on the wall clock, 250 Hz): tracking
   RMS next to the offline run of the same loop, i.e. what machine load and UDP timing cost.
3. Parse throughput in frames/s: the bridge's intake (pymavlink parse + sysid/finite checks +
   counters) next to raw pymavlink parse_buffer on the same datagrams (realistic telemetry mix),
   and the bridge's end-to-end UDP intake rate when telemetry is blasted at it.

    python benchmarks/mavlink_loop.py [--seconds 10]
"""
import argparse
import os
import subprocess
import sys
import time

os.environ['MAVLINK20'] = '1'

import numpy as np  # noqa: E402

from fo_control_ros.mavlink import link  # noqa: E402
from fo_control_ros.mavlink.bridge import BridgeConfig, BridgeCore  # noqa: E402
from fo_control_ros.mavlink.netutil import free_udp_port  # noqa: E402
from fo_control_ros.models.plant import AttitudePlant  # noqa: E402

ZERO = np.zeros(3)


def latency_run(seconds, controller=None, rt_priority=0):
    """The vehicle runs as its own process (`fo-control sitl`), as PX4 SITL would: its 1 kHz plant
    loop then does not compete with the bridge for the GIL."""
    port = free_udp_port()
    torque_limit = tuple(AttitudePlant('iris', 1e-3).vehicle.torque_limit)
    sitl = subprocess.Popen([sys.executable, '-m', 'fo_control_ros.cli', 'sitl', '--port', '0', '--remote',
                             f'127.0.0.1:{port}', '--status', '0'], stdout=subprocess.DEVNULL)
    lat, cpu = [], []
    state = {'on': False}

    def on_attitude(s):
        if not state['on']:
            return
        if controller is None:
            u = ZERO
        else:
            u = controller.step(s.time_boot_ms / 1000.0, s.angles, s.euler_rates, np.zeros(6), np.zeros(3)).u
        b.send_output(u, s.time_boot_ms)
        lat.append(time.monotonic() - s.received)
        cpu.append(time.thread_time() - s.received_cpu)

    b = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}', torque_limit=torque_limit,
                                output_timeout=1.0, rt_priority=rt_priority), on_attitude=on_attitude).start()
    try:
        assert b.wait_heartbeat(30), 'no heartbeat from the SITL process'
        if rt_priority and not b.rt_active:
            print(f'    ({b.rt_error})')
        res = b.request_streams()
        assert all(r == 0 for r in res.values()), res
        b.start_streaming('controller')
        time.sleep(0.5)
        state['on'] = True
        time.sleep(seconds)
        state['on'] = False
        rate = len(lat) / seconds
    finally:
        b.close()
        sitl.terminate()
        sitl.wait(10)
    return np.array(lat) * 1e6, np.array(cpu) * 1e6, rate


def telemetry_datagrams(n, seed=0):
    d = link.dialect('px4')
    mav = d.MAVLink(None, 1, 1)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        k = i % 10
        f = [float(x) for x in rng.uniform(-1, 1, 13)]
        if k < 6:
            m = d.MAVLink_attitude_message(i, *f[:6])
        elif k < 8:
            m = d.MAVLink_attitude_quaternion_message(i, *f[:7], [0.0] * 4)
        elif k < 9:
            m = d.MAVLink_highres_imu_message(i, *f, 0x3F, 0)
        else:
            m = d.MAVLink_heartbeat_message(2, 12, 129, 6 << 16, 4, 3)
        out.append(bytes(m.pack(mav)))
    return out


def parse_throughput(frames, repeat=3):
    d = link.dialect('px4')
    best_raw = best_bridge = 0.0
    for _ in range(repeat):
        raw = d.MAVLink(None, 1, 191)
        raw.robust_parsing = True
        t = time.perf_counter()
        n = 0
        for f in frames:
            n += len(raw.parse_buffer(f) or ())
        best_raw = max(best_raw, n / (time.perf_counter() - t))
        mav = d.MAVLink(None, 1, 191)
        intake = link.Intake(mav, link.Counters(*link.INTAKE_COUNTERS), accept_systems={1})
        t = time.perf_counter()
        n = 0
        for f in frames:
            n += len(intake.feed(f))
        best_bridge = max(best_bridge, n / (time.perf_counter() - t))
        assert n == len(frames)
    return best_raw, best_bridge


SENDER = """
import socket, sys, time
port = int(sys.argv[1])
data = open(sys.argv[2], 'rb').read()
frames, i = [], 0
while i < len(data):
    n = int.from_bytes(data[i:i + 2], 'little'); frames.append(data[i + 2:i + 2 + n]); i += 2 + n
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
for k in range(0, len(frames), 50):
    for f in frames[k:k + 50]:
        s.sendto(f, ('127.0.0.1', port))
    time.sleep(0.0005)
"""


def udp_intake_rate(frames, tmpdir='/tmp'):
    """Frames/s the bridge's reader thread takes in from its socket, fed by another process."""
    port = free_udp_port()
    path = os.path.join(tmpdir, f'fo_mavlink_bench_{os.getpid()}.bin')
    with open(path, 'wb') as f:
        for fr in frames:
            f.write(len(fr).to_bytes(2, 'little') + fr)
    b = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}')).start()
    try:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-c', SENDER, str(port), path], check=True)
        t_send = time.perf_counter() - t0
        last, t_last = -1, time.perf_counter()
        while b.counters['datagrams'] != last:
            last, t_last = b.counters['datagrams'], time.perf_counter()
            time.sleep(0.05)
        taken = b.counters['frames_ok']
        return taken / (t_last - t0), taken, t_send
    finally:
        b.close()
        os.unlink(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=10.0, help='length of each latency run (s)')
    ap.add_argument('--frames', type=int, default=100_000)
    ap.add_argument('--flight', type=float, default=12.0, help='length of the real-time flight (s)')
    args = ap.parse_args()

    lat, cpu, rate = latency_run(args.seconds)
    print(f'bridge added latency, ATTITUDE at 250 Hz, pass-through controller ({len(lat)} samples, '
          f'{rate:.0f} setpoints/s):')
    print(f'    p50 {np.percentile(lat, 50):7.1f} us   p90 {np.percentile(lat, 90):7.1f} us   '
          f'p99 {np.percentile(lat, 99):7.1f} us   max {lat.max():7.1f} us   '
          f'(aim p99 <= 1000 us: {"met" if np.percentile(lat, 99) <= 1000 else "NOT met"})')
    print(f'    CPU time of that path (reader thread): p50 {np.percentile(cpu, 50):6.1f} us   '
          f'p99 {np.percentile(cpu, 99):6.1f} us   (wall - CPU = waiting for a core; load average now '
          f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)')
    lat3, cpu3, _ = latency_run(args.seconds, rt_priority=10)
    print('same, reader thread at SCHED_FIFO priority 10 (BridgeConfig.rt_priority):')
    print(f'    p50 {np.percentile(lat3, 50):7.1f} us   p90 {np.percentile(lat3, 90):7.1f} us   '
          f'p99 {np.percentile(lat3, 99):7.1f} us   max {lat3.max():7.1f} us   '
          f'(aim p99 <= 1000 us: {"met" if np.percentile(lat3, 99) <= 1000 else "NOT met"})')
    from fo_control_ros.control import make_controller
    lat2, cpu2, rate2 = latency_run(args.seconds, make_controller('asc', dt=1 / 250))
    print(f'same with the ASC controller in the loop ({len(lat2)} samples):')
    print(f'    p50 {np.percentile(lat2, 50):7.1f} us   p90 {np.percentile(lat2, 90):7.1f} us   '
          f'p99 {np.percentile(lat2, 99):7.1f} us   max {lat2.max():7.1f} us   '
          f'(CPU p50 {np.percentile(cpu2, 50):.1f} us, p99 {np.percentile(cpu2, 99):.1f} us)')

    from fo_control_ros.mavlink.flight import fly_loopback, run_offline
    from fo_control_ros.simulation.scenario import load_scenario
    sc = load_scenario('thesis_tracking').with_duration(args.flight)
    rt = fly_loopback(sc, make_controller('asc', dt=1 / 250), 'torque', 250.0, lockstep=False,
                      log=lambda *_: None, vehicle_process=True)
    off = run_offline(sc, make_controller('asc', dt=1 / 250), 'torque', 250.0)
    print(f'real-time loopback flight, torque mode, 250 Hz, {args.flight:g} s (RMS over t >= 5 s): '
          f'{rt.rms_error(5.0):.3e} rad vs offline {off.rms_error(5.0):.3e} rad, '
          f'ratio {rt.rms_error(5.0) / off.rms_error(5.0):.2f}; latency incl. controller p50 '
          f'{np.percentile(rt.latency, 50) * 1e6:.0f} us p99 {np.percentile(rt.latency, 99) * 1e6:.0f} us')

    frames = telemetry_datagrams(args.frames)
    raw, bridge = parse_throughput(frames)
    print(f'parse throughput ({len(frames)} telemetry datagrams, one frame each):')
    print(f'    raw pymavlink parse_buffer   {raw:10.0f} frames/s')
    print(f'    bridge intake (parse+checks) {bridge:10.0f} frames/s   ratio bridge/raw {bridge / raw:.2f}')
    udp, taken, _ = udp_intake_rate(frames)
    print(f'    bridge over UDP from another process (socket -> intake -> handlers) {udp:10.0f} frames/s '
          f'({taken} of {len(frames)} taken in; UDP drops what a busy reader cannot drain)')


if __name__ == '__main__':
    main()
