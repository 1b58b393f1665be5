"""CDR encoding and decoding through one library: rosbags' public typestore API (ROS-free).

`encode` turns a message given as nested dicts and lists (field names as in the .msg files) into
CDR bytes with the Jazzy typestore's `serialize_cdr`; `Decoder` turns CDR bytes back into rosbags
message objects with `deserialize_cdr`, registering types a bag brings in its schema text. The
same store does both, so what the offline writer encodes is what every reader here decodes.
"""
from functools import lru_cache

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

SEPARATOR = '\n' + '=' * 80 + '\n'   # between the .msg texts of a rosbag2 schema
# numpy dtypes rosbags wants for arrays and sequences of primitives
_DTYPES = {'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'int8': np.int8,
           'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32,
           'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64,
           'float32': np.float32, 'float64': np.float64}


@lru_cache(maxsize=None)
def typestore():
    """The ROS 2 Jazzy typestore (shared: types registered once serve every caller)."""
    return get_typestore(Stores.ROS2_JAZZY)


def build(type_name, value):
    """A rosbags message object of `type_name` from nested dicts/lists; every field is required."""
    return _builder(type_name)(value)


@lru_cache(maxsize=None)
def _builder(type_name):
    # One converter a type, made once: a generic walk of the field table per message costs
    # more than the serialisation itself.
    store = typestore()
    if type_name not in store.types:
        raise ValueError(f'message type {type_name!r} is not in the Jazzy typestore')
    cls = store.types[type_name]
    fields = [(name, _converter(desc)) for name, desc in store.fielddefs[type_name][1]]

    def make(value):
        if len(value) != len(fields) or any(name not in value for name, _ in fields):
            missing = [name for name, _ in fields if name not in value]
            extra = sorted(set(value) - {name for name, _ in fields})
            raise ValueError(f'{type_name}: missing fields {missing}, unknown fields {extra}')
        return cls(**{name: conv(value[name]) for name, conv in fields})

    return make


def _converter(desc):
    kind, sub = desc
    if kind == Nodetype.NAME:
        return _builder(sub)
    if kind == Nodetype.BASE:
        return _same
    element, _ = sub    # ARRAY or SEQUENCE: (element, length)
    if element[0] == Nodetype.BASE and element[1][0] in _DTYPES:
        dtype = _DTYPES[element[1][0]]
        return lambda v: np.asarray(v, dtype=dtype)
    conv = _converter(element)
    return lambda v: [conv(e) for e in v]


def _same(v):
    return v


def encode(type_name, value):
    """CDR bytes (little endian, as rclpy publishes) of a message given as nested dicts."""
    return bytes(typestore().serialize_cdr(build(type_name, value), type_name))


def decode(data, type_name):
    """A rosbags message object from CDR bytes of a type the typestore knows."""
    return typestore().deserialize_cdr(data, type_name)


class Decoder:
    """CDR bytes -> Python objects, registering types from a bag's schema text when the store
    lacks them. No ROS needed."""

    def __init__(self):
        # a store of its own: types one bag registers do not leak into another's decoding
        self.store = get_typestore(Stores.ROS2_JAZZY)
        self._checked = set()

    def register(self, type_name, definition):
        if type_name in self._checked:
            return
        self._checked.add(type_name)
        if type_name in self.store.types or not definition:
            return
        types = {}
        for i, part in enumerate(definition.split(SEPARATOR)):
            if i == 0:
                types.update(get_types_from_msg(part, type_name))
            else:
                head, _, body = part.partition('\n')
                name = head.removeprefix('MSG: ').strip()
                pkg, _, t = name.rpartition('/')
                full = name if '/msg/' in name else f'{pkg}/msg/{t}'
                types.update(get_types_from_msg(body, full))
        self.store.register({k: v for k, v in types.items() if k not in self.store.types})

    def decode(self, data, type_name):
        return self.store.deserialize_cdr(data, type_name)
