"""Read rosbag2 bags without ROS: ours, rosbag2's and rosbags' (MCAP; sqlite3 via `rosbags`).

MCAP files are read record by record from the start, chunk by chunk, without relying on the summary
section, so a file cut short by SIGKILL or damaged in the middle still yields every intact message.
Damage is reported with the file name and byte offset: `BagReader.errors` lists it, and iterating
ends with a BagCorruptError (on_error='raise', the default) or a warning (on_error='warn') after
all intact messages have been yielded. A chunk whose data is damaged but whose record framing is
intact is skipped and reading continues after it.
"""
import glob
import io
import os
import struct
import warnings
import zlib
from dataclasses import dataclass, field

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema

from . import rosbag2_yaml

MAGIC = b'\x89MCAP0\r\n'
_MSG_FIELDS = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time


class BagCorruptError(Exception):
    """A bag file is truncated or damaged; .errors lists (file, offset, reason)."""

    def __init__(self, errors, message_count=None):
        self.errors = list(errors)
        lines = [f'{f}: offset {o}: {r}' for f, o, r in self.errors]
        tail = f' ({message_count} intact messages were read)' if message_count is not None else ''
        super().__init__('damaged bag' + tail + ':\n  ' + '\n  '.join(lines))


class BagCorruptWarning(UserWarning):
    pass


@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str = 'cdr'
    offered_qos_profiles: list = field(default_factory=list)
    type_hash: str = ''
    definition: str = ''
    definition_encoding: str = 'ros2msg'
    message_count: int = 0


@dataclass
class BagMessage:
    topic: str
    type: str
    data: bytes
    log_time: int
    publish_time: int


def mcap_files(path):
    """The storage files of a bag: a directory (metadata.yaml order, else *.mcap) or a single file.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        meta = read_metadata_yaml(path)
        if meta is not None:
            files = [os.path.join(path, p) for p in meta.get('relative_file_paths', [])]
            found = [f for f in files if os.path.exists(f)]
            return found or sorted(glob.glob(os.path.join(path, '*.mcap')))
        return sorted(glob.glob(os.path.join(path, '*.mcap')), key=_split_index)
    if os.path.isfile(path):
        return [path]
    raise FileNotFoundError(f'no bag at {path}')


def _split_index(p):
    stem = os.path.splitext(os.path.basename(p))[0]
    tail = stem.rsplit('_', 1)[-1]
    return (int(tail) if tail.isdigit() else 0, p)


def read_metadata_yaml(bag_dir):
    """The rosbag2_bagfile_information map of NAME/metadata.yaml, or None if there is none."""
    import yaml
    p = os.path.join(bag_dir, 'metadata.yaml')
    if not os.path.isfile(p):
        return None
    with open(p, encoding='utf-8') as f:
        data = yaml.safe_load(f) or {}
    info = data.get('rosbag2_bagfile_information')
    if not isinstance(info, dict):
        raise ValueError(f'{p}: no rosbag2_bagfile_information map')
    return info


class McapFile:
    """Sequential, damage-tolerant reader of one MCAP file."""

    def __init__(self, path):
        self.path = path
        self.schemas = {}    # id -> Schema
        self.channels = {}   # id -> Channel
        self.metadata = []   # Metadata records (name, dict)
        self.errors = []     # (path, offset, reason)
        self.complete = False
        self.header = None

    def _err(self, offset, reason):
        self.errors.append((self.path, offset, reason))

    def _chunk_records(self, chunk, offset):
        """Records inside a chunk; raises ValueError on damaged data."""
        data = _decompress(chunk)
        length = len(data)
        if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            raise ValueError('chunk CRC mismatch')
        if length != chunk.uncompressed_size:
            raise ValueError(
                f'chunk uncompressed size {length} != declared {chunk.uncompressed_size}')
        out = []
        pos = 0
        while pos < length:
            if length - pos < 9:
                raise ValueError('chunk ends inside a record header')
            opcode, rlen = struct.unpack_from('<BQ', data, pos)
            if pos + 9 + rlen > length:
                raise ValueError('record runs past the end of the chunk')
            if opcode == Opcode.MESSAGE:  # the bulk: unpacked directly
                if rlen < 22:
                    raise ValueError('message record shorter than its fixed fields')
                cid, seq, log_time, pub_time = _MSG_FIELDS.unpack_from(data, pos + 9)
                out.append(Message(channel_id=cid, sequence=seq, log_time=log_time,
                                   publish_time=pub_time,
                                   data=data[pos + 31:pos + 9 + rlen]))
            elif opcode in (Opcode.CHANNEL, Opcode.SCHEMA):
                rs = ReadDataStream(io.BytesIO(data[pos + 9:pos + 9 + rlen]))
                out.append(Channel.read(rs) if opcode == Opcode.CHANNEL else Schema.read(rs))
            pos += 9 + rlen
        return out

    def records(self):
        """Yield Schema, Channel, Message and Metadata records in file order."""
        size = os.path.getsize(self.path)
        with open(self.path, 'rb') as f:
            head = f.read(8)
            if head != MAGIC:
                self._err(0, 'not an MCAP file (bad magic)')
                return
            offset = 8
            while True:
                f.seek(offset)
                hdr = f.read(9)
                if len(hdr) == 0:
                    self._err(offset, 'file ends without footer (truncated, e.g. writer killed)')
                    return
                if len(hdr) < 9:
                    self._err(offset, f'truncated record header ({len(hdr)} of 9 bytes)')
                    return
                opcode, rlen = struct.unpack('<BQ', hdr)
                if offset + 9 + rlen > size:
                    self._err(offset,
                              f'record (opcode 0x{opcode:02x}, {rlen} bytes) runs past the end '
                                      f'of the file ({size} bytes): truncated')
                    return
                if opcode not in _KNOWN_OPCODES:
                    self._err(offset,
                              f'unknown opcode 0x{opcode:02x}: corrupt data, cannot resynchronise')
                    return
                body = f.read(rlen) if opcode in _READ_OPCODES else None
                try:
                    yield from self._record(opcode, rlen, body, offset)
                except ValueError as exc:
                    self._err(offset, str(exc))
                except Exception as exc:  # malformed fields inside a framed record
                    self._err(offset, f'malformed record opcode 0x{opcode:02x}: {exc!r}')
                offset += 9 + rlen
                if opcode == Opcode.FOOTER:
                    f.seek(offset)
                    if f.read(8) != MAGIC:
                        self._err(offset, 'missing closing magic after footer')
                    else:
                        self.complete = True
                    return

    def _record(self, opcode, rlen, body, offset):
        if body is None:
            return
        rs = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.HEADER:
            self.header = body
        elif opcode == Opcode.SCHEMA:
            yield self._add(Schema.read(rs))
        elif opcode == Opcode.CHANNEL:
            yield self._add(Channel.read(rs))
        elif opcode == Opcode.MESSAGE:
            yield Message.read(rs, rlen)
        elif opcode == Opcode.METADATA:
            md = Metadata.read(rs)
            self.metadata.append(md)
            yield md
        elif opcode == Opcode.CHUNK:
            chunk = Chunk.read(rs)
            for r in self._chunk_records(chunk, offset):
                yield self._add(r) if isinstance(r, (Schema, Channel)) else r

    def _add(self, rec):
        if isinstance(rec, Schema):
            self.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            self.channels[rec.id] = rec
        return rec


def _decompress(chunk):
    try:
        if chunk.compression == 'zstd':
            import zstandard
            return zstandard.ZstdDecompressor().decompress(chunk.data,
                                                           max_output_size=chunk.uncompressed_size)
        if chunk.compression == 'lz4':
            import lz4.frame
            return lz4.frame.decompress(chunk.data)
        if chunk.compression == '':
            return bytes(chunk.data)
    except Exception as exc:  # zstd/lz4 raise library-specific error types
        raise ValueError(f'chunk data does not decompress ({exc})') from None
    raise ValueError(f'unsupported chunk compression {chunk.compression!r}')


_KNOWN_OPCODES = {int(o) for o in Opcode}
_READ_OPCODES = {Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA,
                 Opcode.CHUNK}


class BagReader:
    """Iterate the messages of a bag: `for m in BagReader(path): m.topic, m.type, m.data, ...`.

    path: a bag directory (rosbag2 layout) or a single .mcap file; a directory whose metadata.yaml
    names sqlite3 storage is read through the `rosbags` library.
    """

    def __init__(self, path, on_error='raise', topics=None):
        if on_error not in ('raise', 'warn'):
            raise ValueError(f"on_error: {on_error!r} not one of ['raise', 'warn']")
        path = os.fspath(path)
        self.path = path
        self.on_error = on_error
        self.topic_filter = set(topics) if topics else None
        meta = read_metadata_yaml(path) if os.path.isdir(path) else None
        self.bag_metadata = meta
        self.storage = (meta or {}).get('storage_identifier', 'mcap') if meta else 'mcap'
        self.errors = []
        self.files = mcap_files(path) if self.storage == 'mcap' else []
        if self.storage == 'mcap' and not self.files:
            raise FileNotFoundError(f'{path}: no .mcap file in bag')
        self._topics = None
        self._live_topics = {}

    # --- topics ---------------------------------------------------------------------------------
    def topics(self):
        """{name: TopicInfo} with message counts (scans the whole bag once)."""
        if self._topics is None:
            for _ in self._iter(count_only=True):
                pass
        return self._topics

    def topic(self, name):
        """TopicInfo of a topic seen so far by the running (or last) iteration."""
        return self._live_topics[name]

    def _topic_from_channel(self, ch, schema):
        meta = ch.metadata or {}
        try:
            qos = rosbag2_yaml.parse_qos_profiles(meta.get('offered_qos_profiles', ''))
        except ValueError as exc:
            warnings.warn(f'{self.path}: topic {ch.topic}: {exc}; ignoring recorded QoS',
                          BagCorruptWarning)
            qos = []
        return TopicInfo(name=ch.topic, type=schema.name if schema else '',
                         serialization_format=ch.message_encoding, offered_qos_profiles=qos,
                         type_hash=meta.get('topic_type_hash', ''),
                         definition=schema.data.decode('utf-8', 'replace') if schema else '',
                         definition_encoding=schema.encoding if schema else '')

    def __iter__(self):
        return self._iter()

    def messages(self):
        return self._iter()

    def _iter(self, count_only=False):
        topics = {}
        self._live_topics = topics  # visible to callers while iterating (see topic())
        self.errors = []
        count = 0
        if self.storage == 'mcap':
            gen = self._iter_mcap(topics)
        else:
            gen = self._iter_rosbags(topics)
        for msg in gen:
            topics[msg.topic].message_count += 1
            count += 1
            if self.topic_filter is None or msg.topic in self.topic_filter:
                if not count_only:
                    yield msg
        self._topics = topics
        if self.errors:
            if self.on_error == 'raise' and not count_only:
                raise BagCorruptError(self.errors, count)
            warnings.warn(str(BagCorruptError(self.errors, count)), BagCorruptWarning,
                          stacklevel=2)

    def _iter_mcap(self, topics):
        for path in self.files:
            mf = McapFile(path)
            by_channel = {}
            for rec in mf.records():
                if isinstance(rec, Message):
                    info = by_channel.get(rec.channel_id)
                    if info is None:
                        ch = mf.channels.get(rec.channel_id)
                        if ch is None:
                            mf._err(-1, f'message on unknown channel {rec.channel_id} skipped')
                            continue
                        info = topics.get(ch.topic)
                        if info is None:
                            info = topics[ch.topic] = self._topic_from_channel(
                                ch, mf.schemas.get(ch.schema_id))
                        by_channel[rec.channel_id] = info
                    yield BagMessage(info.name, info.type, rec.data, rec.log_time,
                                     rec.publish_time)
                elif isinstance(rec, Channel) and rec.topic not in topics:
                    topics[rec.topic] = self._topic_from_channel(rec,
                                                                 mf.schemas.get(rec.schema_id))
            self.errors.extend(mf.errors)

    def _iter_rosbags(self, topics):
        from pathlib import Path

        from rosbags.rosbag2 import Reader
        with Reader(Path(self.path)) as reader:
            for c in reader.connections:
                if c.topic not in topics:
                    ext = c.ext
                    topics[c.topic] = TopicInfo(
                        name=c.topic, type=c.msgtype,
                        serialization_format=getattr(ext, 'serialization_format', 'cdr'),
                        offered_qos_profiles=_rosbags_qos(
                            getattr(ext, 'offered_qos_profiles', [])),
                        type_hash=c.digest or '', definition=c.msgdef.data if c.msgdef else '',
                        definition_encoding='ros2msg')
            for c, t, data in reader.messages():
                yield BagMessage(c.topic, c.msgtype, bytes(data), t, t)


def _rosbags_qos(profiles):
    out = []
    for q in profiles or []:
        out.append(rosbag2_yaml.normalize_qos({
            'history': q.history.name.lower(), 'depth': q.depth,
            'reliability': q.reliability.name.lower(), 'durability': q.durability.name.lower(),
            'deadline': {'sec': q.deadline.sec, 'nsec': q.deadline.nsec},
            'lifespan': {'sec': q.lifespan.sec, 'nsec': q.lifespan.nsec},
            'liveliness': q.liveliness.name.lower(),
            'liveliness_lease_duration': {'sec': q.liveliness_lease_duration.sec,
                                          'nsec': q.liveliness_lease_duration.nsec},
            'avoid_ros_namespace_conventions': q.avoid_ros_namespace_conventions}))
    return out


def read_messages(path, topics=None, on_error='raise'):
    """Convenience: iterate BagMessage of a bag."""
    return iter(BagReader(path, on_error=on_error, topics=topics))
