"""Second-order command filter, integer or (variable-)fractional order (source 000, Lemma 4, eq 8).

  D^q psi_1 = w psi_2
  D^q psi_2 = -2 w zeta psi_2 - w (psi_1 - a(t))          psi_1(0) = a(0), psi_2(0) = 0

Output x_c = psi_1 follows the virtual control a(t) (|x_c - a| <= mu for w large enough when
|D^q a| is bounded, Lemma 4), and D^q x_c = w psi_2 is available without differentiating a: this
is what removes the "explosion of complexity" of backstepping. q = 1 gives the classical
command filter. The filter is linear, so every sample is solved exactly (implicit L1 step of the
project's CaputoDerivative; a constant order uses SOE memory, a callable order exact/short).

API (any shape: one filter per element)
  cf = CommandFilter(w, zeta, h, shape=(), order=1.0, method=None, window=None)
        w > 0, zeta in (0, 1] (the paper's theta), h sample period.
  x_c, dx_c = cf.step(a)     feed a(t_n); returns x_c(t_n) and D^q x_c(t_n) = w psi_2(t_n).
                             The first call (t_0) initialises psi_1 = a(0), psi_2 = 0.
  cf.reset()
Bad parameters raise ValueError naming them.
"""
import numpy as np

from fo_control_ros.fractional import CaputoDerivative
from fo_control_ros.fractional._checks import check_alpha, check_shape

from ._checks import finite_array, in_open, positive


class CommandFilter:
    def __init__(self, w, zeta, h, shape=(), order=1.0, method=None, window=None):
        self.w = positive(w, 'w')
        self.zeta = in_open(zeta, 0.0, 1.0 + 1e-12, 'zeta')
        self.h = positive(h, 'h')
        self.shape = check_shape(shape)
        variable = callable(order)
        if method is None:
            method = 'exact' if variable else 'soe'
        self.order = check_alpha(order, name='order', allow_callable=method in ('exact', 'short'))
        self.m = int(np.prod(self.shape)) if self.shape else 1
        self._op = CaputoDerivative(self.order, self.h, shape=(2, self.m), method=method,
                                    window=window)
        self.reset()

    def reset(self):
        self._op.reset()
        self.psi = np.zeros((2, self.m))

    def step(self, a):
        a = finite_array(a, 'a', self.shape).reshape(self.m)
        w, z = self.w, self.zeta
        if self._op.n == 0:
            self.psi = np.stack((a, np.zeros(self.m)))
            self._op.step(self.psi)
        else:
            def solve(lead, hist):
                # [lead, -w; w, lead + 2 w z] psi = [-hist_1; w a - hist_2]
                r1, r2 = -hist[0], w * a - hist[1]
                det = lead * (lead + 2 * w * z) + w * w
                p1 = ((lead + 2 * w * z) * r1 + w * r2) / det
                p2 = (lead * r2 - w * r1) / det
                return np.stack((p1, p2))
            self.psi = self._op.solve_step(solve)
        xc = self.psi[0].reshape(self.shape)
        return xc.copy(), (w * self.psi[1]).reshape(self.shape)
