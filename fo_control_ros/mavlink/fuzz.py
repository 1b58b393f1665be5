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
            return _pack(mav,
                         d.MAVLink_attitude_quaternion_message(int(rng.integers(0, 2**31)),
                                                               *f[:7], f[7:11]))
        return _pack(mav, d.MAVLink_highres_imu_message(int(rng.integers(0, 2**60)), *f, 0x3F, 0))

    def wrong():
        foreign.srcSystem = int(rng.choice([s for s in range(1, 256) if s != target_system]))
        foreign.srcComponent = int(rng.integers(0, 256))
        return valid(foreign)

    return _generate(n, rng, lambda: valid(good), wrong, lambda: valid(good, bad=True))


# Commands a vehicle acts on, with params that make sense for each (then fuzzed).
_COMMANDS = ((400, (1.0, 0.0)),                 # MAV_CMD_COMPONENT_ARM_DISARM arm
             (400, (0.0, 0.0)),                 # disarm
             (176, (1.0, 3.0, 0.0)),            # MAV_CMD_DO_SET_MODE POSCTL
             (511, (30.0, 20000.0)),            # MAV_CMD_SET_MESSAGE_INTERVAL ATTITUDE 50 Hz
             (510, (30.0,)),                    # MAV_CMD_GET_MESSAGE_INTERVAL
             (512, (242.0,)),                   # MAV_CMD_REQUEST_MESSAGE HOME_POSITION
             (512, (148.0,)),                   # REQUEST_MESSAGE AUTOPILOT_VERSION
             (21, (0.0, 0.0, 0.0, 0.0)),        # MAV_CMD_NAV_LAND
             (22, (0.0, 0.0, 0.0, 0.0)))        # MAV_CMD_NAV_TAKEOFF

VEHICLE_MESSAGES = ('SET_ATTITUDE_TARGET', 'SET_ACTUATOR_CONTROL_TARGET', 'COMMAND_LONG',
                    'COMMAND_INT',
                    'PARAM_SET', 'MISSION_ITEM_INT')


def at_vehicle(n, seed=0, vehicle_system=1, vehicle_component=1, sender_system=255):
    """Frames aimed at a vehicle (sysid vehicle_system): setpoints, commands (COMMAND_LONG and
    COMMAND_INT), PARAM_SET and MISSION_ITEM_INT. In 'nan' frames NaN/Inf replace a random,
    non-empty subset of the message's float fields, so every float field of every message is
    hit."""
    rng = np.random.default_rng(seed)
    d, mav = _packer(sender_system, 190)

    def fl(k, bad):
        return _bad_floats(rng, k) if bad else [float(x) for x in rng.uniform(-0.5, 0.5, k)]

    def cmd_params(bad):
        cmd, base = _COMMANDS[int(rng.integers(0, len(_COMMANDS)))]
        p = list(base) + [0.0] * (7 - len(base))
        if bad:
            mask = _bad_floats(rng, 7)
            p = [m if not math.isfinite(m) else x for x, m in zip(p, mask)]
        return cmd, p

    def msg(ts, tc, bad=False):
        which = VEHICLE_MESSAGES[int(rng.integers(0, len(VEHICLE_MESSAGES)))]
        if which == 'SET_ATTITUDE_TARGET':
            f = fl(8, bad)
            return _pack(mav, d.MAVLink_set_attitude_target_message(
                int(rng.integers(0, 2**31)), ts, tc, 0x80, f[:4], *f[4:7], f[7]))
        if which == 'SET_ACTUATOR_CONTROL_TARGET':
            return _pack(mav, d.MAVLink_set_actuator_control_target_message(
                int(rng.integers(0, 2**60)), 0, ts, tc, fl(8, bad)))
        if which == 'COMMAND_LONG':
            cmd, p = cmd_params(bad)
            return _pack(mav, d.MAVLink_command_long_message(ts, tc, cmd, 0, *p))
        if which == 'COMMAND_INT':
            cmd, p = cmd_params(False)
            f = [p[0], p[1], p[2], p[3], p[6]]
            if bad:
                f = [m if not math.isfinite(m) else x for x, m in zip(f, _bad_floats(rng, 5))]
            return _pack(mav,
                         d.MAVLink_command_int_message(ts, tc, 0, cmd, 0, 0, *f[:4], 0, 0, f[4]))
        if which == 'PARAM_SET':
            return _pack(mav,
                         d.MAVLink_param_set_message(ts, tc, b'MC_ROLL_P', fl(1, bad)[0] + 6.0, 9))
        f = fl(5, bad)
        return _pack(mav,
                     d.MAVLink_mission_item_int_message(ts, tc, 0, 6, 16, 0, 1, *f[:4], 473977420,
                                                             85455940, f[4], 0))

    def valid():
        return msg(vehicle_system, vehicle_component)

    def wrong():
        return msg(int(rng.choice([s for s in range(1, 256) if s != vehicle_system])),
                   vehicle_component)

    return _generate(n, rng, valid, wrong,
                     lambda: msg(vehicle_system, vehicle_component, bad=True))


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
