"""`fo-control report DIR`: what a campaign says, as PNGs and one self-contained HTML page.

For every base scenario:
    heatmap_<scenario>.png   degradation ratio, controller x perturbation: median over seeds of
                             rms_max divided by the same controller's median on the baseline
                             perturbation (the campaign's `baseline`, default nominal); cells
                             that diverged in any seed read 'div', failed cells 'err'
    box_<scenario>.png       rms_max over the Monte Carlo seeds, per perturbation and controller
worst_<n>.png                the N worst cells (highest ratio, diverged first) flown again with the
                             runner (cells are deterministic), tracking error per axis over time
report.html                  the same figures as interactive plotly charts with plotly.js inline
                             (opens without network), plus the table of every (cell, seeds) group
"""
import html
import json
import math
import os
from collections import defaultdict

import numpy as np

AXES = ('roll', 'pitch', 'yaw')


def load_rows(outdir: str) -> list:
    import pyarrow.parquet as pq
    path = os.path.join(outdir, 'results.parquet')
    if not os.path.isfile(path):
        raise FileNotFoundError(
            f'{path} not found: run `fo-control campaign FILE --output {outdir}` first')
    return pq.read_table(path).to_pylist()


def _baseline(outdir, rows) -> str:
    import yaml
    path = os.path.join(outdir, 'campaign.yaml')
    if os.path.isfile(path):
        with open(path) as f:
            b = (yaml.safe_load(f) or {}).get('baseline')
        if b:
            return b
    if any(r['perturbation'] == 'nominal' for r in rows):
        return 'nominal'
    return rows[0]['perturbation']


def _order(outdir):
    """(controllers, perturbations) in the campaign file's order, or None without a readable file.
    """
    from fo_control_ros.campaign.spec import load_campaign
    try:
        c = load_campaign(os.path.join(outdir, 'campaign.yaml'))
    except (ValueError, OSError):
        return None
    return list(c.controllers), [p[0] for p in c.perturbations]


def summarise(rows, baseline: str, order=None) -> dict:
    """scenario -> {'controllers', 'perturbations', 'cells': {(ctrl, pert): {...}}}, in campaign
    order."""
    out = {}
    if order:
        rank_c = {c: i for i, c in enumerate(order[0])}
        rank_p = {p: i for i, p in enumerate(order[1])}
        rows = sorted(rows, key=lambda r: (rank_c.get(r['controller'], 1e9),
                                           rank_p.get(r['perturbation'], 1e9)))
    for r in rows:
        s = out.setdefault(r['scenario'],
                           {'controllers': [], 'perturbations': [], 'groups': defaultdict(list)})
        if r['controller'] not in s['controllers']:
            s['controllers'].append(r['controller'])
        if r['perturbation'] not in s['perturbations']:
            s['perturbations'].append(r['perturbation'])
        s['groups'][(r['controller'], r['perturbation'])].append(r)
    for s in out.values():
        # baseline first, then the file's order of first sight
        if baseline in s['perturbations']:
            s['perturbations'].remove(baseline)
            s['perturbations'].insert(0, baseline)
        cells = {}
        for key, grp in s['groups'].items():
            ok = [g for g in grp if not g['error']]
            rms = [g['rms_max'] for g in ok]
            cells[key] = {'n': len(grp), 'errors': len(grp) - len(ok),
                          'diverged': sum(bool(g['diverged']) for g in ok),
                          'median': float(np.median(rms)) if rms else math.nan, 'rms': rms,
                          'sat': float(np.mean([g['sat_frac'] for g in ok])) if ok else math.nan,
                          'error': next((g['error'] for g in grp if g['error']), '')}
        for (c, p), cell in cells.items():
            base = cells.get((c, baseline))
            b = base['median'] if base else math.nan
            cell['ratio'] = cell['median'] / b if b and math.isfinite(b) and b > 0 else math.nan
        s['cells'] = cells
        del s['groups']
    return out


def _label(cell) -> str:
    if cell is None:
        return ''
    if cell['errors'] == cell['n']:
        return 'err'
    if cell['diverged']:
        return 'div'
    r = cell['ratio']
    return '' if not math.isfinite(r) else (f'{r:.2f}' if r < 10 else f'{r:.0f}')


def _matrix(s):
    C, P = s['controllers'], s['perturbations']
    z = np.full((len(C), len(P)), np.nan)
    text = [['' for _ in P] for _ in C]
    for i, c in enumerate(C):
        for j, p in enumerate(P):
            cell = s['cells'].get((c, p))
            text[i][j] = _label(cell)
            if cell is None:
                continue
            if cell['diverged'] or cell['errors'] == cell['n']:
                # shown at the top of the scale
                z[i, j] = np.nan if cell['errors'] == cell['n'] else 3.0
            elif math.isfinite(cell['ratio']):
                z[i, j] = min(3.0, math.log10(max(cell['ratio'], 1e-3)))
    return z, text


def worst_cells(rows, summary, n: int) -> list:
    """The n worst rows: diverged first, then by ratio to the controller's baseline median."""
    def key(r):
        cell = summary[r['scenario']]['cells'].get((r['controller'], r['perturbation']))
        base = summary[r['scenario']]['cells'].get((r['controller'],
                                                    summary[r['scenario']]['perturbations'][0]))
        b = base['median'] if base else math.nan
        known = b and math.isfinite(b) and b > 0 and r['rms_max'] is not None
        ratio = r['rms_max'] / b if known else 0.0
        return (bool(r['diverged']), ratio if math.isfinite(ratio) else 1e300, cell is not None)
    ok = [r for r in rows if not r['error']]
    ranked = sorted(ok, key=key, reverse=True)
    out, seen = [], set()
    # one seed per (scenario, controller, perturbation)
    for r in ranked:
        k = (r['scenario'], r['controller'], r['perturbation'])
        if k not in seen:
            seen.add(k)
            out.append(r)
        if len(out) >= n:
            break
    return out


def _rerun(row):
    from fo_control_ros.campaign.cell import run_spec
    result, t_from = run_spec(json.loads(row['spec']))
    return result, t_from


def _decimate(t, y, n=1500):
    step = max(1, len(t) // n)
    return t[::step], y[::step]


def heatmap_png(path, z, rows, cols, text, title, label, vmin=0.0, vmax=3.0, fontsize=8):
    """The one heatmap of the experiments (campaign reports, the robustness table): z (rows x
    cols, NaN blank) on a red-yellow-green scale, a text label per cell."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(cols) + 2.5), 0.32 * len(rows) + 2.2))
    im = ax.imshow(np.ma.masked_invalid(z), cmap='RdYlGn_r', vmin=vmin, vmax=vmax, aspect='auto')
    ax.set_xticks(range(len(cols)), cols, rotation=60, ha='right', fontsize=fontsize)
    ax.set_yticks(range(len(rows)), rows, fontsize=fontsize)
    for i in range(len(rows)):
        for j in range(len(cols)):
            if text[i][j]:
                ax.text(j, i, text[i][j], ha='center', va='center', fontsize=fontsize - 2)
    fig.colorbar(im, ax=ax, label=label)
    ax.set_title(title, fontsize=fontsize + 1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_pngs(outdir, summary, worst_runs) -> list:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    paths = []
    for sname, s in summary.items():
        z, text = _matrix(s)
        C, P = s['controllers'], s['perturbations']
        paths.append(heatmap_png(os.path.join(outdir, f'heatmap_{sname}.png'), z, C, P, text,
                                 f'{sname}: degradation ratio (median over seeds)',
                                 'log10 RMS ratio to baseline', vmin=0, vmax=3))

        fig, ax = plt.subplots(figsize=(max(6, 0.75 * len(P) + 2), 4))
        width = 0.8 / max(1, len(C))
        for i, c in enumerate(C):
            data = [s['cells'].get((c, p), {}).get('rms') or [np.nan] for p in P]
            pos = np.arange(len(P)) + (i - (len(C) - 1) / 2) * width
            bp = ax.boxplot([[v for v in d if np.isfinite(v) and v > 0] or [np.nan] for d in data],
                            positions=pos,
                            widths=width * 0.9, patch_artist=True, manage_ticks=False)
            # seeds that agree give a flat box
            for part in ('boxes', 'medians', 'whiskers', 'caps'):
                for b in bp[part]:
                    b.set_color(plt.cm.tab10(i))
                    b.set_linewidth(1.5)
            ax.plot([], [], color=plt.cm.tab10(i), lw=6, label=c)
        ax.set_yscale('log')
        ax.set_xticks(range(len(P)), P, rotation=45, ha='right', fontsize=8)
        ax.set_ylabel('max over axes of RMS e (rad)')
        ax.set_title(f'{sname}: RMS over Monte Carlo seeds')
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(os.path.join(outdir, f'box_{sname}.png'))
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    for k, (row, result, t_from) in enumerate(worst_runs, 1):
        fig, ax = plt.subplots(figsize=(8, 3.2))
        for i, a in enumerate(AXES):
            ax.plot(result.t, result.error[:, i], lw=0.8, label=a)
        ax.axvline(t_from, color='k', ls=':', lw=0.8)
        ax.set_xlabel('t (s)')
        ax.set_ylabel('e = y_m - angle (rad)')
        ax.set_title(_cell_title(row), fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(os.path.join(outdir, f'worst_{k}.png'))
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def _cell_title(row) -> str:
    flag = ' DIVERGED' if row['diverged'] else ''
    return (
        f'{row["controller"]} / {row["scenario"]} / {row["perturbation"]} / seed {row["seed"]}: '
            f'RMS max {row["rms_max"]:.3g} rad{flag}')


def write_html(outdir, summary, worst_runs, rows, baseline) -> str:
    import plotly.graph_objects as go
    from plotly.offline import get_plotlyjs
    parts = []
    config = {'displaylogo': False, 'responsive': True}

    def add(fig, div):
        parts.append(fig.to_html(full_html=False, include_plotlyjs=False, div_id=div,
                                 config=config))

    for n, (sname, s) in enumerate(summary.items()):
        z, text = _matrix(s)
        C, P = s['controllers'], s['perturbations']
        hover = [[_hover(s['cells'].get((c, p))) for p in P] for c in C]
        fig = go.Figure(go.Heatmap(z=z.tolist(), x=P, y=C, text=text, texttemplate='%{text}',
                                   zmin=0, zmax=3,
                                   colorscale='RdYlGn', reversescale=True, customdata=hover,
                                   hovertemplate='%{y} / %{x}<br>%{customdata}<extra></extra>',
                                   colorbar={'title': {'text': 'log10 ratio'}}))
        fig.update_layout(title=f'{sname}: degradation ratio to {baseline} (median over seeds)',
                          height=220 + 40 * len(C),
                          margin={'l': 80, 'r': 20, 't': 50, 'b': 120})
        parts.append(f'<h2>{html.escape(sname)}</h2>')
        add(fig, f'heatmap-{n}')
        fig = go.Figure()
        for c in C:
            xs, ys = [], []
            for p in P:
                for v in s['cells'].get((c, p), {}).get('rms') or []:
                    if np.isfinite(v) and v > 0:
                        xs.append(p)
                        ys.append(v)
            fig.add_trace(go.Box(x=xs, y=ys, name=c, boxpoints='all', jitter=0.3, pointpos=0))
        fig.update_layout(boxmode='group', yaxis_type='log', yaxis_title='RMS max (rad)',
                          height=420,
                          title=f'{sname}: RMS over Monte Carlo seeds', margin={'b': 120})
        add(fig, f'box-{n}')
    if worst_runs:
        parts.append('<h2>Worst cells (flown again)</h2>')
    for k, (row, result, t_from) in enumerate(worst_runs, 1):
        fig = go.Figure()
        for i, a in enumerate(AXES):
            t, e = _decimate(result.t, result.error[:, i])
            fig.add_trace(go.Scatter(x=t.tolist(),
                                     y=[float(v) if np.isfinite(v) else None for v in e], name=a,
                                     mode='lines'))
        fig.add_vline(x=t_from, line_dash='dot')
        fig.update_layout(title=_cell_title(row), xaxis_title='t (s)', yaxis_title='e (rad)',
                          height=340)
        add(fig, f'worst-{k}')
    table = _table(summary)
    n_err = sum(bool(r['error']) for r in rows)
    n_div = sum(bool(r['diverged']) for r in rows)
    title = html.escape(rows[0]['campaign'] if rows else 'campaign')
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Campaign {title}</title>
<style>body{{font-family:sans-serif;margin:1.5em;max-width:1400px}}
table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}
td:first-child,td:nth-child(2),td:nth-child(3){{text-align:left}}</style>
<script>{get_plotlyjs()}</script></head><body>
<h1>Campaign {title}</h1>
<p>{len(rows)} cells, {n_div} diverged, {n_err} failed. Ratio: median over seeds of the
max-over-axes RMS tracking error, divided by the same controller's median on
<b>{html.escape(baseline)}</b>.
'div': diverged in at least one seed; 'err': every seed failed.</p>
{''.join(parts)}
<h2>All cells</h2>{table}
</body></html>
"""
    path = os.path.join(outdir, 'report.html')
    with open(path, 'w') as f:
        f.write(page)
    return path


def _hover(cell) -> str:
    if cell is None:
        return 'no cell'
    return (f'median RMS {cell["median"]:.3g} rad, ratio {cell["ratio"]:.3g}, seeds {cell["n"]}, '
            f'diverged {cell["diverged"]}, failed {cell["errors"]}, saturated '
            f'{100 * cell["sat"]:.1f} %'
            + (f'<br>{html.escape(cell["error"][:120])}' if cell['error'] else ''))


def _table(summary) -> str:
    head = ('<tr><th>scenario</th><th>controller</th><th>perturbation</th><th>seeds</th>'
            '<th>median RMS (rad)</th><th>ratio</th><th>diverged</th><th>failed</th>'
            '<th>saturated %</th></tr>')
    body = []
    for sname, s in summary.items():
        for c in s['controllers']:
            for p in s['perturbations']:
                cell = s['cells'].get((c, p))
                if cell is None:
                    continue
                body.append(
                    f'<tr><td>{html.escape(sname)}</td><td>{html.escape(c)}</td>'
                    f'<td>{html.escape(p)}</td><td>{cell["n"]}</td><td>{cell["median"]:.4g}</td>'
                    f'<td>{cell["ratio"]:.3g}</td><td>{cell["diverged"]}</td>'
                    f'<td>{cell["errors"]}</td><td>{100 * cell["sat"]:.1f}</td></tr>')
    return f'<table>{head}{"".join(body)}</table>'


def write_report(outdir: str, worst: int = 3) -> list:
    rows = load_rows(outdir)
    if not rows:
        raise ValueError(f'{outdir}/results.parquet has no rows')
    baseline = _baseline(outdir, rows)
    summary = summarise(rows, baseline, _order(outdir))
    runs = []
    for r in worst_cells(rows, summary, worst):
        result, t_from = _rerun(r)
        runs.append((r, result, t_from))
    paths = write_pngs(outdir, summary, runs)
    paths.append(write_html(outdir, summary, runs, rows, baseline))
    return paths
