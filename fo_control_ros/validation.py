"""The one parameter validator, shared by the ROS-free core (controllers, control/base.py) and the
nodes (nodes/common.py declares ROS parameters from the same ParamSpec and refuses with the same
reasons).

Rules, by the type of the spec's default:
    bool        True/False only (not 0/1)
    int         an integer; an integral float (3.0) is taken as 3; bounds lo/hi inclusive
    float       any finite int or float, stored as float; bounds lo/hi inclusive
    str         a string; with `choices`, one of them
    list        of numbers: the default's length, every element finite and within lo/hi, stored
                as floats; one number sets every element (a per-axis gain given once)
    list        of strings: a list of strings
A refusal is a ValueError whose text names the owner, the parameter, the value and what is
accepted.
"""
import difflib
import math
from typing import Any, Iterable

import numpy as np

KINDS = ('bool', 'int', 'float', 'str', 'float_list', 'str_list')


def _is_bool(v) -> bool:
    return isinstance(v, (bool, np.bool_))


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not _is_bool(v)


def is_number(v) -> bool:
    return (_is_int(v) or isinstance(v, (float, np.floating))) and not _is_bool(v)


def kind(default) -> str:
    """The parameter kind (one of KINDS) a spec's default stands for."""
    if _is_bool(default):
        return 'bool'
    if _is_int(default):
        return 'int'
    if isinstance(default, (float, np.floating)):
        return 'float'
    if isinstance(default, str):
        return 'str'
    if isinstance(default, (list, tuple, np.ndarray)):
        items = list(default)
        if items and all(isinstance(x, str) for x in items):
            return 'str_list'
        return 'float_list'   # gains written as [1, 1, 1] are reals
    raise ValueError(f'unsupported parameter default {default!r} ({type(default).__name__})')


def range_text(spec) -> str:
    """What a spec accepts, in words: 'a number in [0, 10]', 'one of 'asc', 'pid''..."""
    k = kind(spec.default)
    if spec.choices is not None:
        return 'one of ' + ', '.join(repr(c) for c in spec.choices)
    if k == 'bool':
        return 'true or false'
    if k == 'str':
        return 'a string'
    if k == 'str_list':
        return 'a list of strings'
    lo = '-inf' if spec.lo is None else f'{spec.lo:g}'
    hi = 'inf' if spec.hi is None else f'{spec.hi:g}'
    what = {'int': 'an integer',
            'float': 'a number'}.get(k) or f'a list of {len(spec.default)} numbers'
    return f'{what} in [{lo}, {hi}]'


def validate(spec, value: Any, owner: str = '') -> Any:
    """`value` normalised to the spec's kind, or ValueError naming owner, parameter and range."""
    k = kind(spec.default)

    def bad(why=''):
        head = f'{owner}: ' if owner else ''
        return ValueError(f'{head}parameter {spec.name!r} = {value!r} refused{why}; '
                          f'accepted: {range_text(spec)}')

    def number(x):
        if not is_number(x):
            raise bad(f' ({type(x).__name__} is not a number)')
        x = float(x)
        if not math.isfinite(x):
            raise bad(' (not finite)')
        if (spec.lo is not None and x < spec.lo) or (spec.hi is not None and x > spec.hi):
            raise bad(' (out of range)')
        return x

    if k == 'bool':
        if not _is_bool(value):
            raise bad()
        out = bool(value)
    elif k == 'str':
        if not isinstance(value, str):
            raise bad()
        out = value
    elif k == 'int':
        x = number(value)
        if x != int(x):
            raise bad(' (must be an integer)')
        out = int(x)
    elif k == 'float':
        out = number(value)
    elif k == 'str_list':
        if isinstance(value, str) or not hasattr(value, '__iter__') or \
                not all(isinstance(x, str) for x in value):
            raise bad()
        out = [str(x) for x in value]
    else:
        n = len(spec.default)
        if is_number(value):
            items = [value] * n                  # one number sets every element
        elif isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
            raise bad()
        else:
            items = list(value)
        if len(items) != n:
            raise bad(f' (needs {n} elements, got {len(items)})')
        out = [number(x) for x in items]
    if spec.choices is not None and out not in spec.choices:
        raise bad()
    return out


def check(spec, value: Any, owner: str = '') -> str | None:
    """None if the value is accepted, else the refusal reason (validate()'s message)."""
    try:
        validate(spec, value, owner)
    except ValueError as exc:
        return str(exc)
    return None


def nearest(name: str, known: Iterable[str]) -> str | None:
    """The known name closest to a (mistyped) one, or None if nothing is close."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return close[0] if close else None


def unknown_text(name: str, known: Iterable[str]) -> str:
    """'unknown parameter 'gamma_p_ee' (did you mean 'gamma_p_e'?)'."""
    guess = nearest(name, known)
    return f'unknown parameter {name!r}' + (f' (did you mean {guess!r}?)' if guess else '')
