"""Reference model (thesis section 1.6): per axis G_m(s) = 2 / (s^2 + 3 s + 2), unit DC gain.

State channel-interleaved (docs/controllers.md, DSAC decentralisation): x_m = (y_m[0:3],
y_m_dot[0:3]), so

    x_m_dot = A_m x_m + B_m u_m,   A_m = [[0, I], [-2 I, -3 I]],  B_m = [[0], [2 I]],
    y_m = x_m[0:3]

Integer order (alpha = 1): exact zero-order-hold discretisation, Phi = expm(A_m dt) and Gamma =
int_0^dt expm(A_m s) ds B_m (one scipy expm of the augmented matrix, computed once); u_m is held
over each step, as the offline runner and the reference node do. It is exact for piecewise-
constant u_m (no truncation error), which is why it is preferred to RK4. Fractional order (0 <
alpha < 1): C D^alpha x_m = A_m x_m + B_m u_m (thesis eq. 2.30) on the FDE solver of
fo_control_ros.fractional (memory 'soe' by default, 'exact' for validation), u_m held over the
step.
"""
import math

import numpy as np
from scipy.linalg import expm

A_AXIS = np.array([[0.0, 1.0], [-2.0, -3.0]])
B_AXIS = np.array([0.0, 2.0])


def interleaved_matrices(a_axis=A_AXIS, b_axis=B_AXIS, m: int = 3):
    """(A_m, B_m) of m identical 2nd-order axes with the state stacked (pos[0:m], vel[0:m])."""
    I = np.eye(m)
    A = np.block([[a_axis[0, 0] * I, a_axis[0, 1] * I], [a_axis[1, 0] * I, a_axis[1, 1] * I]])
    B = np.vstack([b_axis[0] * I, b_axis[1] * I])
    return A, B


class ReferenceModel:
    def __init__(self, dt: float = 1e-3, alpha: float = 1.0, memory: str = 'soe', x0=None):
        if not (isinstance(dt, (int, float)) and 0 < dt <= 0.1):
            raise ValueError(f'dt must be in (0, 0.1] s, got {dt!r}')
        if not (isinstance(alpha, (int, float)) and 0 < alpha <= 1):
            raise ValueError(f'alpha must be in (0, 1], got {alpha!r}')
        if memory not in ('soe', 'exact'):
            raise ValueError(f"memory must be 'soe' or 'exact', got {memory!r}")
        self.dt, self.alpha, self.memory = float(dt), float(alpha), memory
        self.A, self.B = interleaved_matrices()
        self.C = np.hstack([np.eye(3), np.zeros((3, 3))])
        n, m = self.B.shape
        aug = np.zeros((n + m, n + m))
        aug[:n, :n], aug[:n, n:] = self.A, self.B
        E = expm(aug * self.dt)
        self.Phi, self.Gamma = E[:n, :n], E[:n, n:]
        self._x0 = np.zeros(6) if x0 is None else np.asarray(x0, float).reshape(6)
        # Phi and Gamma keep the axis structure of A_m: Phi = [[a I, b I], [c I, d I]], Gamma =
        # [[g I], [k I]] (expm of a Kronecker-structured matrix; the other entries are exact
        # zeros).
        # The step runs on these six floats: (a y + b v) + g u is the matmul's sum of the non-zero
        # terms.
        P, G = self.Phi, self.Gamma
        self._coef = tuple(float(v) for v in (P[0, 0], P[0, 3], P[3, 0], P[3, 3], G[0, 0],
                                              G[3, 0]))
        if not (np.array_equal(P, interleaved_matrices(np.reshape(self._coef[:4], (2, 2)),
                                                       [0.0, 0.0])[0])
                and np.array_equal(G, interleaved_matrices(A_AXIS, self._coef[4:])[1])):
            raise ValueError(
                'reference model: the discretised matrices lost the per-axis structure')
        self.rejected_inputs = 0
        self.reset()

    def reset(self, x0=None):
        if x0 is not None:
            self._x0 = np.asarray(x0, float).reshape(6)
        self._x = self._x0.tolist()
        self._x_arr = None
        self.t = 0.0
        self.k = 0
        self._u_last = [0.0, 0.0, 0.0]
        self._fde = None
        if self.alpha < 1.0:
            from .plant import fde_solver_class
            # linear form (A, B): the solver's implicit step is solved exactly
            self._fde = fde_solver_class()((self.A, self.B), self.alpha, self.dt, self.x_m.copy(),
                                           memory=self.memory)

    @property
    def x_m(self) -> np.ndarray:
        """Reference state (6,) = (y_m[0:3], y_m_dot[0:3]) at the current time."""
        if self._x_arr is None:
            self._x_arr = np.array(self._x)
        return self._x_arr

    @x_m.setter
    def x_m(self, value):
        self._x = np.asarray(value, float).reshape(6).tolist()
        self._x_arr = None

    @property
    def y_m(self) -> np.ndarray:
        return self.x_m[0:3]

    @property
    def y_m_dot(self) -> np.ndarray:
        return self.x_m[3:6]

    def derivative(self, u_m) -> np.ndarray:
        """x_m_dot = A_m x_m + B_m u_m at the current state (integer-order model)."""
        return self.A @ self.x_m + self.B @ np.asarray(u_m, float)

    def step(self, u_m) -> np.ndarray:
        """Advance one dt with u_m held; returns the new x_m. Non-finite u_m is rejected and
        counted (the last finite u_m is held)."""
        u = np.array(u_m, dtype=float).reshape(-1)   # a copy: the caller may reuse its array
        self.advance(u.tolist() if u.shape == (3,) else None)
        return self.x_m

    def state(self) -> list:
        """x_m as a list of 6 floats (read, never modify: the closed-loop core's path)."""
        return self._x

    def advance(self, u) -> list:
        """step() for a list of 3 floats (None: malformed input); returns the new state as a list
        (the closed-loop core's path, no arrays)."""
        if u is None or not math.isfinite(u[0] + u[1] + u[2]):
            self.rejected_inputs += 1
            u = self._u_last
        self._u_last = u
        if self._fde is None:
            a, b, c, d, g, k = self._coef
            y0, y1, y2, v0, v1, v2 = self._x
            u0, u1, u2 = u
            self._x = [a * y0 + b * v0 + g * u0, a * y1 + b * v1 + g * u1,
                       a * y2 + b * v2 + g * u2,
                       c * y0 + d * v0 + k * u0, c * y1 + d * v1 + k * u1,
                       c * y2 + d * v2 + k * u2]
            self._x_arr = None
        else:
            self.x_m = np.asarray(self._fde.step(np.array(u)), float)
        self.k += 1
        self.t = self.k * self.dt
        return self._x

