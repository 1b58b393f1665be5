"""Szász-Mirakyan operator approximation (source 000, Lemma 3, eq. 4).

For f continuous on [0, inf) with a finite limit,

  S_mu(f, t) = sum_{k >= 0} f(k / mu) p_k(mu t),   p_k(s) = e^-s s^k / k!,

converges to f uniformly as mu -> inf. Truncated at N and written linear in parameters:

  S_mu,N(f, t) = theta^T phi(t),   theta_k = mu^k / k! f(k / mu),   phi_k(t) = t^k e^(-mu t)

(the paper's form with mu = 1: phi = [e^-t, t e^-t, ..., t^N e^-t]). In an adaptive design
theta is unknown and estimated online (e.g. D^q theta_hat = eta v phi - eta rho theta_hat,
source 000 eq. 39); phi is a known basis of the argument (time in source 000's example).

API
  szasz_basis(t, N, mu=1.0) -> phi (N + 1,)              (t >= 0 scalar; or (len(t), N + 1))
  szasz_weights(f, N, mu=1.0) -> theta (N + 1,)          the operator's own parameters
  szasz_operator(f, t, N, mu=1.0) -> S_mu,N(f, t)
Bad N (< 0 or not an int), mu <= 0 or t < 0 raise ValueError.
"""
import math

import numpy as np

from ._checks import finite_array, positive


def _check_N(N):
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 0 or N > 500:
        raise ValueError(f'N must be an int in [0, 500], got {N!r}')
    return int(N)


def szasz_basis(t, N, mu=1.0):
    N = _check_N(N)
    mu = positive(mu, 'mu')
    t = finite_array(t, 't')
    if np.any(t < 0):
        raise ValueError(f't must be >= 0, got {t!r}')
    k = np.arange(N + 1)
    tt = t[..., None]
    with np.errstate(divide='ignore'):
        logs = np.where(tt > 0, k * np.log(np.where(tt > 0, tt, 1.0)),
                        np.where(k == 0, 0.0, -np.inf))
    return np.exp(logs - mu * tt)


def szasz_weights(f, N, mu=1.0):
    N = _check_N(N)
    mu = positive(mu, 'mu')
    k = np.arange(N + 1)
    vals = np.array([float(f(kk / mu)) for kk in k])
    logc = k * math.log(mu) - np.array([math.lgamma(kk + 1.0) for kk in k])
    return np.exp(logc) * vals


def szasz_operator(f, t, N, mu=1.0):
    return szasz_basis(t, N, mu) @ szasz_weights(f, N, mu)
