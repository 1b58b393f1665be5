"""Batch (whole-series) versions of the exact operators, by FFT convolution: O(n log n).

They apply exactly the weights of the streaming method='exact' operators to a series x[0..n-1]
along axis 0, and serve as fast oracles for long runs (1e5..1e6 samples).
"""
import numpy as np
from scipy.signal import fftconvolve
from scipy.special import rgamma

from . import weights as W
from ._checks import check_alpha, check_positive


def _series(x):
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[0] < 1:
        raise ValueError(f'x must be a series with samples along axis 0, got shape {x.shape}')
    if not np.all(np.isfinite(x)):
        raise ValueError('x must be finite (no NaN/Inf)')
    return x


def _conv(w, x):
    w = w.reshape((-1,) + (1,) * (x.ndim - 1))
    return fftconvolve(w, x, axes=0)[:x.shape[0]]


def rl_integral(x, alpha, h, rule='trapezoid'):
    """I^alpha x at every t_n by product integration (trapezoid or rectangle), I_0 = 0."""
    x, a, h = _series(x), check_alpha(alpha), check_positive(h, 'h')
    n = x.shape[0]
    out = np.zeros_like(x)
    if n < 2:
        return out
    lags = np.arange(n - 1)
    if rule == 'trapezoid':
        A, B = W.trapezoid_weights(a, lags)
        s = W.scaled_rl(a, h)
        out[1:] = s * (_conv(A, x[:-1]) + _conv(B, x[1:]))
    elif rule == 'rectangle':
        out[1:] = h ** a * rgamma(a + 1.0) * _conv(W.rectangle_weights(a, lags), x[:-1])
    else:
        raise ValueError(f"rule must be 'trapezoid' or 'rectangle', got {rule!r}")
    return out


def caputo_l1(x, alpha, h):
    """L1 Caputo derivative at every t_n (0 at t_0)."""
    x, a, h = _series(x), check_alpha(alpha), check_positive(h, 'h')
    out = np.zeros_like(x)
    if x.shape[0] < 2:
        return out
    b = W.l1_weights(a, np.arange(x.shape[0] - 1))
    out[1:] = W.scaled_l1(a, h) * _conv(b, np.diff(x, axis=0))
    return out


def gl_derivative(x, alpha, h):
    """Grünwald-Letnikov derivative at every t_n."""
    x, a, h = _series(x), check_alpha(alpha), check_positive(h, 'h')
    return h ** -a * _conv(W.gl_weights(a, x.shape[0]), x)
