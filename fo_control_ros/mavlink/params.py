"""The SITL vehicle's parameter table, served over the MAVLink parameter protocol.

Names as the autopilots name them: PX4 (MC_ROLLRATE_P, MC_RR_INT_LIM, MC_ROLL_P, MC_ROLLRATE_MAX,
COM_OF_LOSS_T, ...) or ArduPilot (ATC_RAT_RLL_P, ATC_RAT_RLL_IMAX, ATC_ANG_RLL_P, ATC_RATE_R_MAX,
GUID_TIMEOUT, ...). Units as the autopilots use them, too: rate-loop gains act on a torque
normalised by the vehicle's torque limit (PX4 and ArduPilot both output a normalised -1..1
command), so a parameter value v maps to the vehicle's physical gain (angular acceleration per
unit error, see ratecontrol.py) as  k = v * torque_limit / inertia  per axis; rate limits are in
deg/s; attitude P in 1/s; timeouts in s.

Encoding of integer parameters in the float `param_value` field: PX4 copies the bytes
(MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), ArduPilot casts the value (PARAM_ENCODE_C_CAST).
"""
import math
import struct
from dataclasses import dataclass

import numpy as np

REAL32 = 9    # MAV_PARAM_TYPE_REAL32
INT32 = 6     # MAV_PARAM_TYPE_INT32
INT16 = 4     # MAV_PARAM_TYPE_INT16
# MAV_PARAM_TYPE -> struct code of the integer types (UINT8 .. INT32)
_INT_CODES = {1: 'B', 2: 'b', 3: 'H', 4: 'h', 5: 'I', 6: 'i'}


def encode_value(value, ptype: int, bytewise: bool) -> float:
    """The float that carries `value` of MAV_PARAM_TYPE `ptype` in param_value: REAL32 as is;
    integers byte-wise (PX4: the integer's bytes, zero-padded, read as a float) or cast
    (ArduPilot). Raises ValueError for a value the type cannot hold."""
    ptype = int(ptype)
    if ptype == REAL32:
        return float(value)
    code = _INT_CODES.get(ptype)
    if code is None:
        raise ValueError(f'parameter type {ptype} not supported (REAL32 or UINT8..INT32)')
    if not math.isfinite(float(value)) or float(value) != int(value):
        raise ValueError(f'integer parameter (type {ptype}): {value!r} is not an integer')
    try:
        raw = struct.pack('<' + code, int(value))
    except struct.error:
        raise ValueError(f'{value!r} does not fit parameter type {ptype}') from None
    if not bytewise:
        return float(int(value))
    return struct.unpack('<f', raw.ljust(4, b'\0'))[0]


def decode_value(raw: float, ptype: int, bytewise: bool):
    """Inverse of encode_value: float for REAL32, int for the integer types."""
    ptype = int(ptype)
    if ptype == REAL32:
        return float(raw)
    code = _INT_CODES.get(ptype)
    if code is None:
        raise ValueError(f'parameter type {ptype} not supported (REAL32 or UINT8..INT32)')
    if bytewise:
        b = struct.pack('<f', raw)[:struct.calcsize(code)]
        return struct.unpack('<' + code, b)[0]
    if not math.isfinite(raw) or raw != int(raw):
        raise ValueError(f'integer parameter (type {ptype}): got {raw!r}')
    return int(raw)

_AXES_PX4 = (('ROLLRATE', 'RR'), ('PITCHRATE', 'PR'), ('YAWRATE', 'YR'))
_AXES_APM = ('RLL', 'PIT', 'YAW')


@dataclass
class Param:
    name: str
    ptype: int
    lo: float
    hi: float
    get: object        # () -> value in parameter units
    set: object        # (value) -> None
    doc: str = ''


class ParamTable:
    """Typed, range-checked parameters bound to a vehicle's rate controller and config."""

    def __init__(self, vehicle):
        self.v = vehicle
        self.flavour = vehicle.flavour
        self.params = self._build()
        self.index = {p.name: i for i, p in enumerate(self.params)}

    # ------------------------------------------------------------ table
    def _build(self):
        v = self.v
        J = np.diag(np.asarray(v.vehicle.inertia, float))
        tl = np.asarray(v.vehicle.torque_limit, float)
        norm = J / tl            # physical gain -> normalised-torque gain
        rc = v.rate_ctl

        def gain(field, axis, lo, hi, doc):
            def get():
                return float(getattr(rc.g, field)[axis] * norm[axis])

            def put(val):
                vals = list(getattr(rc.g, field))
                vals[axis] = float(val) / norm[axis]
                rc.set_gains(**{field: tuple(vals)})
            return lo, hi, get, put, doc

        def plain(field, axis, scale, lo, hi, doc):
            def get():
                return float(getattr(rc.g, field)[axis] * scale)

            def put(val):
                vals = list(getattr(rc.g, field))
                vals[axis] = float(val) / scale
                rc.set_gains(**{field: tuple(vals)})
            return lo, hi, get, put, doc

        def cfg(field, lo, hi, doc):
            return (lo, hi, lambda: float(getattr(v.cfg, field)),
                    lambda val: setattr(v.cfg, field, float(val)), doc)

        sysid = v.cfg.sysid

        def sysid_entry():
            return (float(sysid), float(sysid), lambda: sysid, lambda val: None,
                    'MAVLink system id (fixed at start)')

        deg = 180.0 / math.pi
        rows = []
        if self.flavour == 'px4':
            for ax, (long, short) in enumerate(_AXES_PX4):
                rows += [(f'MC_{long}_P', REAL32,
                          gain('p', ax, 0.0, 5.0, 'rate P (normalised torque per rad/s)')),
                         (f'MC_{long}_I', REAL32,
                          gain('i', ax, 0.0, 20.0, 'rate I (normalised torque per rad)')),
                         (f'MC_{long}_D', REAL32,
                          gain('d', ax, 0.0, 1.0, 'rate D (normalised torque per rad/s^2)')),
                         (f'MC_{long}_FF', REAL32, gain('ff', ax, 0.0, 5.0, 'rate feed-forward')),
                         (f'MC_{short}_INT_LIM', REAL32,
                          gain('i_limit', ax, 0.0, 5.0, 'rate integrator limit'))]
            for ax, n in enumerate(('ROLL', 'PITCH', 'YAW')):
                rows.append((f'MC_{n}_P', REAL32,
                             plain('att_p', ax, 1.0, 0.0, 20.0, 'attitude P (1/s)')))
            for ax, long in enumerate(('ROLLRATE', 'PITCHRATE', 'YAWRATE')):
                rows.append((f'MC_{long}_MAX', REAL32,
                             plain('max_rate', ax, deg, 1.0, 1800.0, 'max body rate (deg/s)')))
            rows.append(('COM_OF_LOSS_T', REAL32, cfg('setpoint_timeout', 0.01, 60.0,
                                                      'offboard setpoint loss timeout (s)')))
            rows.append(('MAV_SYS_ID', INT32, sysid_entry()))
            rows.append(('MIS_TAKEOFF_ALT', REAL32, cfg('takeoff_alt', 0.5, 100.0,
                                                        'take-off altitude above home (m)')))
            rows.append(('MPC_THR_HOVER', REAL32, cfg('hover_thrust', 0.1, 0.8,
                                                      'hover thrust (the attitude-only plant '
                                                      'does not use it)')))
        else:
            for ax, n in enumerate(_AXES_APM):
                rows += [(f'ATC_RAT_{n}_P', REAL32,
                          gain('p', ax, 0.0, 5.0, 'rate P (normalised output per rad/s)')),
                         (f'ATC_RAT_{n}_I', REAL32,
                          gain('i', ax, 0.0, 20.0, 'rate I (normalised output per rad)')),
                         (f'ATC_RAT_{n}_D', REAL32, gain('d', ax, 0.0, 1.0, 'rate D')),
                         (f'ATC_RAT_{n}_FF', REAL32,
                          gain('ff', ax, 0.0, 5.0, 'rate feed-forward')),
                         (f'ATC_RAT_{n}_IMAX', REAL32,
                          gain('i_limit', ax, 0.0, 5.0, 'rate integrator limit'))]
            for ax, n in enumerate(_AXES_APM):
                rows.append((f'ATC_ANG_{n}_P', REAL32,
                             plain('att_p', ax, 1.0, 0.0, 20.0, 'attitude P (1/s)')))
            for ax, n in enumerate('RPY'):
                rows.append((f'ATC_RATE_{n}_MAX', REAL32, plain('max_rate', ax, deg, 1.0, 1800.0,
                                                                 'max body rate (deg/s)')))
            rows.append(('GUID_TIMEOUT', REAL32, cfg('setpoint_timeout', 0.01, 60.0,
                                                     'guided attitude target timeout (s)')))
            rows.append(('SYSID_THISMAV', INT16, sysid_entry()))
            rows.append(('MOT_THST_HOVER', REAL32, cfg('hover_thrust', 0.125, 0.6875,
                                                       'hover throttle (not used by the plant)')))
            rows.append(('GUID_OPTIONS', INT32, (0.0, 255.0, lambda: int(v.cfg.guid_options),
                                                 lambda val: setattr(v.cfg, 'guid_options',
                                                                     int(val)),
                                                 'guided options bit mask (bit 3: thrust as '
                                                 'throttle)')))
        return [Param(name, ptype, lo, hi, get, put, doc)
                for name, ptype, (lo, hi, get, put, doc) in rows]

    # ------------------------------------------------------------ encoding
    def encode(self, p: Param) -> float:
        """The float carried in PARAM_VALUE.param_value for p's current value."""
        return encode_value(p.get(), p.ptype, self.flavour == 'px4')

    def decode(self, p: Param, raw: float):
        try:
            return decode_value(raw, p.ptype, self.flavour == 'px4')
        except ValueError as exc:
            raise ValueError(f'{p.name}: {exc}') from None

    # ------------------------------------------------------------ access
    def lookup(self, name: str = '', index: int = -1):
        """(index, Param) by index (>= 0) or by name; None if there is no such parameter."""
        if index is not None and index >= 0:
            return (index, self.params[index]) if index < len(self.params) else None
        i = self.index.get(name)
        return None if i is None else (i, self.params[i])

    def set(self, name: str, raw: float, ptype: int):
        """Set from a PARAM_SET; returns (index, Param). Raises ValueError naming what was wrong
        (unknown name, wrong type, not finite, out of range); nothing changes then."""
        hit = self.lookup(name)
        if hit is None:
            raise ValueError(f'unknown parameter {name!r}')
        i, p = hit
        if int(ptype) != p.ptype:
            raise ValueError(f'{name}: type {int(ptype)} sent, parameter is type {p.ptype}')
        val = self.decode(p, raw)
        if not (isinstance(val, int) or math.isfinite(val)):
            raise ValueError(f'{name}: value {val!r} is not finite')
        if not (p.lo <= val <= p.hi):
            raise ValueError(f'{name}: {val:g} outside [{p.lo:g}, {p.hi:g}]')
        p.set(val)
        return i, p
