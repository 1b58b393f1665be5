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
from pymavlink.dialects.v20 import development as _px4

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


# Messages of MAVLink's common.xml that PX4 streams and pymavlink's dialects do not define yet
# (PX4 builds MAVLink's 'development' dialect from a newer MAVLink): (id, name, fields in the
# order of the XML; arrays as 'type[n]'). Without them a clean PX4 link would count these frames
# as unknown. EVENT comes with every arming, mode change and pre-flight report (libevents).
_PX4_EXTRA = (
    (8, 'LINK_NODE_STATUS', (
        ('timestamp', 'uint64_t'), ('tx_buf', 'uint8_t'), ('rx_buf', 'uint8_t'),
        ('tx_rate', 'uint32_t'), ('rx_rate', 'uint32_t'), ('rx_parse_err', 'uint16_t'),
        ('tx_overflows', 'uint16_t'), ('rx_overflows', 'uint16_t'), ('messages_sent', 'uint32_t'),
        ('messages_received', 'uint32_t'), ('messages_lost', 'uint32_t'))),
    (380, 'TIME_ESTIMATE_TO_TARGET', (
        ('safe_return', 'int32_t'), ('land', 'int32_t'), ('mission_next_item', 'int32_t'),
        ('mission_end', 'int32_t'), ('commanded_action', 'int32_t'))),
    (410, 'EVENT', (
        ('destination_component', 'uint8_t'), ('destination_system', 'uint8_t'),
        ('id', 'uint32_t'), ('event_time_boot_ms', 'uint32_t'), ('sequence', 'uint16_t'),
        ('log_levels', 'uint8_t'), ('arguments', 'uint8_t[40]'))),
    (411, 'CURRENT_EVENT_SEQUENCE', (('sequence', 'uint16_t'), ('flags', 'uint8_t'))),
    (413, 'RESPONSE_EVENT_ERROR', (
        ('target_system', 'uint8_t'), ('target_component', 'uint8_t'), ('sequence', 'uint16_t'),
        ('sequence_oldest_available', 'uint16_t'), ('reason', 'uint8_t'))),
)
_FMT = {'uint64_t': 'Q', 'int64_t': 'q', 'uint32_t': 'I', 'int32_t': 'i', 'float': 'f',
        'uint16_t': 'H', 'int16_t': 'h', 'uint8_t': 'B', 'int8_t': 'b', 'double': 'd'}


def _field_type(ftype):
    """'uint8_t[40]' -> ('uint8_t', 40); 'float' -> ('float', 0)."""
    if ftype.endswith(']'):
        base, n = ftype[:-1].split('[')
        return base, int(n)
    return ftype, 0


def _wire_order(fields):
    """Fields in wire order: largest base type first, stable (arrays by their element type)."""
    return sorted(fields, key=lambda f: -struct.calcsize(_FMT[_field_type(f[1])[0]]))


def crc_extra(name, fields) -> int:
    """MAVLink's CRC_EXTRA of a message without extensions: X.25 over the name and the fields in
    wire order (type, name, and an array's length as one byte), as mavgen computes it."""
    from pymavlink.generator.mavcrc import x25crc
    crc = x25crc()
    crc.accumulate_str(name + ' ')
    for fname, ftype in _wire_order(fields):
        base, n = _field_type(ftype)
        crc.accumulate_str(f'{base} {fname} ')
        if n:
            crc.accumulate([n])
    return (crc.crc & 0xFF) ^ (crc.crc >> 8)


def _message_class(mod, msgid, name, fields):
    names = [f for f, _ in fields]
    wire = _wire_order(fields)
    types_ = [_field_type(t) for _, t in wire]
    fmt = '<' + ''.join(f'{n}{_FMT[b]}' if n else _FMT[b] for b, n in types_)
    wire_names = [f for f, _ in wire]
    arrays = {f for f, t in fields if _field_type(t)[1]}

    def __init__(self, *values):
        mod.MAVLink_message.__init__(self, msgid, name)
        self._fieldnames = names
        self._instance_field, self._instance_offset = None, -1
        for k, v in zip(names, values):
            setattr(self, k, v)

    def pack(self, mav, force_mavlink1=False):
        flat = []
        for k in wire_names:
            v = getattr(self, k)
            flat.extend(v if k in arrays else (v,))
        return self._pack(mav, self.crc_extra, self.unpacker.pack(*flat),
                          force_mavlink1=force_mavlink1)

    # pymavlink's decoder: orders[i] = wire position of field i, lengths[wire position] = number
    # of struct items (an array's length)
    return type(f'MAVLink_{name.lower()}_message', (mod.MAVLink_message,), dict(
        id=msgid, msgname=name, fieldnames=names, ordered_fieldnames=wire_names,
        fieldtypes=[_field_type(t)[0] for _, t in fields], fielddisplays_by_name={},
        fieldenums_by_name={}, fieldunits_by_name={}, native_format=bytearray(fmt.encode()),
        orders=[wire_names.index(f) for f in names], lengths=[max(1, n) for _, n in types_],
        array_lengths=[n for _, n in types_], crc_extra=crc_extra(name, fields),
        unpacker=struct.Struct(fmt), instance_field=None, instance_offset=-1,
        __init__=__init__, pack=pack))


for _id, _name, _fields in _PX4_EXTRA:
    if _id not in _px4.mavlink_map:
        _px4.mavlink_map[_id] = _message_class(_px4, _id, _name, _fields)


def dialect(flavour: str = 'px4'):
    """The pymavlink v2 dialect module for a flavour: ArduPilot's ardupilotmega; for PX4 MAVLink's
    'development' (common plus the messages PX4 builds in), completed by _PX4_EXTRA."""
    if flavour not in FLAVOURS:
        raise ValueError(f'flavour must be one of {FLAVOURS}, got {flavour!r}')
    return _apm if flavour == 'ardupilot' else _px4


STATUSTEXT_LEN = 50


def statustext_chunks(text: str, text_id: int):
    """STATUSTEXT payloads of `text` as MAVLink 2 sends long texts: [(chunk_seq, 50 bytes)].
    A text that fits one message goes alone (chunk_seq None: id 0); a longer one is cut into
    50-byte chunks sharing `id` (1..65535) with chunk_seq 0, 1, ...; the last chunk is shorter
    than 50 bytes or, when the text fills it exactly, followed by an empty one (the NUL end)."""
    raw = text.encode('utf-8')
    if len(raw) <= STATUSTEXT_LEN:
        return [(None, raw)]
    if not 1 <= int(text_id) <= 0xFFFF:
        raise ValueError(f'STATUSTEXT id: expected 1..65535, got {text_id!r}')
    out = [(i // STATUSTEXT_LEN, raw[i:i + STATUSTEXT_LEN])
           for i in range(0, len(raw), STATUSTEXT_LEN)]
    if len(out[-1][1]) == STATUSTEXT_LEN:
        out.append((len(out), b''))
    if len(out) > 256:
        raise ValueError(f'STATUSTEXT of {len(raw)} bytes: more than 256 chunks')
    return out


class TextAssembler:
    """Joins chunked STATUSTEXTs (same source and id, chunk_seq 0, 1, ...) into one text; a text
    is complete at its first chunk shorter than 50 bytes. Incomplete texts older than `timeout`
    s are given out as they are, marked '[incomplete]'."""

    def __init__(self, timeout=2.0):
        self.timeout = timeout
        self._parts = {}     # (src, id) -> (first monotonic t, severity, {seq: bytes})

    def feed(self, src, severity, text_id, chunk_seq, payload: bytes, now=None):
        """Returns [(severity, text)] completed by this message (usually 0 or 1 texts)."""
        now = time.monotonic() if now is None else now
        payload = bytes(payload).split(b'\0', 1)[0] if b'\0' in bytes(payload) else \
            bytes(payload)
        out = self._expire(now)
        if not text_id:
            return out + [(severity, payload.decode('utf-8', 'replace'))]
        key = (src, int(text_id))
        t0, sev, parts = self._parts.get(key, (now, severity, {}))
        parts[int(chunk_seq)] = payload
        if len(payload) < STATUSTEXT_LEN:
            n = int(chunk_seq) + 1
            self._parts.pop(key, None)
            joined = b''.join(parts.get(i, b'') for i in range(n))
            mark = '' if all(i in parts for i in range(n)) else ' [incomplete]'
            return out + [(sev, joined.decode('utf-8', 'replace') + mark)]
        self._parts[key] = (t0, sev, parts)
        return out

    def _expire(self, now):
        out = []
        for key, (t0, sev, parts) in list(self._parts.items()):
            if now - t0 > self.timeout:
                del self._parts[key]
                joined = b''.join(parts[i] for i in sorted(parts))
                out.append((sev, joined.decode('utf-8', 'replace') + ' [incomplete]'))
        return out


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
                   'replay', 'foreign_system', 'nan_rejected', 'nan_unused')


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

    def __init__(self, mav, counters: Counters, accept_systems=None, nan_checked=None):
        self.mav = mav
        self.mav.robust_parsing = True
        self.counters = counters
        # Systems whose frames are acted on (None: any). Others are dropped and counted.
        self.accept_systems = None if accept_systems is None else set(accept_systems)
        # Message types whose NaN/Inf fields drop the frame (None: all). Others pass, counted as
        # 'nan_unused': their numbers are not acted on.
        self.nan_checked = None if nan_checked is None else frozenset(nan_checked)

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
            if self.nan_checked is not None and t not in self.nan_checked:
                self.counters.inc('nan_unused')
                return None
            return 'nan_rejected'
        return None
