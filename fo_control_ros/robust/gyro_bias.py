"""Online gyro-bias estimate from the attitude measurement (a complementary-filter observer).

The measured rate is r = a_dot + b with b a slowly varying bias; the attitude a is measured
without it. The observer integrates the corrected rate and pulls its attitude estimate toward the
measured one; the pull that remains on average is the bias (docs/robustness.md, section 3):

    a_hat' = r - b_hat + l1 (a - a_hat),    b_hat' = -l2 (a - a_hat)

Its error obeys s^2 + l1 s + l2 = 0 whatever the motion (a and r are kinematically consistent),
so the estimate is not disturbed by manoeuvres; l1 = 2 / tau, l2 = 1 / tau^2 (critically damped,
time constant tau). Discrete form at step dt: trapezoid on r, one innovation per sample.
The angle innovation is wrapped to (-pi, pi] so a yaw crossing +-pi reads as a small step.
"""
import math

from fo_control_ros.robust._checks import positive

TWO_PI = 2.0 * math.pi


class GyroBiasEstimator:
    """Per-axis bias estimate of n rate channels. step() is pure (returns the corrected rates and
    keeps the new state pending); commit() accepts it, so a rejected sample changes nothing."""

    def __init__(self, tau, dt, n=3):
        self.tau = [
            positive(x, 'gyro_bias_tau')
            for x in (tau if isinstance(tau, (list, tuple)) else [tau] * n)]
        if len(self.tau) != n:
            raise ValueError(f'gyro_bias_tau must have {n} entries, got {len(self.tau)}')
        self.dt = positive(dt, 'dt')
        self.n = n
        self._l1 = [2.0 * self.dt / t for t in self.tau]
        self._l2 = [self.dt / (t * t) for t in self.tau]
        self.reset()

    def reset(self):
        self._a_hat = None             # first sample: a_hat = a, b_hat = 0
        self._b_hat = [0.0] * self.n
        self._r_prev = None
        self._pending = None

    @property
    def bias(self):
        return list(self._b_hat)

    def step(self, a, r):
        """Corrected rates r - b_hat for angles a and measured rates r (lists of n floats)."""
        if self._a_hat is None:
            self._pending = (list(a), [0.0] * self.n, list(r))
            return list(r)
        h2 = 0.5 * self.dt
        a_new, b_new = [], []
        for i in range(self.n):
            pred = self._a_hat[i] + h2 * (self._r_prev[i] + r[i]) - self.dt * self._b_hat[i]
            d = a[i] - pred
            d -= TWO_PI * math.floor((d + math.pi) / TWO_PI)
            a_new.append(pred + self._l1[i] * d)
            b_new.append(self._b_hat[i] - self._l2[i] * d)
        self._pending = (a_new, b_new, list(r))
        return [x - b for x, b in zip(r, b_new)]

    def commit(self):
        if self._pending is not None:
            self._a_hat, self._b_hat, self._r_prev = self._pending
            self._pending = None
