"""RunResult: the one result type of a closed-loop run, whoever ran it (ROS-free).

The offline runner (simulation.runner.run), the MAVLink loop (mavlink.flight.FlightResult is a
RunResult), the ROS monitor (nodes.monitor.Monitor.to_result) and a recorded bag
(bag.analysis.run_from_bag) all give one; simulation.metrics and simulation.plots take it.

reduce_run(result, t_from) (RunResult.summary) is the one reduction of a run to a metrics row,
used by the robustness table, the campaigns, the flight summaries and compute_metrics:
    rms [3], rms_max   RMS of e on the window (inf if e is not finite)
    max_abs_e          max |e| on the window
    saturated          fraction of all samples with some axis of u at the torque limit
                       (|u| >= limit (1 - 1e-9), the flown vehicle's limit)
    diverged           e not finite, or max_abs_e above diverge_above (1 rad)
    hf_fraction        share of the commanded-torque power (all axes, window, mean included) at
                       frequencies above hf_cutoff (50 Hz)
    offset             max over axes of |mean e| over the last offset_window (3 s) of the run
    gain_travel        max over the adaptive gains K_I* that start nonzero of
                       max_t |K(t) - K(0)| / |K(0)|; a gain that starts at 0 (the torque offset
                       K_Ib, a gain switched off) has no scale of its own and is not counted
                       (the offset's work shows in `offset`); 0 without such gains
    gain_slope         relative drift rate of the K_I* gains at the end of the run (1/s)
    estimate_slope     the same of the dead-zone inverse's break-point estimates dz_br, dz_bl
    peak_u [3]         max |u| over the run per axis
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

    def summary(self, t_from: float = 5.0, **kw) -> dict:
        """The one metrics row of this run (simulation.metrics.reduce_run): RMS after t_from,
        saturation, divergence, torque high-frequency share, final offset, gain travel."""
        return reduce_run(self, t_from, **kw)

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


# rad: a max |e| above this on the window (or a non-finite state) counts as diverged
DIVERGED_ERROR = 1.0
# the adaptive dead-zone inverse's break-point estimates (source 003 eq. 28): adapted online like
# the gains, reported apart from them (estimate_slope)
ESTIMATES = ('dz_bl', 'dz_br')
HF_CUTOFF = 50.0        # Hz
OFFSET_WINDOW = 3.0     # s
SATURATION_TOL = 1e-9   # relative: |u| >= limit (1 - tol) counts as saturated


def gain_slope(t, diag, tail=0.25, prefix='K_I'):
    """Max over the integral gains K_I* (the diagnostics named `prefix`*) of the relative drift
    rate at the end of the run (1/s):
    |mean over the last `tail` of the run - mean over the `tail` before| / (tail duration) / scale,
    scale = max(|mean over the last tail|, 0.05 max |gain| over the run, 1e-12). Means over windows
    (not a line fit) so a gain that oscillates with a periodic reference but does not drift reads
    ~0; the floor keeps gains that sit near zero from dividing by ~0."""
    keys = [k for k in diag if k.startswith(prefix)]
    if not keys:
        return 0.0
    n = len(t)
    m = max(1, int(n * tail))
    if 2 * m > n:
        return float('nan')
    span = float(t[-1] - t[-m]) + float(t[1] - t[0])
    worst = 0.0
    for k in keys:
        g = diag[k]
        if not np.all(np.isfinite(g)):
            return float('inf')
        last, before = float(np.mean(g[-m:])), float(np.mean(g[-2 * m:-m]))
        scale = max(abs(last), 0.05 * float(np.max(np.abs(g))), 1e-12)
        worst = max(worst, abs(last - before) / span / scale)
    return float(worst)


def gain_travel(diag, prefix='K_I') -> float:
    """Largest relative change of an adaptive gain from its nonzero initial value (see the
    module docstring); 0 for a controller without such K_I* diagnostics (the PID)."""
    worst = 0.0
    for k, g in diag.items():
        if not k.startswith(prefix):
            continue
        g = np.asarray(g, float)
        g = g[np.isfinite(g)]          # a bag has NaN where a sample lacks the gain
        if not len(g) or g[0] == 0.0:
            continue
        worst = max(worst, float(np.max(np.abs(g - g[0]))) / abs(float(g[0])))
    return worst


def hf_fraction(t, u, cutoff=HF_CUTOFF) -> float:
    """Share of the power of u (N, 3) at frequencies above `cutoff` Hz (all axes together)."""
    u = np.asarray(u, float)
    if len(u) < 4 or not np.all(np.isfinite(u)):
        return float('nan') if len(u) >= 4 else 0.0
    dt = float(np.median(np.diff(t)))
    power = np.abs(np.fft.rfft(u, axis=0)) ** 2
    f = np.fft.rfftfreq(len(u), dt)
    total = float(np.sum(power))
    return float(np.sum(power[f > cutoff]) / total) if total > 0 else 0.0


def tail_offset(t, e, window_s=OFFSET_WINDOW) -> float:
    """max over axes of |mean e| over the last window_s seconds of the run."""
    t = np.asarray(t, float)
    tail = np.asarray(e, float)[t >= t[-1] - window_s + 1e-9]
    return float(np.max(np.abs(np.mean(tail, axis=0))))


def reduce_run(result, t_from: float = 5.0, diverge_above: float = DIVERGED_ERROR) -> dict:
    """The metrics row of a run (module docstring): plain floats, lists and bools."""
    t = np.asarray(result.t, float)
    mask = window(t, t_from)
    if not mask.any():
        raise ValueError(f't_from = {t_from} s is after the end of the run ({t[-1]:.3f} s)')
    with np.errstate(all='ignore'):
        e = result.error
        u = np.asarray(result.u, float)
        ew = e[mask]
        finite = bool(np.all(np.isfinite(ew)))
        rms = np.sqrt(np.mean(ew ** 2, axis=0)) if finite else np.full(3, np.inf)
        max_e = float(np.max(np.abs(ew))) if finite else float('inf')
        lim = np.asarray(result.torque_limit, float) if result.torque_limit is not None else None
        sat = (float(np.mean(np.any(np.abs(u) >= lim * (1 - SATURATION_TOL), axis=1)))
               if lim is not None else 0.0)
        return {'rms': [float(x) for x in rms], 'rms_max': float(np.max(rms)),
                'max_abs_e': max_e, 'saturated': sat,
                'diverged': bool(not finite or max_e > diverge_above), 'finite': finite,
                'hf_fraction': hf_fraction(t[mask], u[mask]),
                'offset': tail_offset(t, e) if finite else float('inf'),
                'gain_travel': gain_travel(result.diagnostics),
                'gain_slope': gain_slope(t, result.diagnostics),
                'estimate_slope': gain_slope(t, result.diagnostics, prefix=ESTIMATES),
                'peak_u': [float(x) for x in np.max(np.abs(u), axis=0)]}
