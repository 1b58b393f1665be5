"""CDR (little-endian XCDR1, what rmw_fastrtps puts on the wire) of the loop's messages, by struct.

The loop nodes publish and take Vector3Stamped, Imu, JointState and Clock (and publish their
DiagnosticArray) as serialised bytes
(`Publisher.publish(bytes)`, `create_subscription(..., raw=True)`): the generated message classes
cost a Python object per nested field and, for Imu, three numpy arrays per message, both ways.
Decoded messages are small read-only views with the attribute paths of the ROS messages
(msg.header.stamp.sec, msg.vector.x, ...), so the input guards read them unchanged. Other readers
(recorder, monitor, tools) see ordinary CDR. Doubles are packed bit for bit.
See docs/ros_loop.md.
"""
import struct
from typing import NamedTuple, Sequence, Tuple

ENCAPSULATION = b'\x00\x01\x00\x00'     # CDR_LE, no options


class Stamp(NamedTuple):
    sec: int
    nanosec: int


class Header(NamedTuple):
    stamp: Stamp
    frame_id: str


class Vector3(NamedTuple):
    x: float
    y: float
    z: float


class Quaternion(NamedTuple):
    x: float
    y: float
    z: float
    w: float


class Vector3StampedView(NamedTuple):
    header: Header
    vector: Vector3


class ImuView(NamedTuple):
    header: Header
    orientation: Quaternion
    orientation_covariance: Tuple[float, ...]
    angular_velocity: Vector3
    angular_velocity_covariance: Tuple[float, ...]
    linear_acceleration: Vector3
    linear_acceleration_covariance: Tuple[float, ...]


class JointStateView(NamedTuple):
    header: Header
    name: Tuple[str, ...]
    position: Tuple[float, ...]
    velocity: Tuple[float, ...]
    effort: Tuple[float, ...]


_I32U32 = struct.Struct('<iI')
_U32 = struct.Struct('<I')
_D3 = struct.Struct('<3d')
_IMU_DOUBLES = struct.Struct('<37d')   # quaternion 4, cov 9, rates 3, cov 9, accel 3, cov 9
_NO_ACCEL_COV = (-1.0,) + (0.0,) * 8   # REP 145: no acceleration estimate
_ZERO9 = (0.0,) * 9


class CdrError(ValueError):
    pass


def _pad(n: int, align: int) -> int:
    return (-n) % align


# -- encoding: body offsets count from the end of the 4-byte encapsulation
def _header(ns: int, frame_id: str) -> bytearray:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    name = frame_id.encode() + b'\x00'
    out = bytearray(ENCAPSULATION)
    out += _I32U32.pack(sec, nanosec)
    out += _U32.pack(len(name))
    out += name
    return out


def _align(out: bytearray, align: int) -> None:
    out += b'\x00' * _pad(len(out) - 4, align)


_LAYOUTS = {}


def _layout(frame_id: str, doubles: int) -> Tuple[struct.Struct, bytes]:
    """One struct for encapsulation, stamp, frame_id (length, text, NUL, padding to 8) and the
    doubles that follow, per frame_id: one pack call per message."""
    key = (frame_id, doubles)
    got = _LAYOUTS.get(key)
    if got is None:
        name = frame_id.encode() + b'\x00'
        pad = _pad(12 + len(name), 8)
        got = _LAYOUTS[key] = (struct.Struct(f'<4siII{len(name)}s{pad}x{doubles}d'), name)
    return got


def vector3_stamped(ns: int, frame_id: str, x: float, y: float, z: float) -> bytes:
    layout, name = _layout(frame_id, 3)
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return layout.pack(ENCAPSULATION, sec, nanosec, len(name), name, x, y, z)


def imu(ns: int, frame_id: str, quaternion_wxyz: Sequence[float], rates: Sequence[float],
        accel: Sequence[float] | None) -> bytes:
    w, x, y, z = quaternion_wxyz[:4]
    layout, name = _layout(frame_id, 37)
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return layout.pack(ENCAPSULATION, sec, nanosec, len(name), name,
                       x, y, z, w, *_ZERO9, *rates[:3], *_ZERO9,
                       *((0.0, 0.0, 0.0) if accel is None else accel[:3]),
                       *(_NO_ACCEL_COV if accel is None else _ZERO9))


_JOINT_LAYOUTS = {}


def _joint_layout(frame_id: str, names: Tuple[str, ...], counts: Tuple[int, int, int]):
    """(struct, the fixed fields between stamp and the first array count) of a JointState with
    this frame_id, these names and array lengths: one pack call per message."""
    fmt, mid = ['<4siI'], []
    pos = 8                                     # body offset after the stamp

    def field(code, size, align, *values):
        nonlocal pos
        pad = _pad(pos, align)
        fmt.append('x' * pad + code)
        pos += pad + size
        mid.extend(values)

    def string(text):
        b = text.encode() + b'\x00'
        field('I', 4, 4, len(b))
        field(f'{len(b)}s', len(b), 1, b)
    string(frame_id)
    field('I', 4, 4, len(names))
    for text in names:
        string(text)
    mid_fields = tuple(mid)
    for count in counts:
        field('I', 4, 4)
        if count:
            field(f'{count}d', 8 * count, 8)
    return struct.Struct(''.join(fmt)), mid_fields


def joint_state(ns: int, frame_id: str, names: Sequence[str], position: Sequence[float],
                velocity: Sequence[float], effort: Sequence[float]) -> bytes:
    key = (frame_id, tuple(names), len(position), len(velocity), len(effort))
    got = _JOINT_LAYOUTS.get(key)
    if got is None:
        got = _JOINT_LAYOUTS[key] = _joint_layout(frame_id, key[1], key[2:])
    layout, mid = got
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return layout.pack(ENCAPSULATION, sec, nanosec, *mid, key[2], *position, key[3], *velocity,
                       key[4], *effort)


def diagnostic_array(ns: int, statuses) -> bytes:
    """diagnostic_msgs/DiagnosticArray (empty frame_id) of statuses: (level, name, message,
    hardware_id, [(key, value text), ...]) each."""
    out = _header(ns, '')
    _align(out, 4)
    out += _U32.pack(len(statuses))
    pack = _U32.pack
    zeros = (b'', b'\x00\x00\x00', b'\x00\x00', b'\x00')   # padding to 4 after n % 4 bytes
    for level, name, message, hardware_id, values in statuses:
        # body offsets count from the end of the encapsulation (4 bytes): len(out) % 4 is the
        # body offset's
        out += zeros[len(out) % 4]
        out.append(int(level))
        for i, text in enumerate((name, message, hardware_id)):
            b = text.encode()
            out += zeros[len(out) % 4]
            out += pack(len(b) + 1)
            out += b
            out.append(0)
        out += zeros[len(out) % 4]
        out += pack(len(values))
        for key, value in values:
            b = key.encode()
            out += zeros[len(out) % 4]
            out += pack(len(b) + 1)
            out += b
            out.append(0)
            b = value.encode()
            out += zeros[len(out) % 4]
            out += pack(len(b) + 1)
            out += b
            out.append(0)
    return bytes(out)


def clock(ns: int) -> bytes:
    return ENCAPSULATION + _I32U32.pack(*divmod(int(ns), 1_000_000_000))


# -- fixed-layout readers: one unpack for the loop's own layouts, None for anything else
def vector3_stamped_reader(frame_id: str):
    """f(data) -> (stamp ns, x, y, z) of a Vector3Stamped with exactly this frame_id and layout
    (what vector3_stamped builds), else None: anything else (another frame, endianness, length)
    is for read_vector3_stamped, which reads every valid message."""
    layout, name = _layout(frame_id, 3)
    size, unpack, n = layout.size, layout.unpack, len(name)
    le = ENCAPSULATION[:2]

    def read(data):
        if len(data) != size:
            return None
        e, sec, nanosec, count, text, x, y, z = unpack(data)
        if count != n or text != name or e[:2] != le:
            return None
        return sec * 1_000_000_000 + nanosec, x, y, z
    return read


def imu_reader(frame_id: str):
    """f(data) -> (stamp ns, the 37 doubles of read_imu's order) of an Imu with exactly this
    frame_id and layout, else None (read_imu for the rest)."""
    layout, name = _layout(frame_id, 37)
    size, unpack, n = layout.size, layout.unpack, len(name)
    le = ENCAPSULATION[:2]

    def read(data):
        if len(data) != size:
            return None
        v = unpack(data)
        if v[3] != n or v[4] != name or v[0][:2] != le:
            return None
        return v[1] * 1_000_000_000 + v[2], v[5:]
    return read


def joint_state_reader(frame_id: str, names: Sequence[str], counts: Tuple[int, int, int]):
    """f(data) -> (stamp ns, position, velocity, effort) of a JointState with exactly this
    frame_id, these names and array lengths (what joint_state builds), else None
    (read_joint_state for the rest)."""
    layout, mid = _joint_layout(frame_id, tuple(names), tuple(counts))
    size, unpack, m = layout.size, layout.unpack, len(mid)
    le = ENCAPSULATION[:2]
    np_, nv, ne = counts
    i_p = 3 + m + 1
    i_v = i_p + np_ + 1
    i_e = i_v + nv + 1
    fixed = mid + (np_,)

    def read(data):
        if len(data) != size:
            return None
        v = unpack(data)
        if v[3:i_p] != fixed or v[i_v - 1] != nv or v[i_e - 1] != ne or v[0][:2] != le:
            return None
        return (v[1] * 1_000_000_000 + v[2], v[i_p:i_v - 1], v[i_v:i_e - 1],
                v[i_e:i_e + ne])
    return read


# -- decoding
def _check(data: bytes) -> None:
    if len(data) < 4 or data[:2] != ENCAPSULATION[:2]:
        raise CdrError(f'not little-endian CDR (encapsulation {bytes(data[:4]).hex()})')


def _read_header(data: bytes) -> Tuple[Header, int]:
    """(header, offset after it) with offsets into data (body = data[4:])."""
    _check(data)
    try:
        sec, nanosec = _I32U32.unpack_from(data, 4)
        (n,) = _U32.unpack_from(data, 12)
        end = 16 + n
        if n == 0 or end > len(data):
            raise CdrError('frame_id runs past the message')
        frame_id = data[16:end - 1].decode()
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f'bad header: {exc}') from None
    return Header(Stamp(sec, nanosec), frame_id), end


def _aligned(pos: int, align: int) -> int:
    return pos + _pad(pos - 4, align)


def read_clock(data: bytes) -> Tuple[int, int]:
    """(sec, nanosec) of a rosgraph_msgs/Clock."""
    _check(data)
    try:
        return _I32U32.unpack_from(data, 4)
    except struct.error as exc:
        raise CdrError(f'bad Clock: {exc}') from None


def read_vector3_stamped(data: bytes) -> Vector3StampedView:
    header, pos = _read_header(data)
    try:
        return Vector3StampedView(header, Vector3(*_D3.unpack_from(data, _aligned(pos, 8))))
    except struct.error as exc:
        raise CdrError(f'bad Vector3Stamped: {exc}') from None


def read_imu(data: bytes) -> ImuView:
    header, pos = _read_header(data)
    try:
        d = _IMU_DOUBLES.unpack_from(data, _aligned(pos, 8))
    except struct.error as exc:
        raise CdrError(f'bad Imu: {exc}') from None
    return ImuView(header, Quaternion(*d[0:4]), d[4:13], Vector3(*d[13:16]), d[16:25],
                   Vector3(*d[25:28]), d[28:37])


def read_joint_state(data: bytes) -> JointStateView:
    header, pos = _read_header(data)
    try:
        pos = _aligned(pos, 4)
        (count,) = _U32.unpack_from(data, pos)
        pos += 4
        if count > 64:
            raise CdrError(f'{count} joint names')
        names = []
        for _ in range(count):
            pos = _aligned(pos, 4)
            (n,) = _U32.unpack_from(data, pos)
            if n == 0 or pos + 4 + n > len(data):
                raise CdrError('joint name runs past the message')
            names.append(data[pos + 4:pos + 3 + n].decode())
            pos += 4 + n
        arrays = []
        for _ in range(3):
            pos = _aligned(pos, 4)
            (count,) = _U32.unpack_from(data, pos)
            pos += 4
            if count:
                pos = _aligned(pos, 8)
                if pos + 8 * count > len(data):
                    raise CdrError('array runs past the message')
                arrays.append(struct.unpack_from(f'<{count}d', data, pos))
                pos += 8 * count
            else:
                arrays.append(())
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f'bad JointState: {exc}') from None
    return JointStateView(header, tuple(names), *arrays)
