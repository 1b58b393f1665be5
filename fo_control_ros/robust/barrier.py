"""Asymmetric barrier Lyapunov function (BLF) of source 001, eq. 24, elementwise for any shape.

  V(z) = z^2 / (F_u - z) + z^2 / (F_l + z),   -F_l < z < F_u,  F_l, F_u > 0

V is finite only inside (-F_l, F_u) and grows without bound at either end, so a design that keeps
V bounded keeps z inside: with F_l = kappa_low P(t), F_u = kappa_high P(t) (ppf.py) this is the
prescribed-performance envelope, with constant F it is a state constraint. One non-piecewise
function covers the symmetric and the asymmetric case.

  blf_value(z, F_l, F_u)        V
  blf_gain(z, F_l, F_u)         H with dV/dz = H z:
                                H = (2 F_u - z)/(F_u - z)^2 + (2 F_l + z)/(F_l + z)^2  (> 0)
  blf_width_partials(z, F_l, F_u) -> (dV/dF_l, dV/dF_u) = (-z^2/(F_l+z)^2, -z^2/(F_u-z)^2)
  blf_rate_gain(z, F_l, F_u, dF_l, dF_u)
                                N with (dV/dF_l) dF_l + (dV/dF_u) dF_u = -N z^2, i.e.
                                N = dF_l/(F_l+z)^2 + dF_u/(F_u-z)^2. A virtual control that
                                contains + z N / H cancels the moving-envelope term M = -N z^2 of
                                dV/dt = H z dz/dt + M (M is quadratic in z, so M / (H z) has no
                                singularity at z = 0). dF may be a fractional derivative D^alpha F:
                                source 001 applies the same chain rule to D^alpha V (Lemma 2).

z outside (-F_l, F_u) (or a width <= 0) raises ValueError: the barrier has no value there.
check=False skips the checks (a controller's inner loop that has already checked its state).
"""
import numpy as np

from ._checks import finite_array


def _args(z, F_l, F_u, check=True):
    if not check:
        return z, F_l, F_u
    z = finite_array(z, 'z')
    F_l = finite_array(F_l, 'F_l')
    F_u = finite_array(F_u, 'F_u')
    if np.any(F_l <= 0) or np.any(F_u <= 0):
        raise ValueError(f'F_l and F_u must be > 0, got F_l={F_l!r}, F_u={F_u!r}')
    if not np.all((z > -F_l) & (z < F_u)):
        raise ValueError(f'z must be inside the barrier (-F_l, F_u) = (-{F_l}, {F_u}), got {z!r}')
    return z, F_l, F_u


def blf_value(z, F_l, F_u, check=True):
    z, F_l, F_u = _args(z, F_l, F_u, check)
    return z * z / (F_u - z) + z * z / (F_l + z)


def blf_gain(z, F_l, F_u, check=True):
    z, F_l, F_u = _args(z, F_l, F_u, check)
    return (2.0 * F_u - z) / (F_u - z) ** 2 + (2.0 * F_l + z) / (F_l + z) ** 2


def blf_width_partials(z, F_l, F_u, check=True):
    z, F_l, F_u = _args(z, F_l, F_u, check)
    return -(z / (F_l + z)) ** 2, -(z / (F_u - z)) ** 2


def blf_rate_gain(z, F_l, F_u, dF_l, dF_u, check=True):
    z, F_l, F_u = _args(z, F_l, F_u, check)
    if check:
        dF_l = finite_array(dF_l, 'dF_l')
        dF_u = finite_array(dF_u, 'dF_u')
    return dF_l / (F_l + z) ** 2 + dF_u / (F_u - z) ** 2
