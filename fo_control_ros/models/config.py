"""Validation helpers for vehicle / scenario / plant-option mappings.

Every error is a ConfigError (a ValueError) whose message names the file (when known), the key
path and the reason, e.g. `sim/scenarios/x.yaml: plant.dead_zone.m_r: must be > 0, got -1`.
"""
import copy
import math
import os

import numpy as np
import yaml


class ConfigError(ValueError):
    def __init__(self, key: str, reason: str, file: str | None = None):
        self.key, self.reason, self.file = key, reason, file
        where = f'{file}: ' if file else ''
        super().__init__(f'{where}{key}: {reason}' if key else f'{where}{reason}')

    def in_file(self, file: str) -> 'ConfigError':
        return self if self.file else ConfigError(self.key, self.reason, file)


def join(prefix: str, key) -> str:
    return f'{prefix}.{key}' if prefix else str(key)


# parsed files by (path, inode, size, mtime): a campaign builds the same vehicle and scenario
# files for every cell, and parsing them cost more than flying a compiled cell's setup
_PARSED: dict = {}
_PARSED_MAX = 256


def load_yaml(path: str) -> dict:
    """The mapping of a YAML file (a fresh copy; parsed once per process while the file is
    unchanged)."""
    try:
        st = os.stat(path)
        key = (os.path.abspath(path), st.st_ino, st.st_size, st.st_mtime_ns)
    except OSError:
        key = None
    if key in _PARSED:
        return copy.deepcopy(_PARSED[key])
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ConfigError('', f'not valid YAML ({exc})', path) from None
    if not isinstance(data, dict):
        raise ConfigError('', f'top level must be a mapping, got {type(data).__name__}', path)
    if key is not None:
        if len(_PARSED) >= _PARSED_MAX:
            _PARSED.clear()
        _PARSED[key] = copy.deepcopy(data)
    return data


def resolve(name_or_path: str, folder: str, kind: str) -> str:
    """A file path as given, or share/sim/<folder>/<name>.yaml for a bare name."""
    from fo_control_ros.paths import share_path
    if os.path.sep in str(name_or_path) or str(name_or_path).endswith(('.yaml', '.yml')):
        path = str(name_or_path)
    else:
        path = share_path('sim', folder, f'{name_or_path}.yaml')
    if not os.path.isfile(path):
        known = available(folder)
        raise FileNotFoundError(
            f'{kind} {name_or_path!r} not found ({path}); known: {", ".join(known) or "none"}')
    return path


def available(folder: str) -> list:
    from fo_control_ros.paths import share_path
    try:
        d = share_path('sim', folder)
    except FileNotFoundError:
        return []
    return sorted(f[:-5] for f in os.listdir(d) if f.endswith('.yaml')) if os.path.isdir(d) else []


def check_keys(mapping, allowed, prefix: str):
    if not isinstance(mapping, dict):
        raise ConfigError(prefix, f'must be a mapping, got {type(mapping).__name__}')
    unknown = sorted(set(mapping) - set(allowed))
    if unknown:
        raise ConfigError(join(prefix, unknown[0]),
                          f'unknown key (allowed: {", ".join(sorted(allowed))})')


def number(value, key: str, lo=None, hi=None, lo_open=False, integer=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(key, f'must be a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(key, f'must be finite, got {value!r}')
    if integer and v != int(v):
        raise ConfigError(key, f'must be an integer, got {value!r}')
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ConfigError(key, f'must be {">" if lo_open else ">="} {lo}, got {value!r}')
    if hi is not None and v > hi:
        raise ConfigError(key, f'must be <= {hi}, got {value!r}')
    return int(v) if integer else v


def vector(value, key: str, n: int = 3, lo=None, hi=None, lo_open=False,
           broadcast=False) -> np.ndarray:
    """A list of n numbers (or one number if broadcast)."""
    if broadcast and not isinstance(value, (list, tuple)):
        return np.full(n, number(value, key, lo, hi, lo_open))
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(key,
                          f'must be a list of {n} numbers{" or one number" if broadcast else ""}, '
                          f'got {value!r}')
    return np.array([number(v, f'{key}[{i}]', lo, hi, lo_open) for i, v in enumerate(value)])


def choice(value, key: str, choices) -> str:
    if value not in choices:
        raise ConfigError(key, f'must be one of {", ".join(map(str, choices))}, got {value!r}')
    return value


def boolean(value, key: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(key, f'must be true or false, got {value!r}')
    return value
