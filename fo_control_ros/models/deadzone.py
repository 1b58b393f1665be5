"""Asymmetric actuator dead zone (source 003, Zhou-Wen-Zhang 2006, eq. 3) and its smooth inverse
(eqs 4-5).

    u = DZ(v) = m_r (v - b_r)   if v >= b_r
                0               if b_l < v < b_r
                m_l (v - b_l)   if v <= b_l          (b_r >= 0 >= b_l, m_r, m_l > 0)

    v = DI(u) = (u + m_r b_r)/m_r phi_r(u) + (u + m_l b_l)/m_l phi_l(u)
    phi_r(u) = e^{u/eps} / (e^{u/eps} + e^{-u/eps}),  phi_l(u) = 1 - phi_r(u)

DZ(DI(u)) = u up to an error that decays like e^{-2|u|/eps} (source 003 eq. 13), so the inverse is
exact outside a smoothing region of a few eps around u = 0 (see `inverse_error_bound`). Parameters
are scalars or per-axis arrays (broadcast against the signal). This is the physical actuator
nonlinearity of the plant; the compensator a controller or a host applies is the one of
robust/deadzone_inverse.py (control/stages.py).
"""
from dataclasses import dataclass

import numpy as np


def _phi_r(u, eps):
    # e^{u/e}/(e^{u/e}+e^{-u/e}) = 1/(1+e^{-2u/e}), written without overflow.
    return 0.5 * (1.0 + np.tanh(np.asarray(u, float) / eps))


@dataclass
class DeadZone:
    m_r: np.ndarray | float = 1.0
    m_l: np.ndarray | float = 1.0
    b_r: np.ndarray | float = 0.0
    b_l: np.ndarray | float = 0.0

    def __post_init__(self):
        for name in ('m_r', 'm_l', 'b_r', 'b_l'):
            v = np.asarray(getattr(self, name), float)
            if not np.all(np.isfinite(v)):
                raise ValueError(f'dead zone {name} must be finite, got {v}')
            setattr(self, name, v)
        if np.any(self.m_r <= 0) or np.any(self.m_l <= 0):
            raise ValueError(
                f'dead zone slopes m_r, m_l must be > 0, got m_r={self.m_r}, m_l={self.m_l}')
        if np.any(self.b_r < 0):
            raise ValueError(f'dead zone break-point b_r must be >= 0, got {self.b_r}')
        if np.any(self.b_l > 0):
            raise ValueError(f'dead zone break-point b_l must be <= 0, got {self.b_l}')

    def __call__(self, v):
        """u = DZ(v), eq. 3."""
        v = np.asarray(v, float)
        return np.where(v >= self.b_r, self.m_r * (v - self.b_r),
                        np.where(v <= self.b_l, self.m_l * (v - self.b_l), 0.0))

    def inverse(self, u, eps: float):
        """v = DI(u), the smooth inverse of eqs 4-5 with smoothing width eps > 0."""
        if not eps > 0:
            raise ValueError(f'dead-zone inverse eps must be > 0, got {eps}')
        u = np.asarray(u, float)
        pr = _phi_r(u, eps)
        return (u + self.m_r * self.b_r) / self.m_r * pr + (
            u + self.m_l * self.b_l) / self.m_l * (1.0 - pr)

    def inverse_error_bound(self, u, eps: float):
        """Bound on |DZ(DI(u)) - u| for |u| large enough that DI(u) lies outside [b_l, b_r].

        For u > 0: DZ(DI(u)) - u = phi_l(u) [m_r/m_l u - u + m_r (b_l - b_r)]; mirror for u < 0.
        """
        u = np.asarray(u, float)
        pr = _phi_r(u, eps)
        ratio = np.where(u >= 0, self.m_r / self.m_l, self.m_l / self.m_r)
        m = np.where(u >= 0, self.m_r, self.m_l)
        small = np.where(u >= 0, 1.0 - pr, pr)
        return small * (np.abs(ratio - 1.0) * np.abs(u) + m * np.abs(self.b_r - self.b_l))


def smooth_inverse(u, m_r, m_l, b_r, b_l, eps):
    """Functional form of DeadZone(m_r, m_l, b_r, b_l).inverse(u, eps)."""
    return DeadZone(m_r, m_l, b_r, b_l).inverse(u, eps)
