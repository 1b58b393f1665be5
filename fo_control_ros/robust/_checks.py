"""Parameter checks for the robust components: a bad value is refused with its name and range."""
import math

import numpy as np

from fo_control_ros.fractional._checks import check_positive as positive  # noqa: F401 (re-export)


def in_open(value, lo, hi, name):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number in ({lo}, {hi}), got {value!r}') from None
    if not (math.isfinite(v) and lo < v < hi):
        raise ValueError(f'{name} must be in ({lo}, {hi}), got {value!r}')
    return v


def positive_array(value, name, shape=None):
    """Float array with every entry finite and > 0 (broadcast to `shape` when given)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be finite numbers > 0, got {value!r}') from None
    if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise ValueError(f'{name} must be finite numbers > 0, got {value!r}')
    if shape is not None:
        try:
            a = np.broadcast_to(a, shape).copy()
        except ValueError:
            raise ValueError(
                f'{name} must broadcast to shape {shape}, got shape {a.shape}') from None
    return a


def finite_array(value, name, shape=None):
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a finite numeric array, got {value!r}') from None
    if shape is not None and a.shape != tuple(shape):
        if a.size == int(np.prod(shape)):
            a = a.reshape(shape)
        else:
            raise ValueError(f'{name} must have shape {tuple(shape)}, got shape {a.shape}')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'{name} must be finite (no NaN/Inf), got {a!r}')
    return a
