"""Message definitions as rosbag2 stores them in MCAP schemas (ROS-free).

rosbag2 (rosbag2_cpp LocalMessageDefinitionSource, Jazzy) builds a schema's text from the .msg
files of the installed packages: the root .msg verbatim, then every dependency once, depth first in
sorted order, each preceded by a newline, a line of 80 '=' and `MSG: pkg/Type`. This module
reproduces that from the same .msg files (found through AMENT_PREFIX_PATH, which
fo_control_ros/__init__ derives for a venv install), and looks up the RIHS01 type hash in the .json
that rosidl installs next to each .msg.
"""
import json
import os
import re
import sys
from functools import lru_cache

import fo_control_ros  # noqa: F401  (derives AMENT_PREFIX_PATH for a pip/venv install)

SEPARATOR = '=' * 80
# The same expressions rosbag2 uses (local_message_definition_source.cpp).
_PACKAGE_TYPENAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                         'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'})


class DefinitionNotFound(LookupError):
    """No .msg file for a type in any ament prefix."""


def prefixes():
    """Ament prefixes to search, in precedence order (AMENT_PREFIX_PATH, then this interpreter's).
    """
    out = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in out:
        out.append(sys.prefix)
    return out


def split_type(type_name):
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type'); ValueError for anything else."""
    m = _PACKAGE_TYPENAME.match(type_name)
    if not m:
        raise ValueError(f'message type {type_name!r} is not of the form pkg/msg/Type')
    return m.group(1), m.group(2)


def normalize_type(type_name):
    """'pkg/Type' -> 'pkg/msg/Type' (the form rosbag2 stores as schema name and topic type)."""
    pkg, name = split_type(type_name)
    return f'{pkg}/msg/{name}'


def _share_file(pkg, name, ext):
    for prefix in prefixes():
        path = os.path.join(prefix, 'share', pkg, 'msg', name + ext)
        if os.path.isfile(path):
            return path
    raise DefinitionNotFound(f'no {pkg}/msg/{name}{ext} under share/ of {prefixes()}')


@lru_cache(maxsize=None)
def msg_text(type_name):
    """The .msg file content of a type, verbatim."""
    pkg, name = split_type(type_name)
    with open(_share_file(pkg, name, '.msg'), encoding='utf-8', newline='') as f:
        return f.read()


def dependencies(text, package):
    """Types a .msg text refers to, as rosbag2 parses them (sorted set of 'pkg/Type')."""
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)


@lru_cache(maxsize=None)
def full_text(type_name):
    """The schema text rosbag2 writes for type_name (encoding 'ros2msg')."""
    seen = set()

    def append(t, depth):
        if depth <= 0:
            raise ValueError(f'max recursion depth reached resolving definition of {type_name}')
        text = msg_text(t)
        pkg = split_type(t)[0]
        for dep in dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                text += '\n' + SEPARATOR + '\n' + 'MSG: ' + dep + '\n' + append(dep, depth - 1)
        return text

    return append(type_name, 50)


@lru_cache(maxsize=None)
def type_hash(type_name):
    """RIHS01_... hash of the type from its installed .json, '' if unavailable."""
    pkg, name = split_type(type_name)
    try:
        path = _share_file(pkg, name, '.json')
    except DefinitionNotFound:
        return ''
    with open(path, encoding='utf-8') as f:
        data = json.load(f)
    want = f'{pkg}/msg/{name}'
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == want:
            return entry.get('hash_string', '')
    return ''
