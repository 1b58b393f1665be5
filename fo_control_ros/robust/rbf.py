"""Gaussian radial-basis-function (RBF) network: the linear-in-the-weights approximator
f(x) ~ theta^T S(x) of source 001 (section 4, eq. 15), for an input of any dimension.

  S_j(x) = exp(-|x - c_j|^2 / (2 w_j^2)),  j = 1..N   (centres c_j in R^d, widths w_j > 0)

API
  net = RBFNetwork(centres, widths)        centres (N, d) (or (N,) for d = 1), widths scalar or
                                           (N,)
  net = RBFNetwork.grid(lows, highs, points, width)   centres on a regular grid of the box
  net.basis(x) -> S (N,)                   x of shape (d,)
  net.value(theta, x) -> theta^T S(x)
  net.fit(X, y, ridge=1e-8) -> theta       least-squares weights for samples X (M, d), y (M,)
                                           (offline use: check that N and the widths can
                                           represent a function before it is adapted online)
  net.size, net.dim

An adaptive law supplies theta online, e.g. source 001 eq. 31:
D^alpha theta_hat = r H z S(x_hat) - sigma theta_hat. Bad centres/widths raise ValueError.
"""
import numpy as np

from ._checks import finite_array, positive, positive_array


class RBFNetwork:
    def __init__(self, centres, widths):
        c = finite_array(centres, 'centres')
        if c.ndim == 1:
            c = c[:, None]
        if c.ndim != 2 or c.shape[0] < 1:
            raise ValueError(f'centres must have shape (N, d) with N >= 1, got {c.shape}')
        self.centres = c
        self.size, self.dim = c.shape
        self.widths = positive_array(widths, 'widths', (self.size,))
        self._inv2w2 = 0.5 / self.widths ** 2

    @classmethod
    def grid(cls, lows, highs, points, width):
        lows = np.atleast_1d(finite_array(lows, 'lows'))
        highs = np.atleast_1d(finite_array(highs, 'highs'))
        if lows.shape != highs.shape or np.any(highs <= lows):
            raise ValueError(f'highs must exceed lows elementwise, got lows={lows!r}, '
                             f'highs={highs!r}')
        pts = np.broadcast_to(np.atleast_1d(points), lows.shape)
        if np.any(pts < 1):
            raise ValueError(f'points must be >= 1 per dimension, got {points!r}')
        axes = [np.linspace(lo, hi, int(p)) if p > 1 else np.array([(lo + hi) / 2])
                for lo, hi, p in zip(lows, highs, pts)]
        mesh = np.meshgrid(*axes, indexing='ij')
        return cls(np.stack([m.ravel() for m in mesh], axis=1), positive(width, 'width'))

    def basis(self, x):
        x = np.asarray(x, dtype=float).reshape(self.dim)
        d = self.centres - x
        return np.exp(-np.einsum('ij,ij->i', d, d) * self._inv2w2)

    def value(self, theta, x):
        return float(np.asarray(theta, dtype=float) @ self.basis(x))

    def fit(self, X, y, ridge=1e-8):
        X = finite_array(X, 'X').reshape(-1, self.dim)
        y = finite_array(y, 'y').reshape(-1)
        if y.shape[0] != X.shape[0]:
            raise ValueError(f'X has {X.shape[0]} samples but y has {y.shape[0]}')
        S = np.array([self.basis(x) for x in X])
        A = S.T @ S + float(ridge) * np.eye(self.size)
        return np.linalg.solve(A, S.T @ y)
