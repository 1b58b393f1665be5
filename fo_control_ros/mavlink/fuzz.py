"""Hostile MAVLink input for robustness tests and benchmarks: one bad frame per datagram.

Kinds: 'random' (random bytes, random length), 'bad_crc' (a valid frame with a checksum byte
flipped), 'truncated' (a valid frame cut short), 'wrong_sysid' (a valid, finite frame from or to
a system the receiver must ignore), 'nan' (a valid frame whose float fields hold NaN or Inf).
Deterministic for a given seed.
"""
import math

import numpy as np

from . import link

KINDS = ('random', 'bad_crc', 'truncated', 'wrong_sysid', 'nan')


class _Sink:
    def write(self, buf):
        pass


def _packer(sysid, compid, flavour='px4'):
    d = link.dialect(flavour)
    return d, d.MAVLink(_Sink(), sysid, compid)


def _pack(mav, msg) -> bytes:
    return bytes(msg.pack(mav))


def _bad_floats(rng, n):
    vals = np.array([math.nan, math.inf, -math.inf])
    out = rng.uniform(-1, 1, n)
    k = rng.integers(1, n + 1)
    out[rng.choice(n, k, replace=False)] = vals[rng.integers(0, 3, k)]
    return [float(x) for x in out]


def at_bridge(n, seed=0, target_system=1, target_component=1):
    """Frames aimed at a bridge whose autopilot is target_system: telemetry-shaped."""
    rng = np.random.default_rng(seed)
    d, good = _packer(target_system, target_component)
    _, foreign = _packer(0, 0)

    def valid(mav, bad=False):
        which = int(rng.integers(0, 3))
        n = (6, 11, 13)[which]
        f = _bad_floats(rng, n) if bad else [float(x) for x in rng.uniform(-0.5, 0.5, n)]
        if which == 0:
            return _pack(mav, d.MAVLink_attitude_message(int(rng.integers(0, 2**31)), *f))
        if which == 1:
            return _pack(mav, d.MAVLink_attitude_quaternion_message(int(rng.integers(0, 2**31)), *f[:7], f[7:11]))
        return _pack(mav, d.MAVLink_highres_imu_message(int(rng.integers(0, 2**60)), *f, 0x3F, 0))

    def wrong():
        foreign.srcSystem = int(rng.choice([s for s in range(1, 256) if s != target_system]))
        foreign.srcComponent = int(rng.integers(0, 256))
        return valid(foreign)

    return _generate(n, rng, lambda: valid(good), wrong, lambda: valid(good, bad=True))


def at_vehicle(n, seed=0, vehicle_system=1, vehicle_component=1, sender_system=255):
    """Frames aimed at a vehicle (sysid vehicle_system): setpoints and commands."""
    rng = np.random.default_rng(seed)
    d, mav = _packer(sender_system, 190)

    def msg(ts, tc, bad=False):
        which = int(rng.integers(0, 3))
        n = (8, 8, 6)[which]
        f = _bad_floats(rng, n) if bad else [float(x) for x in rng.uniform(-0.5, 0.5, n)]
        if which == 0:
            return _pack(mav, d.MAVLink_set_attitude_target_message(
                int(rng.integers(0, 2**31)), ts, tc, 0x80, f[:4], *f[4:7], f[7]))
        if which == 1:
            return _pack(mav, d.MAVLink_set_actuator_control_target_message(
                int(rng.integers(0, 2**60)), 0, ts, tc, f))
        return _pack(mav, d.MAVLink_command_long_message(ts, tc, d.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, *f))

    def valid():
        return msg(vehicle_system, vehicle_component)

    def wrong():
        return msg(int(rng.choice([s for s in range(1, 256) if s != vehicle_system])), vehicle_component)

    return _generate(n, rng, valid, wrong, lambda: msg(vehicle_system, vehicle_component, bad=True))


def _generate(n, rng, valid, wrong, nan, pool=500):
    """n datagrams, kinds in turn; returns (list of bytes, list of kind names). Packing is the slow
    part, so valid, foreign and NaN frames come from pools of `pool` frames each; the corruption
    (flipped checksum byte, cut point, random bytes) is drawn per datagram."""
    valid_pool = [valid() for _ in range(pool)]
    wrong_pool = [wrong() for _ in range(pool)]
    nan_pool = [nan() for _ in range(pool)]
    pick = rng.integers(0, pool, n)
    lens = rng.integers(1, 300, n)
    noise = rng.integers(0, 256, int(lens.sum()), dtype=np.uint8).tobytes()
    flips = rng.integers(1, 256, n)
    cut = rng.random(n)
    frames, kinds, pos = [], [], 0
    for i in range(n):
        kind = KINDS[i % len(KINDS)]
        if kind == 'random':
            buf = noise[pos:pos + lens[i]]
            pos += lens[i]
        elif kind == 'bad_crc':
            b = bytearray(valid_pool[pick[i]])
            b[-1 - (i // len(KINDS)) % 2] ^= int(flips[i])
            buf = bytes(b)
        elif kind == 'truncated':
            b = valid_pool[pick[i]]
            buf = b[:1 + int(cut[i] * (len(b) - 1))]
        elif kind == 'wrong_sysid':
            buf = wrong_pool[pick[i]]
        else:
            buf = nan_pool[pick[i]]
        frames.append(buf)
        kinds.append(kind)
    return frames, kinds
