"""rosbag2's YAML: QoS profiles and BagMetadata (version 9, Jazzy), emitted the way yaml-cpp does.

Facts taken from rosbag2 (jazzy branch): rosbag2_storage/src/rosbag2_storage/qos.cpp (QoS keys and
order; version 9 writes policies as rmw strings, version <= 8 as integers),
include/rosbag2_storage/ yaml.hpp (BagMetadata / TopicMetadata keys and order), metadata_io.cpp
(metadata.yaml has the root key `rosbag2_bagfile_information`; the MCAP `rosbag2` metadata record
holds the same map without the root under `serialized_metadata`). The channel metadata
`offered_qos_profiles` is YAML::Dump of the profile sequence (serialize_rclcpp_qos_vector, version
9 by default).
"""
import re

import yaml

VERSION = 9
INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it
# Foxy-era "infinite" values that rosbag2 translates to RMW_DURATION_INFINITE when reading.
_FOXY_INFINITE = ((0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF), (9223372036, 854775807))

# rmw enum values (rmw/types.h) -> rmw_qos_*_policy_to_str names.
HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
               4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
              4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node', 3: 'manual_by_topic',
              4: 'unknown', 5: 'best_available'}
QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
            'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
_POLICIES = {'history': HISTORY, 'reliability': RELIABILITY, 'durability': DURABILITY,
             'liveliness': LIVELINESS}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')


def make_qos(history='keep_last', depth=10, reliability='reliable', durability='volatile',
             deadline=None, lifespan=None, liveliness='automatic', liveliness_lease_duration=None,
             avoid_ros_namespace_conventions=False):
    """A QoS profile dict in rosbag2 v9 form (durations {'sec', 'nsec'}; None = infinite)."""
    return normalize_qos({
        'history': history, 'depth': depth, 'reliability': reliability, 'durability': durability,
        'deadline': deadline or dict(INFINITE), 'lifespan': lifespan or dict(INFINITE),
        'liveliness': liveliness,
        'liveliness_lease_duration': liveliness_lease_duration or dict(INFINITE),
        'avoid_ros_namespace_conventions': avoid_ros_namespace_conventions})


def _policy(key, value):
    table = _POLICIES[key]
    if isinstance(value, bool):
        raise ValueError(f'QoS {key}: {value!r} is not a policy')
    if isinstance(value, int):
        if value not in table:
            raise ValueError(f'QoS {key}: integer {value} not in {sorted(table)}')
        return table[value]
    value = str(value).lower()
    if value not in table.values():
        raise ValueError(f'QoS {key}: {value!r} not one of {sorted(set(table.values()))}')
    return value


def _duration(key, value):
    if isinstance(value, (int, float)):  # nanoseconds
        ns = int(value)
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}
    try:
        sec, nsec = int(value['sec']), int(value['nsec'])
    except (KeyError, TypeError, ValueError):
        raise ValueError(f'QoS {key}: {value!r} is not {{sec, nsec}}') from None
    if (sec, nsec) in _FOXY_INFINITE:
        return dict(INFINITE)
    return {'sec': sec, 'nsec': nsec}


def normalize_qos(profile):
    """Any rosbag2 QoS profile (v8 integers or v9 strings) -> v9 dict with all keys in order."""
    missing = [k for k in QOS_KEYS if k not in profile]
    if missing:
        raise ValueError(f'QoS profile lacks {missing}: {profile!r}')
    out = {}
    for k in QOS_KEYS:
        v = profile[k]
        if k in _POLICIES:
            out[k] = _policy(k, v)
        elif k in _DURATIONS:
            out[k] = _duration(k, v)
        elif k == 'depth':
            out[k] = int(v)
        else:
            out[k] = bool(v)
    return out


def parse_qos_profiles(value):
    """offered_qos_profiles as found in a bag (YAML string of any version, or a list) -> [dict]."""
    if value in (None, '', []):
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f'offered_qos_profiles is not YAML: {exc}') from None
        if value is None:
            return []
    if not isinstance(value, list):
        raise ValueError(f'offered_qos_profiles is not a sequence: {value!r}')
    return [normalize_qos(p) for p in value]


# --- a yaml-cpp-style emitter for the small structures rosbag2 writes ---------------------------

_PLAIN = re.compile(r'^[A-Za-z0-9_/.][A-Za-z0-9_/.\-]*$')
_SPECIAL = {'~', 'null', 'Null', 'NULL', 'true', 'True', 'TRUE', 'false', 'False', 'FALSE', 'y',
            'Y',
            'n', 'N', 'yes', 'Yes', 'no', 'No', 'on', 'On', 'off', 'Off'}


def _scalar(v):
    if v is None:
        return '~'
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    s = str(v)
    if s and _PLAIN.match(s) and s not in _SPECIAL and not _looks_numeric(s):
        return s
    return '"' + s.replace('\\', '\\\\').replace('"', '\\"').replace('\n', '\\n') + '"'


def _looks_numeric(s):
    try:
        float(s)
        return True
    except ValueError:
        return False


def _emit(value, indent, lines, first_prefix=None):
    """Append lines for value (a dict or list) at indent; first_prefix replaces the first line's
    indent."""
    pad = ' ' * indent
    items = list(value.items()) if isinstance(value, dict) else list(value)
    for i, item in enumerate(items):
        lead = first_prefix if (i == 0 and first_prefix is not None) else pad
        if isinstance(value, dict):
            k, v = item
            head = f'{lead}{k}:'
            if isinstance(v, (dict, list)):
                lines.append(head)
                if v:
                    _emit(v, indent + 2, lines)
                else:
                    lines.append(' ' * (indent + 2) + ('{}' if isinstance(v, dict) else '[]'))
            else:
                lines.append(f'{head} {_scalar(v)}')
        else:
            v = item
            if isinstance(v, dict) and v:
                _emit(v, indent + 2, lines, first_prefix=f'{lead}- ')
            elif isinstance(v, list) and v:
                _emit(v, indent + 2, lines, first_prefix=f'{lead}- ')
            else:
                lines.append(f'{lead}- ' + (_scalar(v) if not isinstance(v, (dict, list))
                                            else ('{}' if isinstance(v, dict) else '[]')))


def dump(value):
    """YAML text as yaml-cpp's Dump writes it (block style, 2-space indent, no trailing newline).
    """
    if isinstance(value, (dict, list)):
        if not value:
            return '{}' if isinstance(value, dict) else '[]'
        lines = []
        _emit(value, 0, lines)
        return '\n'.join(lines)
    return _scalar(value)


def dump_qos_profiles(profiles):
    """The channel metadata string `offered_qos_profiles` (rosbag2 serialize_rclcpp_qos_vector,
    v9)."""
    return dump([normalize_qos(p) for p in profiles])


def bag_metadata(topics, files, storage_identifier='mcap', compression_format='',
                 compression_mode='', custom_data=None, ros_distro='jazzy'):
    """BagMetadata v9 as a dict in rosbag2's key order.

    topics: [{'name', 'type', 'serialization_format', 'offered_qos_profiles',
    'type_description_hash', 'message_count'}]; files: [{'path', 'starting_time' ns, 'duration' ns,
    'message_count'}].
    """
    starts = [f['starting_time'] for f in files if f['message_count']]
    ends = [f['starting_time'] + f['duration'] for f in files if f['message_count']]
    start = min(starts) if starts else 0
    duration = (max(ends) - start) if ends else 0
    return {
        'version': VERSION,
        'storage_identifier': storage_identifier,
        'duration': {'nanoseconds': int(duration)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(sum(f['message_count'] for f in files)),
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t['name'],
                'type': t['type'],
                'serialization_format': t.get('serialization_format', 'cdr'),
                'offered_qos_profiles': [normalize_qos(p)
                                         for p in t.get('offered_qos_profiles', [])],
                'type_description_hash': t.get('type_description_hash', ''),
            }, 'message_count': int(t['message_count'])}
            for t in topics],
        'compression_format': compression_format,
        'compression_mode': compression_mode,
        'relative_file_paths': [f['path'] for f in files],
        'files': [{'path': f['path'],
                   'starting_time': {'nanoseconds_since_epoch': int(f['starting_time'])},
                   'duration': {'nanoseconds': int(f['duration'])},
                   'message_count': int(f['message_count'])} for f in files],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ros_distro,
    }


def metadata_file_text(metadata):
    """Content of metadata.yaml (MetadataIo::write_metadata)."""
    return dump({'rosbag2_bagfile_information': metadata})
