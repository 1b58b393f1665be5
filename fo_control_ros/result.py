"""RunResult: the one result type of a closed-loop run, whoever ran it (ROS-free).

The offline runner (simulation.runner.run), the MAVLink loop (mavlink.flight.FlightResult is a
RunResult), the ROS monitor (nodes.monitor.Monitor.to_result) and a recorded bag
(bag.analysis.run_from_bag) all give one; simulation.metrics and simulation.plots take it.
"""
from dataclasses import dataclass, field

import numpy as np


@dataclass
class RunResult:
    """One closed-loop run as arrays (one row per step); also built from a recorded bag.

    Row k belongs to t_k = t[k]:
      angles, y_rate   what the controller saw (measured Euler angles and Euler-angle rates)
      x_m (N, 6)       reference state (y_m[0:3], y_m_dot[0:3]); u_m commanded angles; u torque
                       command
      true_angles, body_rates   the plant's true state at t_k (None when unknown, e.g. from a bag);
                       metrics use true_angles when present, else angles
      applied_torque   torque acting on the body at the end of step k (t_{k+1}): saturated,
                       dead-zoned, after the motor lag
      diagnostics      name -> (N,) array of the controller's diagnostics (NaN where absent)
      torque_limit (3,), meta (dt, rejected_commands, vehicle)
    Required: t, angles, y_rate, x_m, u_m, u; the rest is optional (a bag gives what it has).
    """
    t: np.ndarray
    angles: np.ndarray
    y_rate: np.ndarray
    x_m: np.ndarray
    u_m: np.ndarray
    u: np.ndarray
    diagnostics: dict = field(default_factory=dict)
    name: str = ''
    scenario: str = ''
    true_angles: np.ndarray | None = None
    body_rates: np.ndarray | None = None
    applied_torque: np.ndarray | None = None
    torque_limit: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        for name in ('t', 'angles', 'y_rate', 'x_m', 'u_m', 'u', 'true_angles', 'body_rates',
                     'applied_torque'):
            v = getattr(self, name)
            if v is not None:
                setattr(self, name, np.asarray(v, float))
        n = len(self.t)
        for name, width in (('angles', 3), ('y_rate', 3), ('x_m', 6), ('u_m', 3), ('u', 3)):
            v = getattr(self, name)
            if v.shape != (n, width):
                raise ValueError(f'RunResult.{name} must have shape ({n}, {width}), got {v.shape}')
        self.diagnostics = {k: np.asarray(v, float) for k, v in self.diagnostics.items()}

    @property
    def y_m(self) -> np.ndarray:
        return self.x_m[:, 0:3]

    @property
    def tracked_angles(self) -> np.ndarray:
        return self.true_angles if self.true_angles is not None else self.angles

    @property
    def error(self) -> np.ndarray:
        """Angle tracking error e = y_m - a, (N, 3)."""
        return self.y_m - self.tracked_angles

    def rms_error(self, t_from: float = 5.0) -> float:
        """RMS of y_m - a over the three axes for t >= t_from (rad); see tracking_rms."""
        return tracking_rms(self, t_from)[1]

    def save_npz(self, path: str) -> str:
        arrays = {k: getattr(self, k) for k in ('t', 'angles', 'y_rate', 'x_m', 'u_m', 'u',
                                                'true_angles',
                                                'body_rates', 'applied_torque', 'torque_limit')
                  if getattr(self, k) is not None}
        arrays.update({f'diag:{k}': v for k, v in self.diagnostics.items()})
        np.savez_compressed(path, name=self.name, scenario=self.scenario, **arrays)
        return path

    @classmethod
    def load_npz(cls, path: str) -> 'RunResult':
        z = np.load(path, allow_pickle=False)
        kw = {k: z[k] for k in z.files if not k.startswith('diag:')
              and k not in ('name', 'scenario')}
        return cls(diagnostics={k[5:]: z[k] for k in z.files if k.startswith('diag:')},
                   name=str(z['name']), scenario=str(z['scenario']), **kw)


def window(t, t_from: float):
    """The samples of the metrics window, t >= t_from (with 1e-9 s of float slack)."""
    return np.asarray(t, float) >= t_from - 1e-9


def tracking_rms(result, t_from: float = 5.0):
    """RMS of e = y_m - angle on the window: (per axis (3,), total over the three axes), rad.
    The one RMS of the project: compute_metrics, the flights and the benchmarks use it."""
    ew = result.error[window(result.t, t_from)]
    if not len(ew):
        raise ValueError(f't_from = {t_from} s is after the end of the run')
    return np.sqrt(np.mean(ew ** 2, axis=0)), float(np.sqrt(np.mean(ew ** 2)))
