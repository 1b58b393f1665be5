"""Pieces shared by the bridge and the SITL vehicle: dialects, counters, signing, frame intake.

Frame intake is where hostile input stops: every frame a link receives goes through
`Intake.feed()`, which drops and counts malformed frames (bad prefix, CRC, length, truncation),
unknown messages, unsigned or badly signed frames (when a key is set), frames from other systems
and frames carrying NaN/Inf in any float field. Only what survives reaches the vehicle state, the
plant or a ROS topic.
"""
import collections
import hashlib
import hmac
import math
import os
import struct
import time
import types

import fo_control_ros.mavlink  # noqa: F401  (sets MAVLINK20 before pymavlink loads)
from pymavlink.dialects.v20 import ardupilotmega as _apm
from pymavlink.dialects.v20 import common as _common

FLAVOURS = ('px4', 'ardupilot')

# PX4 custom_mode layout: main mode in bits 16..23, sub mode in bits 24..31.
PX4_MAIN_MANUAL = 1
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_OFFBOARD = 6
PX4_MAIN_STABILIZED = 7
PX4_SUB_AUTO_TAKEOFF = 2
PX4_SUB_AUTO_LOITER = 3
PX4_SUB_AUTO_RTL = 5
PX4_SUB_AUTO_LAND = 6
_PX4_AUTO_SUBS = {1: 'READY', 2: 'TAKEOFF', 3: 'LOITER', 4: 'MISSION', 5: 'RTL', 6: 'LAND',
                  8: 'FOLLOW_TARGET',
                  9: 'PRECLAND'}
# ArduPilot copter mode numbers.
APM_STABILIZE = 0
APM_GUIDED = 4
APM_LOITER = 5
APM_LAND = 9
APM_GUIDED_NOGPS = 20

# MAVLink epoch for signing timestamps: 1 Jan 2015, units of 10 us.
_SIGNING_EPOCH = 1420070400


def dialect(flavour: str = 'px4'):
    """The pymavlink v2 dialect module for a flavour (ArduPilot needs ardupilotmega)."""
    if flavour not in FLAVOURS:
        raise ValueError(f'flavour must be one of {FLAVOURS}, got {flavour!r}')
    return _apm if flavour == 'ardupilot' else _common


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (int(main) << 16) | (int(sub) << 24)


def px4_main_mode(custom_mode: int) -> int:
    return (int(custom_mode) >> 16) & 0xFF


def mode_name(flavour: str, custom_mode: int) -> str:
    if flavour == 'ardupilot':
        from pymavlink import mavutil      # ArduCopter's mode table (LAND, RTL, BRAKE, ...)
        return mavutil.mode_mapping_acm.get(int(custom_mode), f'MODE_{int(custom_mode)}')
    main = px4_main_mode(custom_mode)
    sub = (int(custom_mode) >> 24) & 0xFF
    names = {PX4_MAIN_MANUAL: 'MANUAL', 2: 'ALTCTL', PX4_MAIN_POSCTL: 'POSCTL',
             PX4_MAIN_AUTO: 'AUTO',
             5: 'ACRO', PX4_MAIN_OFFBOARD: 'OFFBOARD', PX4_MAIN_STABILIZED: 'STABILIZED'}
    name = names.get(main, f'MAIN_{main}')
    if main == PX4_MAIN_AUTO and sub in _PX4_AUTO_SUBS:
        name = 'AUTO.' + _PX4_AUTO_SUBS[sub]
    return name


def is_offboard(flavour: str, custom_mode: int) -> bool:
    if flavour == 'ardupilot':
        return int(custom_mode) in (APM_GUIDED, APM_GUIDED_NOGPS)
    return px4_main_mode(custom_mode) == PX4_MAIN_OFFBOARD


def load_signing_key(path: str) -> bytes:
    """32-byte secret key from a file: 32 raw bytes, 64 hex digits, or a passphrase (SHA-256 of
    its text, as MAVProxy's `signing setup` does). The key itself is never logged."""
    if not path:
        raise ValueError('signing_key_file: empty path')
    if not os.path.isfile(path):
        raise FileNotFoundError(f'signing_key_file: no such file: {path}')
    data = open(path, 'rb').read()
    if len(data) == 32:
        return data
    text = data.strip()
    if not text:
        raise ValueError(f'signing_key_file {path}: file is empty')
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode('ascii'))
        except (ValueError, UnicodeDecodeError):
            pass
    return hashlib.sha256(text).digest()


def key_fingerprint(key: bytes) -> str:
    """A short, non-reversible id of a key for diagnostics (never the key)."""
    return hashlib.sha256(b'fo-control-key-id' + key).hexdigest()[:8]


def setup_signing(mav, key: bytes | None, link_id: int = 0) -> None:
    """Sign outgoing frames and reject unsigned/badly signed incoming ones (no allow-all
    callback)."""
    if key is None:
        return
    if len(key) != 32:
        raise ValueError(f'signing key must be 32 bytes, got {len(key)}')
    mav.signing.secret_key = key
    mav.signing.link_id = int(link_id) & 0xFF
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = int((time.time() - _SIGNING_EPOCH) * 100_000)
    mav.signing.allow_unsigned_callback = None  # None: pymavlink rejects every unsigned frame
    verify_before_advance(mav)


_SIG_TS = struct.Struct('<IH')


def signature_valid(key: bytes, msgbuf) -> bool:
    """True if the 6-byte signature at the end of a signed MAVLink 2 frame matches the key: the
    first 6 bytes of SHA-256(key + frame up to and including the timestamp), as in the MAVLink
    spec."""
    return hmac.compare_digest(hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6],
                               bytes(msgbuf[-6:]))


def verify_before_advance(mav) -> None:
    """Make `mav` verify a signature before it lets the frame move its stream timestamp.

    pymavlink's check_signature stores the frame's timestamp for its (link id, system, component)
    stream before it compares the signature, so one forged frame with a timestamp near 2^48
    claiming a genuine stream makes every later genuine frame of that stream look like a replay.
    Here the signature is checked first; only a genuine frame goes on to pymavlink's own check,
    which then rejects replays (timestamp not newer than the stream's) and advances the stream.
    Each refusal leaves its reason ('bad_signature' or 'replay') in `mav.signature_faults`, in
    frame order, for the intake to count."""
    if getattr(mav, 'signature_faults', None) is not None:
        return
    original = type(mav).check_signature
    mav.signature_faults = collections.deque(maxlen=4096)

    def check_signature(self, msgbuf, src_system, src_component):
        if not signature_valid(self.signing.secret_key, msgbuf):
            self.signature_faults.append('bad_signature')
            return False
        if not original(self, msgbuf, src_system, src_component):
            self.signature_faults.append('replay')   # genuine but old: replayed or reordered
            return False
        return True

    mav.check_signature = types.MethodType(check_signature, mav)


class Counters:
    """Named event counters. Each counter is bumped from one thread (the intake ones from the
    reader thread only), so a plain dict update under the GIL is exact and costs no lock on the
    per-frame path; readers take snapshots."""

    def __init__(self, *names):
        self._c = {n: 0 for n in names}

    def inc(self, name: str, n: int = 1) -> None:
        c = self._c
        c[name] = c.get(name, 0) + n

    def __getitem__(self, name):
        return self._c.get(name, 0)

    def snapshot(self) -> dict:
        return dict(self._c)


INTAKE_COUNTERS = ('frames_ok', 'datagrams', 'bad_datagrams', 'bad_prefix', 'bad_crc',
                   'bad_length',
                   'truncated', 'malformed', 'unknown_msg', 'unsigned_rejected', 'bad_signature',
                   'replay', 'foreign_system', 'nan_rejected')


def message_finite(msg) -> bool:
    """True if every float field (and float array element) of a decoded message is finite."""
    for name in msg._fieldnames:
        v = getattr(msg, name)
        if isinstance(v, float):
            if not math.isfinite(v):
                return False
        elif isinstance(v, list):
            for x in v:
                if isinstance(x, float) and not math.isfinite(x):
                    return False
    return True


class Intake:
    """Parse received bytes into accepted messages, dropping and counting everything else.

    `per_datagram=True` (UDP): a frame never spans datagrams, so bytes left in the parser at the
    end of a datagram are a truncated frame: counted and discarded, so the next datagram parses
    clean. Streams (TCP, serial) keep the parser state across reads.
    """

    def __init__(self, mav, counters: Counters, accept_systems=None):
        self.mav = mav
        self.mav.robust_parsing = True
        self.counters = counters
        # Systems whose frames are acted on (None: any). Others are dropped and counted.
        self.accept_systems = None if accept_systems is None else set(accept_systems)

    def feed(self, data: bytes, per_datagram: bool = True) -> list:
        c = self.counters
        c.inc('datagrams')
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink raises assorted errors on hostile input
            msgs = []
            c.inc('malformed')
            self._reset_parser()
            c.inc('bad_datagrams')
            return []
        bad = False
        out = []
        for m in msgs:
            kind = self._classify(m)
            if kind is None:
                out.append(m)
            else:
                c.inc(kind)
                bad = True
        if per_datagram and self.mav.buf_len() > 0:
            c.inc('truncated')
            self._reset_parser()
            bad = True
        faults = getattr(self.mav, 'signature_faults', None)
        if faults:
            faults.clear()   # one datagram's reasons never carry over to the next
        if out:
            c.inc('frames_ok', len(out))
        if bad:
            c.inc('bad_datagrams')
        return out

    def _reset_parser(self):
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = 6 + 2  # HEADER_LEN_V1 + 2, pymavlink's initial state

    def _classify(self, m):
        t = m.get_type()
        if t == 'BAD_DATA':
            reason = str(m.reason)
            if 'signature' in reason:
                data = m.data
                signed = len(data) > 2 and data[0] == 0xFD and (data[2] & 0x01)
                if not signed:
                    return 'unsigned_rejected'
                faults = getattr(self.mav, 'signature_faults', None)
                return faults.popleft() if faults else 'bad_signature'
            if 'CRC' in reason:
                return 'bad_crc'
            if 'prefix' in reason:
                return 'bad_prefix'
            if 'length' in reason:
                return 'bad_length'
            return 'malformed'
        if t.startswith('UNKNOWN'):
            return 'unknown_msg'
        if self.accept_systems is not None and m.get_srcSystem() not in self.accept_systems:
            return 'foreign_system'
        if not message_finite(m):
            return 'nan_rejected'
        return None
