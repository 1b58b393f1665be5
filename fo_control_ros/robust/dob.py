"""Disturbance observer (DOB), integer order or (variable-)fractional order, any state dimension.

Plant channel (elementwise, one entry per state component):

  D^q x = known + d          known: the modelled part of the rate (evaluated by the caller),
                             d: the lumped unknown part (external disturbance, model error,
                                the bounded part of a dead zone, approximation error).

Observer (source 000, eqs 26-27 and 55, "VO fractional disturbance observer"):

  d_hat = chi + c x,         D^q chi = -c (chi + c x + known) = -c (d_hat + known),

so that D^q d_tilde = D^q d - c d_tilde (d_tilde = d - d_hat): d_hat follows d through a
first-order (q = 1) or fractional-order low-pass of bandwidth c, and no derivative of the
measurement is taken. q = 1 is the classical integer-order nonlinear DOB (Chen's form).

The order q: a number in (0, 1] or a callable q(t) with values in (0, 1) (variable order, q(t)
evaluated at the current time as in source 000, Definition 1). The auxiliary state chi is
integrated by the project's fractional engine: the L1 Caputo operator (CaputoDerivative) solved
implicitly at every sample (chi enters linearly, so the implicit step is exact algebra):

  lead chi_n + hist = -c (chi_n + c x_n + known_n)
      =>   chi_n = -(c (c x_n + known_n) + hist) / (lead + c)

q = 1 makes this backward Euler. Memory: 'soe' (default for a constant order: O(1) per step),
'exact' (default for a variable order; full history) or 'short' (last `window` samples).

API
  dob = DisturbanceObserver(gain, h, shape=(), order=1.0, method=None, window=None, d0=0.0)
      gain  c > 0 (scalar or one per component), h sample period [s], shape of x.
  d_hat = dob.step(x, known)   feed x(t_n) and known(t_n) (the modelled rate with the input that
                               acted on the plant, e.g. J^-1 (tau_cmd - w x J w) for body rates);
                               returns d_hat(t_n) (array of `shape`). The first call is t_0 = 0
                               and returns d0.
  dob.estimate                 the last d_hat;  dob.t: time of the next sample
  dob.reset(d0=None)           back to t = 0 (optionally with a new initial estimate)

Bad parameters (gain <= 0, h <= 0, an order outside (0, 1], a variable order with method='soe')
and non-finite samples raise ValueError naming the argument.
"""
import numpy as np

from fo_control_ros.fractional import CaputoDerivative
from fo_control_ros.fractional._checks import check_alpha, check_shape

from ._checks import finite_array, positive, positive_array


class DisturbanceObserver:
    """d_hat = chi + c x,  D^q chi = -c (chi + c x + known)  (see the module docstring)."""

    def __init__(self, gain, h, shape=(), order=1.0, method=None, window=None, d0=0.0):
        self.h = positive(h, 'h')
        self.shape = check_shape(shape)
        self.gain = positive_array(gain, 'gain', self.shape)
        variable = callable(order)
        if method is None:
            method = 'exact' if variable else 'soe'
        self.order = check_alpha(order, name='order', allow_callable=method in ('exact', 'short'))
        self.method = method
        self._op = CaputoDerivative(self.order, self.h, shape=self.shape, method=method,
                                    window=window)
        self.d0 = finite_array(np.broadcast_to(np.asarray(d0, dtype=float), self.shape), 'd0')
        self.reset()

    @property
    def t(self):
        return self._op.t

    def reset(self, d0=None):
        if d0 is not None:
            self.d0 = finite_array(np.broadcast_to(np.asarray(d0, dtype=float), self.shape), 'd0')
        self._op.reset()
        self.estimate = self.d0.copy()

    def step(self, x, known):
        x = finite_array(x, 'x', self.shape)
        known = finite_array(known, 'known', self.shape)
        c = self.gain
        if self._op.n == 0:
            chi = self.d0 - c * x
            self._op.step(chi)
        else:
            drive = c * (c * x + known)
            chi = self._op.solve_step(lambda lead, hist: -(drive + hist) / (lead + c))
        self.estimate = np.asarray(chi + c * x, dtype=float).reshape(self.shape)
        return self.estimate.copy()
