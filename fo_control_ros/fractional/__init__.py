"""ROS-free fractional-calculus engine (no rclpy): streaming operators, FDE solver, Oustaloup,
Mittag-Leffler.

Discrete integral at alpha = 1 (for matching integer-order integrators, e.g. DSAC vs FO-DSAC):
  RLIntegral(1.0, h)                   trapezoid rule  I_0 = 0, I_n = I_{n-1} + h/2 (x_{n-1} + x_n)
  RLIntegral(1.0, h, rule='rectangle') forward Euler   I_0 = 0, I_n = I_{n-1} + h x_{n-1}
Both are exact (no approximation) for every method ('exact', 'short' with enough window, 'soe':
at alpha = 1 the SOE kernel is one exponential of rate 0). step(x_n) returns I at t_n = n h.
CaputoDerivative(1.0, h) is the backward difference (x_n - x_{n-1})/h, GLDerivative(1.0, h) too.
"""
from .fde import FDESolver, auto_correction, solve_fde
from .mittag_leffler import mittag_leffler
from .operators import CaputoDerivative, GLDerivative, RLIntegral
from .oracle import caputo_l1, gl_derivative, rl_integral
from .oustaloup import oustaloup, oustaloup_zpk
from .soe import gl_weights_soe, power_kernel_soe

__all__ = ['RLIntegral', 'CaputoDerivative', 'GLDerivative', 'FDESolver', 'solve_fde',
           'auto_correction', 'oustaloup', 'oustaloup_zpk', 'mittag_leffler', 'rl_integral',
           'caputo_l1', 'gl_derivative', 'power_kernel_soe', 'gl_weights_soe']
