"""PNG figures in the layout of the thesis figures (matplotlib, Agg backend, no display needed).

plot_runs(results, outdir, prefix='') with results a dict name -> RunResult writes
    <prefix>attitude.png   roll / pitch / yaw vs the reference y_m (thesis fig. 1.1: desired red,
                           actual)
    <prefix>errors.png     tracking errors e = y_m - a per axis (fig. 1.2)
    <prefix>controls.png   torque commands u per axis, with the torque limit (fig. 1.3)
    <prefix>pfc.png        PFC outputs, diagnostics keys 'y_f.*' (only if a run has them)
    <prefix>gains.png      adaptive gains, diagnostics keys 'K*', one panel per gain family
                           (metrics.gain_family: K_e.roll and K_e[0,1] -> K_e) (only if a run
                           has them)
Several runs are overlaid (one colour per run) with one reference curve. Returns the paths written.
"""
import os

import numpy as np

from .metrics import gain_family

AXES = ('roll', 'pitch', 'yaw')
MAX_GAIN_PANELS = 12


def _plt():
    import matplotlib
    matplotlib.use('Agg', force=False)
    import matplotlib.pyplot as plt
    return plt


def _colours(n):
    base = ['tab:blue', 'tab:green', 'tab:orange', 'tab:purple', 'tab:brown', 'tab:pink',
            'tab:gray',
            'tab:olive', 'tab:cyan']
    return [base[i % len(base)] for i in range(n)]


def _three_axes(plt, title, ylabel):
    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    fig.suptitle(title)
    for ax, a in zip(axs, AXES):
        ax.set_ylabel(f'{a} {ylabel}')
        ax.grid(True, alpha=0.3)
    axs[-1].set_xlabel('time (s)')
    return fig, axs


def _save(fig, path, plt):
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _decimate(r, max_points=4000):
    step = max(1, len(r.t) // max_points)
    return slice(None, None, step)


def _overlay(ax, results, colours, field, i, lw=1.0):
    """Axis i of `field` of every run on one panel, a colour per run."""
    for n, r in results.items():
        d = _decimate(r)
        ax.plot(r.t[d], getattr(r, field)[d, i], color=colours[n], lw=lw, label=n)


def plot_runs(results: dict, outdir: str, prefix: str = '', title: str | None = None) -> list:
    if not results:
        raise ValueError('plot_runs needs at least one run')
    plt = _plt()
    os.makedirs(outdir, exist_ok=True)
    names = list(results)
    colours = dict(zip(names, _colours(len(names))))
    first = results[names[0]]
    scen = title or first.scenario or 'run'
    paths = []

    # attitude vs reference
    fig, axs = _three_axes(plt, f'{scen}: attitude angles, desired (red) and actual', '(rad)')
    s = _decimate(first)
    for i, ax in enumerate(axs):
        _overlay(ax, results, colours, 'tracked_angles', i, lw=1.2)
        # reference drawn last, dashed, so it stays visible on top of close tracking
        ax.plot(first.t[s], first.y_m[s, i], color='red', ls='--', lw=1.2, label='desired y_m',
                zorder=5)
    axs[0].legend(loc='upper right', fontsize=8)
    paths.append(_save(fig, os.path.join(outdir, f'{prefix}attitude.png'), plt))

    # errors
    fig, axs = _three_axes(plt, f'{scen}: tracking errors e = y_m - a', 'error (rad)')
    for i, ax in enumerate(axs):
        _overlay(ax, results, colours, 'error', i)
    axs[0].legend(loc='upper right', fontsize=8)
    paths.append(_save(fig, os.path.join(outdir, f'{prefix}errors.png'), plt))

    # controls
    fig, axs = _three_axes(plt, f'{scen}: control inputs (body torque)', 'u (N m)')
    for i, ax in enumerate(axs):
        _overlay(ax, results, colours, 'u', i)
        lim = first.torque_limit
        if lim is not None:
            for sgn in (1, -1):
                ax.axhline(sgn * lim[i], color='k', ls=':', lw=0.8)
    axs[0].legend(loc='upper right', fontsize=8)
    paths.append(_save(fig, os.path.join(outdir, f'{prefix}controls.png'), plt))

    # PFC outputs
    if any(k.startswith('y_f.') for r in results.values() for k in r.diagnostics):
        fig, axs = _three_axes(plt, f'{scen}: PFC outputs y_f', 'y_f')
        for i, (ax, a) in enumerate(zip(axs, AXES)):
            for n in names:
                r = results[n]
                h = r.diagnostics.get(f'y_f.{a}')
                if h is not None:
                    d = _decimate(r)
                    ax.plot(r.t[d], h[d], color=colours[n], lw=1.0, label=n)
        axs[0].legend(loc='upper right', fontsize=8)
        paths.append(_save(fig, os.path.join(outdir, f'{prefix}pfc.png'), plt))

    # adaptive gains, one panel per family
    families: dict = {}
    for n in names:
        for k in results[n].diagnostics:
            if k.startswith('K'):
                families.setdefault(gain_family(k), []).append((n, k))
    if families:
        fams = sorted(families)[:MAX_GAIN_PANELS]
        ncol = 2 if len(fams) > 3 else 1
        nrow = int(np.ceil(len(fams) / ncol))
        fig, axs = plt.subplots(nrow, ncol, sharex=True,
                                figsize=(9 if ncol == 2 else 8, 2.2 * nrow + 1),
                                squeeze=False)
        fig.suptitle(f'{scen}: adaptive gains')
        styles = ['-', '--', ':', '-.']
        for ax, fam in zip(axs.ravel(), fams):
            for j, (n, k) in enumerate(families[fam]):
                r = results[n]
                d = _decimate(r)
                axis = k.split('.', 1)[1] if '.' in k else ''
                ls = styles[AXES.index(axis) % 4] if axis in AXES else styles[j % 4]
                ax.plot(r.t[d], r.diagnostics[k][d], color=colours[n], ls=ls, lw=1.0,
                        label=f'{n} {k}' if len(names) > 1 else k)
            ax.set_ylabel(fam)
            ax.grid(True, alpha=0.3)
            if len(families[fam]) <= 6:
                ax.legend(fontsize=7, loc='best')
        for ax in axs.ravel()[len(fams):]:
            ax.set_visible(False)
        for col in range(ncol):   # x labels on the lowest visible panel of each column
            rows = [r for r in range(nrow) if r * ncol + col < len(fams)]
            if rows:
                ax = axs[rows[-1], col]
                ax.set_xlabel('time (s)')
                ax.xaxis.set_tick_params(labelbottom=True)
        with_gains = [n for n in names if any(n == m for fam in families.values() for m, _ in fam)]
        if len(names) > 1:
            from matplotlib.lines import Line2D
            fig.legend([Line2D([], [], color=colours[n]) for n in with_gains], with_gains,
                       loc='upper right',
                       ncol=min(len(with_gains), 5), fontsize=8)
        paths.append(_save(fig, os.path.join(outdir, f'{prefix}gains.png'), plt))
    return paths


def plot_learning_curve(results: dict, t0: float, path: str, width: float = 2.0,
                        title: str | None = None) -> str:
    """One PNG: the RMS tracking error per `width`-s window after t0 (metrics.window_rms, log
    scale), one line per run of `results` (name -> RunResult), e.g. an adaptive law, the same law
    frozen at its initial gains, and the PID after a payload pick-up at t0. Returns path."""
    from .metrics import window_rms
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4.5))
    for (name, r), c in zip(results.items(), _colours(len(results))):
        s, v = window_rms(r, t0, width)
        ax.semilogy(s - t0 + 0.5 * width, v, 'o-', color=c, label=name)
    ax.set_xlabel(f'time after the change (s), centre of each {width:g} s window')
    ax.set_ylabel('RMS error, max over axes (rad)')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='small')
    ax.set_title(title or 'learning curve')
    _save(fig, path, plt)
    return path
