"""Sum-of-exponentials (SOE) approximation of the fractional kernels.

A completely monotone kernel is a Laplace integral K(t) = int_0^inf e^(-s t) s^gamma psi(s) ds with
psi smooth. We discretise that integral:
  * on [0, s0] (s0 = c0 / T) by Gauss-Jacobi quadrature with the weight s^gamma (the slowly
    decaying modes that carry the long memory),
  * on [s0, s_max] on the log axis s = e^y by composite Gauss-Legendre panels,
  * s_max from the incomplete-gamma tail at t_min,
which gives K(t) ~ sum_i w_i e^(-s_i t). The node counts are searched so that the relative kernel
error max |K_soe(t) - K(t)| / |K(t)| over t in [t_min, T] (checked on a dense log grid) is <= eps;
the smallest total number of exponentials that passes is kept. Results are cached.

Kernels:
  power(beta):  t^(beta-1)/Gamma(beta) = sin(pi beta)/pi int s^-beta e^(-s t) ds   (beta in (0,1))
                beta = alpha for the RL integral, beta = 1-alpha for the Caputo (L1) kernel.
  gl(alpha):    the Grünwald-Letnikov weights themselves, w_k = (-1)^k binom(alpha, k)
                = -sin(pi alpha)/pi int_0^inf e^(-s k) e^(s alpha) (1 - e^-s)^alpha ds  (k >= 1),
                approximated for integer k in [k_min, K].
Beyond T the SOE kernel keeps decaying exponentially (its slowest rate is ~1/T) while the true
kernel decays like a power: the approximation under-weights memory older than T; it stays a
positive (for the power kernels) combination of decaying exponentials, so it is stable.
"""
import functools
import math

import numpy as np
from scipy.special import gammainccinv, gammaln, roots_jacobi

from ._checks import check_eps


def _grid(tmin, tmax, integer=False):
    t = np.geomspace(tmin, tmax, 600)
    if integer:
        t = np.unique(np.round(np.concatenate((np.arange(tmin, min(tmax, tmin + 60) + 1), t))))
    return t


def _power_kernel(beta, t):
    return np.exp((beta - 1.0) * np.log(t) - gammaln(beta))


def _gl_kernel(alpha, k):
    # Recurrence in extended precision: gammaln differences lose ~1e-9 relative at k ~ 1e6.
    k = np.asarray(k, dtype=np.int64)
    j = np.arange(1, int(k.max()) + 1, dtype=np.longdouble)
    w = np.concatenate(([np.longdouble(1)], np.cumprod(1 - (np.longdouble(alpha) + 1) / j)))
    return w[k].astype(float)


def _nodes(gam, psi, s0, smax, n_jac, n_leg, width):
    """Quadrature nodes/weights of int_0^smax s^gam psi(s) e^(-s t) ds."""
    xj, wj = roots_jacobi(n_jac, 0.0, gam)          # weight (1+x)^gam on [-1, 1]
    sj = 0.5 * s0 * (xj + 1.0)
    wj = wj * (0.5 * s0) ** (gam + 1.0) * psi(sj)
    y0, y1 = math.log(s0), math.log(smax)
    npan = max(1, int(math.ceil((y1 - y0) / width)))
    edges = np.linspace(y0, y1, npan + 1)
    xl, wl = np.polynomial.legendre.leggauss(n_leg)
    half = 0.5 * (edges[1:] - edges[:-1])
    mid = 0.5 * (edges[1:] + edges[:-1])
    y = (mid[:, None] + half[:, None] * xl[None, :]).ravel()
    wy = (half[:, None] * wl[None, :]).ravel()
    sl = np.exp(y)
    wl_ = wy * np.exp((gam + 1.0) * y) * psi(sl)
    return np.concatenate((sj, sl)), np.concatenate((wj, wl_))


def _max_rel_err(s, w, t, ref):
    approx = np.exp(-np.outer(t, s)) @ w
    return float(np.max(np.abs(approx - ref) / np.abs(ref)))


def _search(gam, psi, ref_fn, tmin, tmax, eps, tail_x, integer):
    t = _grid(tmin, tmax, integer)
    ref = ref_fn(t)
    best = None

    def ok(args):
        s, w = _nodes(gam, psi, *args)
        return _max_rel_err(s, w, t, ref) <= eps

    for c0 in (1.0, 2.0, 4.0):
        s0 = c0 / tmax
        smax = max(tail_x / tmin, 2.0 * s0)
        for width in (1.0, 1.5, 2.0, 3.0, 4.0, 6.0):
            npan = max(1, int(math.ceil((math.log(smax) - math.log(s0)) / width)))
            # Legendre and Jacobi errors are nearly independent: size one with the other generous.
            n_leg = next((n for n in range(2, 25) if ok((s0, smax, 14, n, width))), None)
            if n_leg is None:
                continue
            n_jac = next((n for n in range(2, 15) if ok((s0, smax, n, n_leg, width))), None)
            if n_jac is None:
                continue
            total = n_jac + npan * n_leg
            if best is None or total < best[0]:
                best = (total, (s0, smax, n_jac, n_leg, width))
    if best is None:
        raise ValueError(f'eps={eps!r} not reachable by the SOE construction on [{tmin}, {tmax}]; '
                         'use a larger eps (>= 1e-14)')
    s, w = _nodes(gam, psi, *best[1])
    return s, w, _max_rel_err(s, w, t, ref)


@functools.lru_cache(maxsize=64)
def _power_soe_unit(beta, ratio, eps):
    c = math.sin(math.pi * beta) / math.pi
    tail_x = float(gammainccinv(1.0 - beta, eps / 8.0)) * 1.05
    return _search(-beta, lambda s: np.full_like(s, c), lambda t: _power_kernel(beta, t),
                   1.0, ratio, eps, tail_x, False)


def power_kernel_soe(beta, tmin, tmax, eps):
    """(s, w, err): t^(beta-1)/Gamma(beta) ~ sum w e^(-s t) on [tmin, tmax], max rel. error err <=
    eps.

    beta = 1 is exact with one exponential of rate 0 (the constant kernel of the integer integral).
    """
    eps = check_eps(eps)
    if beta >= 1.0:
        return np.zeros(1), np.ones(1), 0.0
    ratio = float(tmax) / float(tmin)
    s, w, err = _power_soe_unit(float(beta), float(f'{ratio:.6g}'), eps)
    # scale from t in units of tmin: K(t) = tmin^(beta-1) K(t / tmin)
    return s / tmin, w * tmin ** (beta - 1.0), err


@functools.lru_cache(maxsize=64)
def gl_weights_soe(alpha, kmin, kmax, eps):
    """(r, c, err): GL weights w_k ~ sum c r^k for integer k in [kmin, kmax], rel. error err <=
    eps."""
    eps = check_eps(eps)
    c = -math.sin(math.pi * alpha) / math.pi

    def psi(s):
        # e^(s alpha) ((1 - e^-s)/s)^alpha, written to stay finite for tiny and large s
        return c * np.exp(alpha * s + alpha * np.log(-np.expm1(-s) / s))

    tail_x = float(gammainccinv(1.0 + alpha, eps / 8.0)) * 1.05 * kmin / (kmin - alpha)
    s, w, err = _search(alpha, psi, lambda k: _gl_kernel(alpha, k), float(kmin), float(kmax),
                        eps, tail_x, True)
    return np.exp(-s), w, err
