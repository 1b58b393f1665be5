"""fo-control report: PNGs and one self-contained HTML page, opened in real headless Chromium."""
import os
import re
import shutil
import subprocess
import tempfile

import numpy as np
import pytest

from campaign_util import fo_control

CHROMIUM = '/usr/bin/chromium'
needs_chromium = pytest.mark.skipif(not os.path.exists(CHROMIUM),
                                    reason='Chromium not installed (apt-get install -y chromium); .ci/run installs it')
# records console.error / console.warn / uncaught errors into the DOM, read back with --dump-dom
HOOK = """<script>window.__errors=[];(function(){var f=function(k){var o=console[k];console[k]=function(){
window.__errors.push(k+': '+Array.prototype.join.call(arguments,' '));o.apply(console,arguments);};};
f('error');f('warn');window.addEventListener('error',function(e){window.__errors.push('uncaught: '+e.message);});
window.addEventListener('unhandledrejection',function(e){window.__errors.push('rejection: '+e.reason);});
window.addEventListener('load',function(){setTimeout(function(){var p=document.createElement('pre');
p.id='console-errors';p.textContent=JSON.stringify(window.__errors);document.body.appendChild(p);},500);});})();</script>"""


def chromium(url, *extra, timeout=180):
    ud = tempfile.mkdtemp(prefix='chromium-')
    try:
        return subprocess.run(
            [CHROMIUM, '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
             '--disable-background-networking', '--disable-component-update', '--disable-sync',
             f'--user-data-dir={ud}', '--enable-logging=stderr', '--v=0', '--virtual-time-budget=20000',
             *extra, url], capture_output=True, text=True, timeout=timeout)
    finally:
        shutil.rmtree(ud, ignore_errors=True)


def open_page(path, tmp_path):
    """(recorded console errors, uncaught errors in Chromium's log, DOM after load)."""
    import json
    with open(path) as f:
        page = f.read()
    probe = tmp_path / ('probe_' + os.path.basename(path))
    probe.write_text(page.replace('<head>', '<head>' + HOOK, 1) if '<head>' in page else HOOK + page)
    run = chromium(f'file://{probe}', '--dump-dom')
    m = re.search(r'<pre id="console-errors">(.*?)</pre>', run.stdout, re.S)
    assert m, 'the console probe did not report (page did not finish loading?)\n' + run.stderr[-2000:]
    import html
    recorded = json.loads(html.unescape(m.group(1)))
    uncaught = [ln for ln in run.stderr.splitlines() if ':CONSOLE' in ln and 'Uncaught' in ln]
    return recorded, uncaught, run.stdout


@pytest.fixture(scope='module')
def campaign_dir(tmp_path_factory):
    """The shipped smoke campaign (64 cells), run cell by cell with the runner."""
    from fo_control_ros.campaign.cell import run_cell
    from fo_control_ros.campaign.spec import load_campaign
    from fo_control_ros.campaign.store import ResultStore
    out = tmp_path_factory.mktemp('report')
    c = load_campaign('smoke')
    shutil.copyfile(c.path, out / 'campaign.yaml')
    store = ResultStore(str(out), c.metric_names)
    cells = list(c.cells)
    # one cell that fails and one pushed to divergence, so the page shows both markers
    bad = dict(cells[0], cell_id='failing', perturbation='broken', params=dict(cells[0]['params'], att_p='x'))
    wild = dict(cells[0], cell_id='wild', perturbation='wild', diverge_above=1e-6)
    store.append([run_cell(s) for s in cells + [bad, wild]])
    store.merge()
    return out, len(cells) + 2


def test_report_files_and_numbers(campaign_dir):
    out, n = campaign_dir
    r = fo_control('report', out, '--worst', '2')
    assert r.returncode == 0, r.stderr
    for name in ('heatmap_thesis_tracking.png', 'box_thesis_tracking.png', 'heatmap_steps.png', 'box_steps.png',
                 'worst_1.png', 'worst_2.png', 'report.html'):
        assert os.path.getsize(out / name) > 5000, name
    from fo_control_ros.campaign.report import load_rows, summarise
    rows = load_rows(str(out))
    assert len(rows) == n
    s = summarise(rows, 'nominal')['thesis_tracking']
    nominal = s['cells'][('pid', 'nominal')]
    assert nominal['ratio'] == pytest.approx(1.0)
    inertia = s['cells'][('pid', 'inertia[inertia_scale=2]')]
    pid_rows = [x for x in rows if x['controller'] == 'pid' and x['error'] == ''
                and x['scenario'] == 'thesis_tracking']
    med = lambda p: np.median([x['rms_max'] for x in pid_rows if x['perturbation'] == p])  # noqa: E731
    assert inertia['ratio'] == pytest.approx(med('inertia[inertia_scale=2]') / med('nominal'))
    assert s['cells'][('pid', 'broken')]['errors'] == 1 and s['cells'][('pid', 'wild')]['diverged'] == 1
    text = (out / 'report.html').read_text()
    assert not re.search(r'<(script|link|img)[^>]+(src|href)\s*=\s*["\']?(https?:)?//', text), 'page loads from network'
    assert '>err<' in text or '"err"' in text


@needs_chromium
def test_console_probe_sees_errors(tmp_path):
    bad = tmp_path / 'bad.html'
    bad.write_text('<html><head></head><body><script>console.error("boom"); missingFunction();</script></body></html>')
    recorded, uncaught, _ = open_page(bad, tmp_path)
    assert any('boom' in e for e in recorded) and any('missingFunction' in e for e in recorded)
    assert uncaught


@needs_chromium
def test_report_opens_in_headless_chromium(campaign_dir, tmp_path):
    out, _ = campaign_dir
    if not (out / 'report.html').exists():
        assert fo_control('report', out, '--worst', '2').returncode == 0
    recorded, uncaught, dom = open_page(out / 'report.html', tmp_path)
    assert recorded == [] and uncaught == []
    # every plot rendered by plotly.js: one main SVG per figure at least (a heatmap and a box per
    # scenario, 2 worst)
    figures = len(re.findall(r'<div id="(heatmap|box|worst)-\d+"', dom))
    assert figures == 6
    assert len(re.findall(r'class="main-svg"', dom)) >= figures
    assert 'class="heatmaplayer' in dom and 'class="boxlayer' in dom and 'class="scatterlayer' in dom
    shot = tmp_path / 'shot.png'
    run = chromium(f'file://{out / "report.html"}', f'--screenshot={shot}', '--window-size=1280,2000')
    assert shot.exists(), run.stderr[-2000:]
    import matplotlib.image as mpimg
    img = mpimg.imread(str(shot))[..., :3]
    non_white = np.mean(np.any(img < 0.95, axis=2))
    colours = len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    assert non_white > 0.05 and colours > 100, (non_white, colours)
    # the heatmap's red (diverged) and green (ratio ~1) cells are on screen
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert np.sum((r > 0.55) & (g < 0.2) & (b < 0.25)) > 500
    assert np.sum((g > 0.35) & (r < 0.2) & (b < 0.35)) > 500
