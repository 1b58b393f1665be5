"""1e6 fuzzed frames at the SITL vehicle over real UDP (127.0.0.1), NaN/Inf in every float field
of every message it acts on (setpoints, COMMAND_LONG/INT, PARAM_SET, MISSION_ITEM_INT), plus random
bytes, bad CRCs, truncated frames and frames for other systems (fuzz.at_vehicle).

Checks, and prints: the vehicle thread is alive; every datagram is accounted for, either obeyed
as the MAVLink spec says (NaN in an unused command param / mission item param; a NaN PARAM_SET
refused with a PARAM_VALUE) or counted with a reason (bad_crc, truncated, nan_rejected, wrong_target,
...); no setpoint from a fuzzed frame reached the plant; the plant state is finite; the vehicle
still answers a command afterwards. Throughput in datagrams/s.

    python benchmarks/mavlink_fuzz.py [--frames 1000000] [--chunk 100000]
"""
import argparse
import os
import socket
import sys
import time

os.environ['MAVLINK20'] = '1'

import numpy as np  # noqa: E402

from fo_control_ros.mavlink import fuzz, link  # noqa: E402
from fo_control_ros.mavlink.vehicle import NAN_ALLOWED, SitlVehicle, VehicleConfig, _finite_except  # noqa: E402
from fo_control_ros.models.plant import AttitudePlant  # noqa: E402

D = link.dialect('px4')


def blast(port, frames, counter, base, batch=500, timeout=600.0):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t_end = time.monotonic() + timeout
    try:
        for i in range(0, len(frames), batch):
            for f in frames[i:i + batch]:
                s.sendto(f, ('127.0.0.1', port))
            while counter() < base + min(i + batch, len(frames)):
                if time.monotonic() > t_end:
                    raise RuntimeError(f'vehicle took {counter() - base} of {i + batch} datagrams')
                time.sleep(0.0005)
    finally:
        s.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--frames', type=int, default=1_000_000)
    ap.add_argument('--chunk', type=int, default=100_000, help='frames generated and sent per chunk')
    args = ap.parse_args()
    plant = AttitudePlant('iris', 1e-3)
    v = SitlVehicle(plant, VehicleConfig()).start()
    parser = D.MAVLink(None)
    kinds_total = {k: 0 for k in fuzz.KINDS}
    obeyed = obeyed_cmds = 0
    sent = 0
    t0 = time.monotonic()
    base = v.counters.snapshot()
    try:
        seed = 0
        while sent < args.frames:
            n = min(args.chunk, args.frames - sent)
            frames, kinds = fuzz.at_vehicle(n, seed=seed)
            seed += 1
            for f, k in zip(frames, kinds):
                kinds_total[k] += 1
                if k == 'nan':
                    m = parser.parse_char(f)
                    allowed = NAN_ALLOWED.get(m.get_type())
                    if allowed and _finite_except(m, allowed):
                        obeyed += 1
                        obeyed_cmds += m.get_type() in ('COMMAND_LONG', 'COMMAND_INT')
            blast(v.port, frames, lambda: v.counters['datagrams'], base['datagrams'] + sent)
            sent += n
            print(f'{sent} frames, {sent / (time.monotonic() - t0):.0f}/s', flush=True)
        wall = time.monotonic() - t0
        c = {k: v.counters[k] - base.get(k, 0) for k in v.counters.snapshot()}
        alive = v._thread.is_alive()
        st = v.state()
        arm_ok = _arm_answered(v.port)
    finally:
        v.stop()
    checks = {
        'vehicle thread alive': alive,
        'every datagram received': c['datagrams'] == args.frames,
        'accounted: counted bad + wrong target + obeyed == sent':
            c['bad_datagrams'] + c['wrong_target'] + obeyed == args.frames,
        'NaN frames: obeyed per spec + rejected == NaN frames':
            c['nan_unused'] == obeyed and c['nan_rejected'] == kinds_total['nan'] - obeyed,
        'foreign frames counted': c['wrong_target'] == kinds_total['wrong_sysid'],
        'no fuzzed setpoint reached the plant': c['setpoints_torque'] + c['setpoints_rate'] + c['setpoints_attitude'] == 0,
        'every obeyed command answered': c['commands'] == obeyed_cmds,
        'plant finite': bool(np.all(np.isfinite(st['angles'])) and np.all(np.isfinite(st['body_rates']))),
        'no handler errors': c['handler_errors'] == 0,
        'still answers ARM afterwards': arm_ok,
    }
    print(f'\n{args.frames} datagrams in {wall:.1f} s ({args.frames / wall:.0f}/s); kinds {kinds_total}')
    print('counters: ' + ', '.join(f'{k} {c[k]}' for k in (
        'bad_datagrams', 'bad_crc', 'truncated', 'bad_prefix', 'bad_length', 'malformed', 'unknown_msg',
        'nan_rejected', 'nan_unused', 'wrong_target', 'commands', 'command_invalid', 'param_rejected',
        'mission_errors', 'handler_errors')))
    for k, ok in checks.items():
        print(f'  {"ok  " if ok else "FAIL"} {k}')
    return 0 if all(checks.values()) else 1


def _arm_answered(port):
    from pymavlink import mavutil
    c = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=255, source_component=190,
                                   dialect='common')
    try:
        c.mav.heartbeat_send(D.MAV_TYPE_GCS, D.MAV_AUTOPILOT_INVALID, 0, 0, D.MAV_STATE_ACTIVE)
        t_end = time.monotonic() + 10
        while time.monotonic() < t_end:
            c.mav.command_long_send(1, 1, D.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            m = c.recv_match(type='COMMAND_ACK', blocking=True, timeout=0.5)
            if m is not None and m.command == D.MAV_CMD_COMPONENT_ARM_DISARM:
                return m.result == D.MAV_RESULT_ACCEPTED
        return False
    finally:
        c.close()


if __name__ == '__main__':
    sys.exit(main())
