"""Tracking metrics per axis on the window t >= t_from, and a plain-text table.

With e = y_m - a (RunResult.error) and u the commanded torque, per axis:
    rms        sqrt(mean e^2)                       (rad)
    iae        int |e| dt                           (rad s)
    itae       int t |e| dt, t absolute time        (rad s^2)
    max_abs_e  max |e|                              (rad)
    settling   first time after which |e| stays within the band for the rest of the run, with
               band = max(settle_frac * max(max|y_m| over the run, |e(0)|), settle_abs) (2 % of the
               reference range or of the initial error, at least 1 mrad); NaN if it never settles
               (computed over the whole run, not only the window)
    effort     int u^2 dt                           (N^2 m^2 s)
    max_abs_u  max |u|                              (N m)
Integrals use the trapezoidal rule over the recorded times (uneven steps from a bag are fine).
final_gains: last finite value of every diagnostics key starting with 'K'.

reduce_run (fo_control_ros/result.py, RunResult.summary) is the one reduction of a run to a
metrics row; compute_metrics adds its saturated, diverged, hf_fraction, offset and gain_travel.
"""
import math

import numpy as np

# the one RMS and the one reduction of a run are defined on RunResult (fo_control_ros/result.py)
from fo_control_ros.result import (  # noqa: F401
    DIVERGED_ERROR, ESTIMATES, HF_CUTOFF, OFFSET_WINDOW, SATURATION_TOL, gain_slope, gain_travel,
    hf_fraction, reduce_run, tail_offset, tracking_rms, window)

AXES = ('roll', 'pitch', 'yaw')
PER_AXIS = ('rms', 'iae', 'itae', 'max_abs_e', 'settling', 'effort', 'max_abs_u')


def gain_family(key: str) -> str:
    """'K_e.roll' -> 'K_e', 'K_x[0,3]' -> 'K_x': the gain a diagnostic belongs to."""
    return key.split('.')[0].split('[')[0]


def _trapz(y, x):
    if len(x) < 2:
        return np.zeros(y.shape[1:])
    return np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)[:, None], axis=0)


def settling_time(t, e, band) -> float:
    """First time after which |e| <= band holds to the end; NaN if the last sample is outside."""
    outside = np.flatnonzero(~(np.abs(e) <= band))   # NaN counts as outside
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return float('nan') if last == len(t) - 1 else float(t[last + 1])


def compute_metrics(result, t_from: float = 5.0, settle_frac: float = 0.02,
                    settle_abs: float = 1e-3, reduced: dict | None = None) -> dict:
    """Metrics of a RunResult: dict with per-axis arrays (3,) under PER_AXIS names, 'final_gains'
    (name -> float), 'faults' (last value of a 'faults' diagnostic, 0 if none), 't_from',
    'samples'. `reduced`: reduce_run(result, t_from, ...) if the caller has it already (its
    'diverged' is then the one of its threshold)."""
    t = np.asarray(result.t, float)
    e = result.error
    u = np.asarray(result.u, float)
    mask = window(t, t_from)
    if not mask.any():
        raise ValueError(f't_from = {t_from} s is after the end of the run ({t[-1]:.3f} s)')
    tw, ew, uw = t[mask], e[mask], u[mask]
    out = {
        'rms': tracking_rms(result, t_from)[0],
        'iae': _trapz(np.abs(ew), tw),
        'itae': _trapz(tw[:, None] * np.abs(ew), tw),
        'max_abs_e': np.max(np.abs(ew), axis=0),
        'effort': _trapz(uw ** 2, tw),
        'max_abs_u': np.max(np.abs(uw), axis=0),
    }
    scale = np.maximum(np.max(np.abs(result.y_m), axis=0), np.abs(e[0]))
    band = np.maximum(settle_frac * scale, settle_abs)
    out['settling'] = np.array([settling_time(t, e[:, i], band[i]) for i in range(3)])
    gains = {}
    for key, hist in result.diagnostics.items():
        if key.startswith('K'):
            h = np.asarray(hist, float)
            finite = h[np.isfinite(h)]
            if finite.size:
                gains[key] = float(finite[-1])
    out['final_gains'] = gains
    faults = result.diagnostics.get('faults')
    if faults is not None and np.isfinite(faults).any():
        out['faults'] = float(np.asarray(faults)[np.isfinite(faults)][-1])
    else:
        out['faults'] = 0.0
    out['t_from'] = float(t_from)
    out['samples'] = int(mask.sum())
    out['finite'] = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(u)))
    row = reduce_run(result, t_from) if reduced is None else reduced
    for k in ('saturated', 'diverged', 'hf_fraction', 'offset', 'gain_travel'):
        out[k] = row[k]
    return out


def _fmt(v) -> str:
    if isinstance(v, float) and math.isnan(v):
        return 'nan'
    if v == 0:
        return '0'
    a = abs(v)
    return f'{v:.3e}' if (a < 1e-2 or a >= 1e4) else f'{v:.4f}'


HEADERS = ('controller', 'axis', 'RMS e', 'IAE', 'ITAE', 'max|e|', 'settle s', 'effort', 'max|u|')


def format_table(rows, gains: bool = True) -> str:
    """Plain-text table: rows is a dict name -> compute_metrics() output, or a list of (name,
    metrics).

    One line per controller and axis; then, if gains, the final adaptive gains per controller
    (max |K| over each gain family, e.g. K_e, K_x)."""
    items = list(rows.items()) if isinstance(rows, dict) else list(rows)
    lines = []
    for name, m in items:
        for i, axis in enumerate(AXES):
            lines.append((name if i == 0 else '', axis, *(_fmt(float(m[k][i])) for k in PER_AXIS)))
    widths = [max(len(h), *(len(r[j]) for r in lines)) if lines else len(h) for j,
              h in enumerate(HEADERS)]
    sep = '  '
    text = [sep.join(h.ljust(w) if j < 2 else h.rjust(w) for j,
                     (h, w) in enumerate(zip(HEADERS, widths)))]
    text.append(sep.join('-' * w for w in widths))
    for r in lines:
        text.append(sep.join(c.ljust(w) if j < 2 else c.rjust(w) for j,
                             (c, w) in enumerate(zip(r, widths))))
    if items:
        t_from = items[0][1].get('t_from')
        text.append(f'(window t >= {t_from:g} s; e = y_m - angle in rad, u in N m)')
    if gains:
        for name, m in items:
            fam: dict = {}
            for key, v in m.get('final_gains', {}).items():
                fam.setdefault(gain_family(key), []).append(abs(v))
            faults = m.get('faults', 0.0)
            parts = [f'{k} {_fmt(max(v))}' for k, v in sorted(fam.items())]
            if parts or faults:
                text.append(f'{name}: final max|gain| ' + (', '.join(parts) or '-') +
                            (f'; faults {int(faults)}' if faults else ''))
    return '\n'.join(text)


def window_rms(result, t0: float, width: float = 2.0):
    """RMS tracking error per window of `width` s from t0 to the end of the run, the largest over
    the axes: (window start times, RMS per window). The learning curve after a plant change at
    t0: an adaptive law's windows fall as it learns, a fixed law's stay where the change left
    them."""
    t = np.asarray(result.t, float)
    e = np.asarray(result.error, float)
    starts, out = [], []
    a = float(t0)
    while a + width <= t[-1] + 0.5 * (t[1] - t[0]) + 1e-9:
        m = (t >= a - 1e-9) & (t < a + width - 1e-9)
        starts.append(a)
        out.append(float(np.max(np.sqrt(np.mean(e[m] ** 2, axis=0)))))
        a += width
    return np.array(starts), np.array(out)
