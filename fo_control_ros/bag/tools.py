"""Bag tools without ROS: info, recover, decoding to Python objects."""
import os
import warnings

from .cdr import Decoder  # noqa: F401  (the decoding entry point of the bag tools)
from .reader import BagCorruptWarning, BagReader
from .writer import BagWriter


def info(path):
    """Summary of a bag: {'path', 'files', 'topics': {name: (type, count)}, 'message_count',
    'start', 'end', 'duration' (s), 'errors'}. Damage does not raise; it is listed in 'errors'."""
    reader = BagReader(path, on_error='warn')
    start = end = None
    count = 0
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', BagCorruptWarning)
        for m in reader:
            count += 1
            start = m.log_time if start is None else min(start, m.log_time)
            end = m.log_time if end is None else max(end, m.log_time)
    topics = reader.topics()
    return {
        'path': path, 'files': reader.files or [path], 'storage': reader.storage,
        'topics': {n: (t.type, t.message_count) for n, t in sorted(topics.items())},
        'qos': {n: t.offered_qos_profiles for n, t in topics.items()},
        'message_count': count, 'start': start, 'end': end,
        'duration': (end - start) * 1e-9 if count else 0.0,
        'errors': list(reader.errors),
    }


def format_info(d):
    lines = [f'Bag:       {d["path"]}',
             f'Files:     {", ".join(os.path.basename(f) for f in d["files"])} ({d["storage"]})',
             f'Messages:  {d["message_count"]}',
             f'Duration:  {d["duration"]:.3f} s']
    if d['start'] is not None:
        s = int(d['start'])   # integer arithmetic: the seconds shown are exactly the nanoseconds
        lines.append(f'Start:     {s // 1_000_000_000}.{s % 1_000_000_000:09d} s (ns {s})')
    width = max([len(n) for n in d['topics']] + [5])
    lines.append('Topics:')
    for name, (typ, n) in d['topics'].items():
        lines.append(f'  {name:<{width}}  {typ:<40}  {n:>8}')
    for f, off, reason in d['errors']:
        lines.append(f'DAMAGE: {f}: offset {off}: {reason}')
    return '\n'.join(lines)


def recover(src, dst, chunk_size=None, compression='zstd'):
    """Rewrite every intact message of src (truncated or damaged) into a new, finalised bag dst.
    Returns (message_count, errors)."""
    reader = BagReader(src, on_error='warn')
    kwargs = {'compression': compression}
    if chunk_size:
        kwargs['chunk_size'] = chunk_size
    writer = BagWriter(dst, **kwargs)
    count = 0
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', BagCorruptWarning)
            seen = set()
            for m in reader:
                if m.topic not in seen:
                    t = reader.topic(m.topic)
                    writer.add_topic(m.topic, t.type, t.offered_qos_profiles,
                                     type_hash=t.type_hash,
                                     definition=t.definition,
                                     definition_encoding=t.definition_encoding,
                                     serialization_format=t.serialization_format)
                    seen.add(m.topic)
                writer.write(m.topic, m.data, m.log_time, m.publish_time)
                count += 1
    finally:
        writer.close()
    return count, list(reader.errors)
