"""Fuzzy-logic approximator (source 002, Chiang-Chang 2019, eqs 8-12, 38, 41-42), any dimensions.

Rules R^l: IF x_1 is F_1^l and ... and x_d is F_d^l THEN y is G^l, one rule per combination of the
input sets (grid rule base, M = prod_i K_i rules). Singleton fuzzifier, product inference,
centre-average defuzzifier (eqs 9-10):

    xi_l(x) = prod_i mu_{F_i^l}(x_i) / sum_l prod_i mu_{F_i^l}(x_i),     f_hat(x) = Theta^T xi(x)

with Theta of shape (M, n_out). Memberships: Gaussians exp(-((x - c)/w)^2); optionally the two
outer sets are sigmoid shoulders 1/(1 + exp(+-k (x - c))) (the NB/PB sets of source 002 example 1),
so the rule base covers the whole line. The update law theta' = gamma xi(x) e^T (eq 38, e the
host's error vector, e.g. B^T P x_tilde) is projected onto the ball ||Theta||_F <= N (eqs 41-42):
on the sphere the outward radial part is removed, so the norm never grows past N.
"""
import numpy as np

from fo_control_ros.models.config import ConfigError


class FuzzyApproximator:
    """centers: one 1-D sequence of set centres per input (K_i >= 1 each); widths: scalar or per
    input (> 0); shoulders: None or the slope k > 0 of sigmoid outer sets (then each input needs
    K_i >= 3 and the outer centres are the sigmoid midpoints); n_out outputs; theta0 scalar or (M,
    n_out); bound N."""

    def __init__(self, centers, widths=1.0, n_out=1, theta0=0.0, bound=np.inf, shoulders=None):
        if not isinstance(centers, (list, tuple)) or not centers:
            raise ConfigError('centers',
                              'must be a non-empty list with one sequence of centres per input')
        self.centers = []
        for i, c in enumerate(centers):
            c = np.asarray(c, float).ravel()
            if c.size < 1 or not np.all(np.isfinite(c)):
                raise ConfigError(f'centers[{i}]',
                                  f'must be finite centres (at least one), got {c}')
            self.centers.append(c)
        self.dim = len(self.centers)
        w = np.broadcast_to(np.asarray(widths, float), (self.dim,)) if np.ndim(widths) == 0 \
            else np.asarray(widths, float)
        if w.shape != (self.dim,) or not np.all(np.isfinite(w) & (w > 0)):
            raise ConfigError('widths',
                              f'must be a scalar or {self.dim} values, each finite and > 0, got '
                              f'{widths}')
        self.widths = w.copy()
        if shoulders is not None:
            if not (np.isfinite(shoulders) and shoulders > 0):
                raise ConfigError('shoulders',
                                  f'sigmoid slope must be finite and > 0, got {shoulders}')
            for i, c in enumerate(self.centers):
                if c.size < 3:
                    raise ConfigError(f'centers[{i}]',
                                      'needs at least 3 sets with sigmoid shoulders')
        self.shoulders = shoulders
        if isinstance(n_out, bool) or not isinstance(n_out, (int, np.integer)) or n_out < 1:
            raise ConfigError('n_out', f'must be an integer >= 1, got {n_out!r}')
        self.n_out = int(n_out)
        self.n_rules = int(np.prod([c.size for c in self.centers]))
        if not (bound > 0):
            raise ConfigError('bound', f'must be > 0, got {bound}')
        self.bound = float(bound)
        try:
            th = np.broadcast_to(np.asarray(theta0, float), (self.n_rules, self.n_out)).copy()
        except ValueError:
            raise ConfigError('theta0', f'must be a scalar or ({self.n_rules}, {self.n_out}), '
                                        f'got shape {np.shape(theta0)}') from None
        if not np.all(np.isfinite(th)):
            raise ConfigError('theta0', 'must be finite')
        if np.linalg.norm(th) > self.bound:
            raise ConfigError('theta0',
                              f'norm {np.linalg.norm(th):.4g} exceeds bound {self.bound}')
        self.theta0 = th
        self.theta = th.copy()

    def reset(self):
        self.theta = self.theta0.copy()

    def memberships(self, i, xi):
        """mu of every set of input i at the value xi, shape (K_i,)."""
        c, w = self.centers[i], self.widths[i]
        mu = np.exp(-((xi - c) / w) ** 2)
        if self.shoulders is not None:
            k = self.shoulders
            mu[0] = 1.0 / (1.0 + np.exp(np.clip(k * (xi - c[0]), -700, 700)))
            mu[-1] = 1.0 / (1.0 + np.exp(np.clip(-k * (xi - c[-1]), -700, 700)))
        return mu

    def basis(self, x) -> np.ndarray:
        """xi(x), shape (M,): normalised products over the grid of rules (eq 10)."""
        x = np.asarray(x, float).ravel()
        if x.shape != (self.dim,):
            raise ValueError(f'fuzzy input must have {self.dim} values, got shape {x.shape}')
        if not np.all(np.isfinite(x)):
            raise ValueError(f'fuzzy input must be finite, got {x}')
        prod = self.memberships(0, x[0])
        for i in range(1, self.dim):
            prod = np.multiply.outer(prod, self.memberships(i, x[i]))
        prod = prod.ravel()
        total = prod.sum()
        if not total > 0:
            raise ValueError(f'fuzzy input {x} fires no rule (all memberships underflow)')
        return prod / total

    def __call__(self, x, theta=None) -> np.ndarray:
        """f_hat(x) = Theta^T xi(x), shape (n_out,)."""
        th = self.theta if theta is None else theta
        return th.T @ self.basis(x)

    def rate(self, x, error, gamma, theta=None) -> np.ndarray:
        """Projected theta' = gamma xi(x) error^T (eqs 38, 41-42), shape (M, n_out)."""
        th = self.theta if theta is None else theta
        e = np.asarray(error, float).reshape(self.n_out)
        raw = gamma * np.outer(self.basis(x), e)
        nrm = np.linalg.norm(th)
        if nrm >= self.bound and np.sum(th * raw) > 0:
            raw = raw - np.sum(th * raw) / nrm ** 2 * th        # drop the outward radial part
        return raw

    def project(self, theta):
        """Scale theta back onto the ball ||theta|| <= bound (after a finite integration step)."""
        nrm = np.linalg.norm(theta)
        return theta * (self.bound / nrm) if nrm > self.bound else theta
