"""A chunked MCAP writer with a fast message path (ROS-free).

Same file layout as the `mcap` library's Writer (header; schemas and channels inside the chunk that
first needs them; chunks each followed by their message indexes; metadata records between chunks;
data end; summary with schemas, channels, statistics, chunk and metadata indexes, summary offsets;
footer), and every record except Message and MessageIndex is encoded by the `mcap` library's record
classes. Messages are packed with one struct call into a list of byte strings and their index kept
as flat lists: the library's generic per-field encoder costs about 30 us per message, which would
cap a Python recorder well below 20k messages/s.
"""
import struct
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex,
                          Schema, Statistics, SummaryOffset)

MAGIC = b'\x89MCAP0\r\n'
# opcode, record length, channel id, sequence, log time, publish time
_MSG = struct.Struct('<BQHIQQ')
_MSG_FIXED = 2 + 4 + 8 + 8
_INDEX_HEAD = struct.Struct('<BQHI')  # opcode, record length, channel id, records byte length


def _compressor(name):
    if name == 'zstd':
        import zstandard
        c = zstandard.ZstdCompressor(level=3)
        return c.compress
    if name == 'lz4':
        import lz4.frame
        return lz4.frame.compress
    if name in ('', 'none'):
        return None
    raise ValueError(f'compression: {name!r} not one of zstd, lz4, none')


class ChunkedMcapWriter:
    """Write MCAP records to `stream` (write/tell); chunks close when they exceed chunk_size bytes.
    """

    def __init__(self, stream, chunk_size=256 * 1024, compression='zstd'):
        self.stream = stream
        self.chunk_size = int(chunk_size)
        self.compression = '' if compression in ('', 'none') else compression
        self._compress = _compressor(compression)
        self.schemas = {}
        self.channels = {}
        self._pending = []            # schema/channel records waiting for the next chunk
        self._parts = []
        self._size = 0
        self._index = {}              # channel id -> flat [time, offset, time, offset, ...]
        self._chunk_start = None
        self._chunk_end = 0
        self.chunk_indexes = []
        self.metadata_indexes = []
        self.channel_counts = {}
        self.message_count = 0
        self.start_time = None
        self.end_time = 0
        self._finished = False

    def _write_record(self, record):
        rb = RecordBuilder()
        record.write(rb)
        data = rb.end()
        offset = self.stream.tell()
        self.stream.write(data)
        return offset, len(data)

    def start(self, profile='ros2', library=''):
        self.stream.write(MAGIC)
        self._write_record(Header(profile=profile, library=library))

    def register_schema(self, name, encoding, data):
        sid = len(self.schemas) + 1
        self.schemas[sid] = Schema(id=sid, data=bytes(data), encoding=encoding, name=name)
        rb = RecordBuilder()
        self.schemas[sid].write(rb)
        self._pending.append(rb.end())
        return sid

    def register_channel(self, topic, message_encoding, schema_id, metadata=None):
        cid = len(self.channels) + 1
        self.channels[cid] = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                                     schema_id=schema_id, metadata=dict(metadata or {}))
        rb = RecordBuilder()
        self.channels[cid].write(rb)
        self._pending.append(rb.end())
        self.channel_counts.setdefault(cid, 0)
        return cid

    def add_message(self, channel_id, log_time, data, publish_time, sequence=0):
        if self._pending:
            for rec in self._pending:
                self._parts.append(rec)
                self._size += len(rec)
            self._pending = []
        idx = self._index.get(channel_id)
        if idx is None:
            idx = self._index[channel_id] = []
        idx.append(log_time)
        idx.append(self._size)
        rec = _MSG.pack(Opcode.MESSAGE, _MSG_FIXED + len(data), channel_id, sequence, log_time,
                        publish_time) + data
        self._parts.append(rec)
        self._size += len(rec)
        if self._chunk_start is None or log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        self.channel_counts[channel_id] += 1
        self.message_count += 1
        if self._size > self.chunk_size:
            self.flush()

    def flush(self):
        """Write the open chunk (if it holds messages) and its message indexes."""
        if not self._index:
            return
        raw = b''.join(self._parts)
        data = self._compress(raw) if self._compress else raw
        chunk = Chunk(compression=self.compression, data=data,
                      message_start_time=self._chunk_start,
                      message_end_time=self._chunk_end, uncompressed_crc=zlib.crc32(raw),
                      uncompressed_size=len(raw))
        start, length = self._write_record(chunk)
        index_start = self.stream.tell()
        offsets = {}
        blobs = []
        pos = index_start
        for cid, flat in self._index.items():
            n = len(flat)
            blob = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + 8 * n, cid,
                                    8 * n) + struct.pack(f'<{n}Q', *flat)
            offsets[cid] = pos
            pos += len(blob)
            blobs.append(blob)
        index_data = b''.join(blobs)
        self.stream.write(index_data)
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=start,
            chunk_length=length, message_index_offsets=offsets,
            message_index_length=len(index_data),
            compression=self.compression, compressed_size=len(data), uncompressed_size=len(raw)))
        if self.start_time is None or self._chunk_start < self.start_time:
            self.start_time = self._chunk_start
        self.end_time = max(self.end_time, self._chunk_end)
        self._parts, self._size, self._index = [], 0, {}
        self._chunk_start, self._chunk_end = None, 0

    def add_metadata(self, name, data):
        offset, length = self._write_record(Metadata(name=name, metadata=dict(data)))
        self.metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def finish(self):
        if self._finished:
            return
        self._finished = True
        self.flush()
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self.stream.tell()
        rb = RecordBuilder()
        offsets = []

        def group(opcode, records):
            if not records:
                return
            begin = rb.count
            for r in records:
                r.write(rb)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                         group_length=rb.count - begin))

        group(Opcode.SCHEMA, list(self.schemas.values()))
        group(Opcode.CHANNEL, list(self.channels.values()))
        group(Opcode.STATISTICS, [Statistics(
            attachment_count=0, channel_count=len(self.channels),
            channel_message_counts=dict(self.channel_counts),
            chunk_count=len(self.chunk_indexes), message_count=self.message_count,
            message_end_time=self.end_time, message_start_time=self.start_time or 0,
            metadata_count=len(self.metadata_indexes), schema_count=len(self.schemas))])
        group(Opcode.CHUNK_INDEX, self.chunk_indexes)
        group(Opcode.METADATA_INDEX, self.metadata_indexes)
        summary_offset_start = summary_start + rb.count
        for o in offsets:
            o.write(rb)
        summary = rb.end()
        self.stream.write(summary)
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start,
                                     summary_offset_start), crc)
        self._write_record(Footer(summary_start=summary_start,
                                  summary_offset_start=summary_offset_start,
                                  summary_crc=crc))
        self.stream.write(MAGIC)
