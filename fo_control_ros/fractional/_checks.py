"""Argument checks shared by the fractional engine (ValueError naming the argument and its range).
"""
import math

import numpy as np


def check_alpha(alpha, name='alpha', allow_callable=False):
    """Order in (0, 1]; a callable q(t) is accepted where variable order is supported."""
    if callable(alpha):
        if not allow_callable:
            raise ValueError(f'{name}: variable order (callable) is only supported by '
                             "method='exact' or 'short'; got a callable with another method")
        return alpha
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number in (0, 1], got {alpha!r}') from None
    if not (math.isfinite(a) and 0.0 < a <= 1.0):
        raise ValueError(f'{name} must be in (0, 1], got {alpha!r}')
    return a


def check_order_value(a, t, name='alpha'):
    """Value of a variable order q(t) at time t: must lie in (0, 1]."""
    a = float(a)
    if not (math.isfinite(a) and 0.0 < a <= 1.0):
        raise ValueError(f'{name}(t) must be in (0, 1], got {a!r} at t={t!r}')
    return a


def check_positive(value, name):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}') from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
    return v


def check_eps(eps, name='eps'):
    v = check_positive(eps, name)
    if not (1e-15 <= v < 1.0):
        raise ValueError(f'{name} must be in [1e-15, 1), got {eps!r}')
    return v


def check_shape(shape, name='shape'):
    if isinstance(shape, (int, np.integer)):
        shape = (int(shape),)
    try:
        shape = tuple(int(s) for s in shape)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a tuple of positive ints (or () for a scalar), '
                         f'got {shape!r}') from None
    if any(s <= 0 for s in shape):
        raise ValueError(
            f'{name} must be a tuple of positive ints (or () for a scalar), got {shape!r}')
    return shape


def check_array(x, shape, name='x'):
    """Float array of exactly `shape` with finite entries (NaN/Inf are rejected, never propagated).
    """
    try:
        a = np.array(x, dtype=float)   # a copy: callers may reuse their buffers
    except (TypeError, ValueError):
        raise ValueError(
            f'{name} must be a finite numeric array of shape {shape}, got {x!r}') from None
    if a.shape != shape:
        if a.size == int(np.prod(shape)) and a.size == 1:
            a = a.reshape(shape)
        else:
            raise ValueError(f'{name} must have shape {shape}, got shape {a.shape}')
    # sum() is the cheap test (NaN/Inf propagate); only an overflowing sum needs the full check
    if not math.isfinite(a.sum()) and not np.isfinite(a).all():
        raise ValueError(f'{name} must be finite (no NaN/Inf), got {a!r}')
    return a


def check_method(method, allowed, name='method'):
    if method not in allowed:
        raise ValueError(
            f'{name} must be one of {", ".join(repr(m) for m in allowed)}, got {method!r}')
    return method
