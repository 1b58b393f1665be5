"""Oustaloup recursive approximation of s^alpha on [wb, wh] as an integer-order state space.

    s^alpha ~ K prod_{k=-N}^{N} (s + w'_k) / (s + w_k),   K = wh^alpha,
    w'_k = wb (wh/wb)^((k + N + (1 - alpha)/2) / (2N + 1)),
    w_k  = wb (wh/wb)^((k + N + (1 + alpha)/2) / (2N + 1)),
i.e. 2N + 1 zero/pole pairs (state dimension 2N + 1), biproper (D = K). alpha in [-1, 1], not 0:
negative alpha approximates the fractional integral s^-|alpha|. Returned as (A, B, C, D) from
scipy.signal.zpk2ss; oustaloup_zpk gives zeros, poles and gain.
"""
import math

import numpy as np
from scipy import signal

from ._checks import check_positive


def oustaloup_zpk(alpha, wb, wh, N=5):
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f'alpha must be a number in [-1, 1], not 0, got {alpha!r}') from None
    if not (math.isfinite(a) and -1.0 <= a <= 1.0 and a != 0.0):
        raise ValueError(f'alpha must be in [-1, 1] and not 0, got {alpha!r}')
    wb = check_positive(wb, 'wb')
    wh = check_positive(wh, 'wh')
    if not wh > wb:
        raise ValueError(f'wh must be > wb, got wb={wb!r}, wh={wh!r}')
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or not 1 <= N <= 20:
        raise ValueError(f'N must be an int in [1, 20], got {N!r}')
    k = np.arange(-N, N + 1)
    r = wh / wb
    wz = wb * r ** ((k + N + 0.5 * (1 - a)) / (2 * N + 1))
    wp = wb * r ** ((k + N + 0.5 * (1 + a)) / (2 * N + 1))
    return -wz, -wp, wh ** a


def oustaloup(alpha, wb, wh, N=5):
    """(A, B, C, D) of the Oustaloup filter approximating s^alpha on [wb, wh]."""
    z, p, k = oustaloup_zpk(alpha, wb, wh, N)
    A, B, C, D = signal.zpk2ss(z, p, k)
    return A, B, C, D
