"""Convolution weights of the three discretisations (step h, lag index in samples).

All functions are vectorised over the lag array and avoid the cancellation of the textbook
difference formulas (k^p - (k-1)^p is computed with expm1/log1p, the product-integration
moments with Gauss-Legendre quadrature), so they stay accurate for lags up to 1e7 and more.

- Grünwald-Letnikov: w_j = (-1)^j binom(alpha, j), by the recurrence w_j = w_{j-1} (1 -
(alpha+1)/j). - L1 (Caputo): b_l = (l+1)^(1-alpha) - l^(1-alpha); D^alpha x(t_n) ~
h^-alpha/Gamma(2-alpha)
  sum_l b_l (x_{n-l} - x_{n-l-1}).
- Product integration of the Riemann-Liouville integral with piecewise-linear interpolation:
  interval j (from t_j to t_{j+1}) at lag l = n-1-j contributes A_l x_j^left + B_l x_{j+1}^right
  with
  A_l = h^alpha/Gamma(alpha) int_l^{l+1} tau^(alpha-1) (tau - l) dtau and
  B_l = h^alpha/Gamma(alpha) int_l^{l+1} tau^(alpha-1) (l + 1 - tau) dtau.
  A_l + B_l is the product-rectangle weight h^alpha/Gamma(alpha+1) ((l+1)^alpha - l^alpha).
"""
import numpy as np
from scipy.special import gamma, rgamma

_GL16 = np.polynomial.legendre.leggauss(16)
_GL6 = np.polynomial.legendre.leggauss(6)


def power_diff(p, k):
    """k^p - (k-1)^p for integer k >= 1, without cancellation."""
    k = np.asarray(k, dtype=float)
    out = np.ones_like(k)
    big = k >= 2
    kb = k[big]
    out[big] = -np.power(kb, p) * np.expm1(p * np.log1p(-1.0 / kb))
    return out


def gl_weights(alpha, n):
    """w_0..w_{n-1} of the Grünwald-Letnikov derivative (recurrence)."""
    j = np.arange(1, n, dtype=float)
    return np.concatenate(([1.0], np.cumprod(1.0 - (alpha + 1.0) / j)))[:n]


def l1_weights(alpha, lags):
    """b_l = (l+1)^(1-alpha) - l^(1-alpha) (not yet scaled by h^-alpha/Gamma(2-alpha))."""
    return power_diff(1.0 - alpha, np.asarray(lags, dtype=float) + 1.0)


def rectangle_weights(alpha, lags):
    """(l+1)^alpha - l^alpha (scale by h^alpha/Gamma(alpha+1))."""
    return power_diff(alpha, np.asarray(lags, dtype=float) + 1.0)


def trapezoid_weights(alpha, lags):
    """(A_l, B_l) / (h^alpha/Gamma(alpha)) for the left/right end of the interval at lag l."""
    lags = np.asarray(lags, dtype=float)
    A = np.empty_like(lags)
    B = np.empty_like(lags)
    zero = lags == 0
    A[zero] = 1.0 / (alpha + 1.0)                 # int_0^1 tau^alpha
    B[zero] = 1.0 / (alpha * (alpha + 1.0))       # int_0^1 tau^(alpha-1) (1 - tau)
    for sel, (x, w) in ((lags >= 1) & (lags < 40), _GL16), ((lags >= 40), _GL6):
        if not np.any(sel):
            continue
        s = 0.5 * (x + 1.0)                        # sigma in [0, 1]
        ker = np.power(lags[sel][:, None] + s[None, :], alpha - 1.0) * (0.5 * w)[None, :]
        A[sel] = ker @ s
        B[sel] = ker @ (1.0 - s)
    return A, B


def scaled_rl(alpha, h):
    return h ** alpha * rgamma(alpha)


def scaled_l1(alpha, h):
    return h ** (-alpha) * rgamma(2.0 - alpha)


def exact_power_rl(alpha, sigma, t):
    """I^alpha t^sigma = Gamma(sigma+1)/Gamma(sigma+1+alpha) t^(sigma+alpha)."""
    return gamma(sigma + 1.0) * rgamma(sigma + 1.0 + alpha) * np.power(t, sigma + alpha)


def exact_power_caputo(alpha, sigma, t):
    """C D^alpha t^sigma = Gamma(sigma+1)/Gamma(sigma+1-alpha) t^(sigma-alpha); 0 for sigma = 0."""
    if sigma == 0:
        return np.zeros_like(np.asarray(t, dtype=float))
    return gamma(sigma + 1.0) * rgamma(sigma + 1.0 - alpha) * np.power(t, sigma - alpha)


def exact_power_rld(alpha, sigma, t):
    """Riemann-Liouville (= Grünwald-Letnikov) derivative of t^sigma (t > 0)."""
    return gamma(sigma + 1.0) * rgamma(sigma + 1.0 - alpha) * np.power(t, sigma - alpha)
