"""Prescribed-performance function with a settling-time regulator, and its error transformation.

Source 001, eqs 8-9 (docs/papers/README_fractional.md):

  settling-time regulator  zeta(t) = ((T - t) / T)^(2 m)  for 0 <= t <= T,   0 for t > T
  performance function     P(t)    = (1 - k_a) zeta(t) + k_a,                 k_a in (0, 1)

P falls from 1 at t = 0 to k_a at t = T and stays there: unlike the usual exponential envelope it
reaches its final width at a time T chosen by the designer, independent of the control gains.
With the asymmetric widths kappa_low, kappa_high > 0 the envelope of an error z is

  -kappa_low P(t) < z(t) < kappa_high P(t),

so for t >= T the error is inside (-kappa_low k_a, kappa_high k_a) (the paper picks
k_a = min(eps / kappa_low, eps / kappa_high) for |z| < eps after T). The paper's m is a positive
integer with 2 m > n + 1 (n = the system's relative degree); any real m > 0.5 keeps P continuously
differentiable at T and is accepted (its example 1 uses m = 3.2).

API (any array shape: t scalar or array; z and the kappas broadcast together, e.g. one entry per
attitude axis):

  pf = PerformanceFunction(T=2.0, k_a=0.45, m=3.2, kappa_low=0.35, kappa_high=0.35)
  pf.value(t), pf.dot(t)            P(t) and dP/dt
  pf.bounds(t) -> (lower, upper)    -kappa_low P(t), kappa_high P(t)
  pf.final_bounds                   (-kappa_low k_a, kappa_high k_a): the envelope for t >= T
  pf.inside(z, t) -> bool array     strictly inside the envelope
  pf.transform(z, t) -> eps         error transformation (below); ValueError outside the envelope
                                    unless saturate=True (then z is pulled just inside it)
  pf.transform_derivatives(z, t) -> (d eps / d z, d eps / d t)
  pf.inverse(eps, t) -> z           z for a transformed error (inside the envelope; on its edge
                                    only when |eps| is so large that the result rounds to it)

Error transformation: with F_l = kappa_low P, F_u = kappa_high P,

  eps = 1/2 ln( F_u (F_l + z) / (F_l (F_u - z)) ),

a smooth increasing map of (-F_l, F_u) onto the real line with eps(0) = 0 and
d eps/d z = 1/2 (1/(F_l + z) + 1/(F_u - z)). A controller that keeps eps bounded keeps z inside the
envelope, whatever the bound on eps is: this is how an attitude loop states "the angle error
stays within kappa P(t)". The barrier-Lyapunov form of the same envelope (as source 001 uses it)
is in barrier.py.

Bad parameters (T <= 0, k_a outside (0, 1), m <= 0.5, a width <= 0, NaN) raise ValueError naming
the parameter and its range.
"""
import numpy as np

from ._checks import finite_array, in_open, positive, positive_array


def settling_regulator(t, T, m):
    """zeta(t) = ((T - t)/T)^(2m) on [0, T], 0 after (t < 0 is refused)."""
    T = positive(T, 'T')
    m = _check_m(m)
    t = _check_t(t)
    s = np.clip((T - t) / T, 0.0, 1.0)
    return s ** (2.0 * m)


def settling_regulator_dot(t, T, m):
    """d zeta / dt = -(2m / T) ((T - t)/T)^(2m - 1) on [0, T], 0 after."""
    T = positive(T, 'T')
    m = _check_m(m)
    t = _check_t(t)
    s = np.clip((T - t) / T, 0.0, 1.0)
    return -(2.0 * m / T) * s ** (2.0 * m - 1.0)


def _check_m(m):
    m = positive(m, 'm')
    if m <= 0.5:
        raise ValueError(f'm must be > 0.5 (P continuously differentiable at T), got {m!r}')
    return m


def _check_t(t):
    t = finite_array(t, 't')
    if np.any(t < 0.0):
        raise ValueError(f't must be >= 0 (time since the start of the envelope), got {t!r}')
    return t


class PerformanceFunction:
    """P(t) = (1 - k_a) zeta(t) + k_a and the envelope -kappa_low P < z < kappa_high P."""

    def __init__(self, T, k_a, m, kappa_low=1.0, kappa_high=1.0):
        self.T = positive(T, 'T')
        self.k_a = in_open(k_a, 0.0, 1.0, 'k_a')
        self.m = _check_m(m)
        self.kappa_low = positive_array(kappa_low, 'kappa_low')
        self.kappa_high = positive_array(kappa_high, 'kappa_high')
        try:
            np.broadcast(self.kappa_low, self.kappa_high)
        except ValueError:
            raise ValueError(f'kappa_low {self.kappa_low.shape} and kappa_high '
                             f'{self.kappa_high.shape} must broadcast together') from None

    # -- the envelope ------------------------------------------------------------------------
    def value(self, t):
        return (1.0 - self.k_a) * settling_regulator(t, self.T, self.m) + self.k_a

    def dot(self, t):
        return (1.0 - self.k_a) * settling_regulator_dot(t, self.T, self.m)

    def bounds(self, t):
        """(lower, upper) = (-kappa_low P(t), kappa_high P(t))."""
        P = self.value(t)
        return -self.kappa_low * P, self.kappa_high * P

    @property
    def final_bounds(self):
        return -self.kappa_low * self.k_a, self.kappa_high * self.k_a

    def widths(self, t):
        """(F_l, F_u) = (kappa_low P(t), kappa_high P(t)) > 0."""
        P = self.value(t)
        return self.kappa_low * P, self.kappa_high * P

    def inside(self, z, t):
        z = finite_array(z, 'z')
        Fl, Fu = self.widths(t)
        return (z > -Fl) & (z < Fu)

    # -- error transformation ----------------------------------------------------------------
    def _z_checked(self, z, t, saturate):
        z = finite_array(z, 'z')
        Fl, Fu = self.widths(t)
        if saturate:
            margin = 1e-9
            z = np.clip(z, -Fl * (1.0 - margin), Fu * (1.0 - margin))
        elif not np.all((z > -Fl) & (z < Fu)):
            raise ValueError(f'z must be inside the performance envelope (-{Fl}, {Fu}) at '
                             f't={t!r}, '
                             f'got {z!r}')
        return z, Fl, Fu

    def transform(self, z, t, saturate=False):
        """eps = 1/2 ln(F_u (F_l + z) / (F_l (F_u - z)))."""
        z, Fl, Fu = self._z_checked(z, t, saturate)
        return 0.5 * (np.log1p(z / Fl) - np.log1p(-z / Fu))

    def transform_derivatives(self, z, t, saturate=False):
        """(d eps/d z, d eps/d t) at (z, t); d/dt through P (the kappas are constant)."""
        z, Fl, Fu = self._z_checked(z, t, saturate)
        deps_dz = 0.5 * (1.0 / (Fl + z) + 1.0 / (Fu - z))
        P = self.value(t)
        # d eps/d F_l = -z / (2 F_l (F_l + z)), d eps/d F_u = -z / (2 F_u (F_u - z)), F = kappa P
        deps_dP = -0.5 * z * (1.0 / (Fl + z) + 1.0 / (Fu - z)) / P
        return deps_dz, deps_dP * self.dot(t)

    def inverse(self, eps, t):
        """z with transform(z, t) == eps."""
        eps = finite_array(eps, 'eps')
        Fl, Fu = self.widths(t)
        r = np.exp(2.0 * np.clip(eps, -350.0, 350.0))
        return Fl * Fu * (r - 1.0) / (Fu + r * Fl)
