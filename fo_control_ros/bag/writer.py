"""rosbag2-compatible MCAP bag writer from serialized CDR bytes (ROS-free).

Layout as rosbag2 makes it: a directory NAME/ holding NAME_0.mcap and metadata.yaml (written at
close). Inside the MCAP (as rosbag2_storage_mcap writes it): profile 'ros2'; one schema per type
(name pkg/msg/Type, encoding ros2msg, rosbag2's concatenated .msg text); one channel per topic
(message_encoding cdr, metadata offered_qos_profiles and topic_type_hash); log_time = receive time,
publish_time = source time; one Metadata record 'rosbag2' with the serialized BagMetadata, written
at close (a killed recording has none, as with rosbag2; `fo-control bag recover` writes it).

Crash safety: chunks are written with an unbuffered file, so every finished chunk is in the file
as soon as it is complete; a chunk is closed when it reaches chunk_size bytes or is older than
chunk_interval seconds, so SIGKILL loses at most the open chunk. With flush_on_write=False the
age is only checked in maybe_flush(): a recorder calls it between two take passes, so a chunk never
closes in the middle of draining its queues and holds every message received before that pass, on
every topic (not one topic's newest beside another's still queued older ones).
"""
import io
import os
import time

import mcap

import fo_control_ros
from . import msgdef, rosbag2_yaml
from .mcap_writer import ChunkedMcapWriter

COMPRESSION = ('lz4', 'none', 'zstd')
DEFAULT_CHUNK_SIZE = 256 * 1024
LIBRARY = (f'fo_control_ros {fo_control_ros.__version__} '
           f'(mcap-python {getattr(mcap, "__version__", "")})')


class _UnbufferedStream:
    """Unbuffered file: each finished chunk is handed to the kernel at once (survives SIGKILL)."""

    def __init__(self, path):
        self._f = open(path, 'xb', buffering=0)

    def write(self, data):
        view = memoryview(data)
        while view:  # raw writes may be partial
            n = self._f.write(view)
            view = view[n:]
        return len(data)

    def tell(self):
        return self._f.tell()

    def flush(self):
        pass

    def close(self):
        self._f.close()


def bag_paths(path):
    """Bag directory NAME/ -> (dir, NAME_0.mcap, metadata.yaml)."""
    path = os.path.abspath(os.fspath(path).rstrip(os.sep))
    name = os.path.basename(path)
    return path, os.path.join(path, f'{name}_0.mcap'), os.path.join(path, 'metadata.yaml')


class BagWriter:
    """Write a rosbag2 MCAP bag. Usage: add_topic(...) once per topic, write(...) per message,
    close()."""

    def __init__(self, path, chunk_size=DEFAULT_CHUNK_SIZE, compression='zstd', chunk_interval=1.0,
                 custom_data=None, ros_distro=None, flush_on_write=True):
        if compression not in COMPRESSION:
            raise ValueError(f'compression: {compression!r} not one of {sorted(COMPRESSION)}')
        if not 1024 <= int(chunk_size) <= 64 * 1024 * 1024:
            raise ValueError(f'chunk_size: {chunk_size} not in [1024, 67108864] bytes')
        if not chunk_interval > 0:
            raise ValueError(f'chunk_interval: {chunk_interval} must be > 0 s')
        self.dir, self.mcap_path, self.metadata_path = bag_paths(path)
        if os.path.exists(self.dir):
            raise FileExistsError(f'bag output {self.dir} already exists')
        os.makedirs(self.dir)
        self._stream = _UnbufferedStream(self.mcap_path)
        self._writer = ChunkedMcapWriter(self._stream, chunk_size=int(chunk_size),
                                         compression=compression)
        self._writer.start(profile='ros2', library=LIBRARY)
        self.chunk_interval = float(chunk_interval)
        self.flush_on_write = bool(flush_on_write)
        self.custom_data = dict(custom_data or {})
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO') or 'jazzy'
        self._schemas = {}   # type -> schema id
        self.topics = {}     # name -> dict(type, qos, hash, channel_id, count)
        self._channel_topic = {}
        self._chunk_opened = None
        self._closed = False

    # --- topics ---------------------------------------------------------------------------------
    def add_topic(self, name, type_name, offered_qos_profiles=(), type_hash=None,
                  definition=None, definition_encoding='ros2msg', serialization_format='cdr'):
        """Register a topic; the schema text comes from the installed .msg files unless given."""
        if name in self.topics:
            return self.topics[name]['channel_id']
        type_name = msgdef.normalize_type(type_name)
        if type_name not in self._schemas:
            if definition is None:
                try:
                    definition = msgdef.full_text(type_name)
                except msgdef.DefinitionNotFound:
                    definition, definition_encoding = '', 'unknown'  # what rosbag2 does
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=definition_encoding, data=definition.encode('utf-8'))
        qos = [rosbag2_yaml.normalize_qos(p) for p in offered_qos_profiles]
        if type_hash is None:
            type_hash = msgdef.type_hash(type_name)
        channel_id = self._writer.register_channel(
            topic=name, message_encoding=serialization_format, schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': rosbag2_yaml.dump_qos_profiles(qos),
                      'topic_type_hash': type_hash})
        self.topics[name] = {'type': type_name, 'offered_qos_profiles': qos,
                             'type_hash': type_hash,
                             'serialization_format': serialization_format,
                             'channel_id': channel_id, 'count': 0}
        self._channel_topic[channel_id] = name
        return channel_id

    # --- messages -------------------------------------------------------------------------------
    def write(self, topic, data, log_time, publish_time=None):
        """Append one serialized message; times in ns (log_time = receive time, must be > 0)."""
        info = self.topics.get(topic)
        if info is None:
            raise KeyError(f'topic {topic!r} was not added to the bag')
        if log_time <= 0:
            raise ValueError(f'log_time: {log_time} must be > 0 ns (receive time)')
        w = self._writer
        if w._size == 0:  # this message opens a chunk
            self._chunk_opened = time.monotonic()
        w.add_message(info['channel_id'], log_time, data, publish_time or log_time)
        info['count'] += 1
        if (self.flush_on_write and w._size
                and time.monotonic() - self._chunk_opened > self.chunk_interval):
            self.flush()

    @property
    def message_count(self):
        return self._writer.message_count

    def flush(self):
        """Close the open chunk now (it is on disk when this returns)."""
        self._writer.flush()

    def maybe_flush(self):
        """Close the open chunk if it is older than chunk_interval (call from a timer)."""
        if self._writer._size and time.monotonic() - self._chunk_opened > self.chunk_interval:
            self.flush()

    # --- metadata -------------------------------------------------------------------------------
    def metadata(self):
        """BagMetadata v9 dict for the current state."""
        w = self._writer  # times cover the chunks written so far (all of them at close)
        files = [{'path': os.path.basename(self.mcap_path),
                  'starting_time': w.start_time or 0,
                  'duration': (w.end_time - w.start_time) if w.start_time else 0,
                  'message_count': self.message_count}]
        topics = [{'name': n, 'type': t['type'], 'serialization_format': t['serialization_format'],
                   'offered_qos_profiles': t['offered_qos_profiles'],
                   'type_description_hash': t['type_hash'], 'message_count': t['count']}
                  for n, t in self.topics.items()]
        return rosbag2_yaml.bag_metadata(topics, files, custom_data=self.custom_data,
                                         ros_distro=self.ros_distro)

    def _write_rosbag2_record(self):
        self._writer.add_metadata('rosbag2',
                                  {'serialized_metadata': rosbag2_yaml.dump(self.metadata())})

    def close(self):
        """Finish the MCAP (summary, indexes, footer) and write metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        self._writer.flush()
        self._write_rosbag2_record()
        self._writer.finish()
        self._stream.close()
        text = rosbag2_yaml.metadata_file_text(self.metadata())
        tmp = self.metadata_path + '.tmp'
        with io.open(tmp, 'w', encoding='utf-8') as f:
            f.write(text)
        os.replace(tmp, self.metadata_path)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
