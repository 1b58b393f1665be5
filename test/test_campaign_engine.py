"""Campaigns on real Dask processes: an external `dask scheduler` + `dask worker`s on 127.0.0.1, the
embedded LocalCluster, a worker killed mid-campaign, SIGINT and resume."""
import os
import subprocess
import time

import pytest

from campaign_util import FO, Cluster, fo_control, interrupt_when, part_rows, rows, wait_for, write_campaign

SAME = ('controller', 'scenario', 'perturbation', 'seed', 'rms_max', 'rms_roll', 'rms_pitch', 'rms_yaw',
        'max_abs_e_max', 'effort_sum', 'max_abs_u_max', 'sat_frac', 'diverged', 'saturated', 'error', 'overrides')


@pytest.fixture(scope='module')
def cluster(tmp_path_factory):
    c = Cluster(2, log_dir=str(tmp_path_factory.mktemp('dask')))
    yield c
    c.close()


def test_external_cluster_equals_embedded_cell_by_cell(cluster, tmp_path):
    f = write_campaign(tmp_path / 'c.yaml', duration=3.0)
    ext = fo_control('campaign', f, '--output', tmp_path / 'ext', '--scheduler', cluster.address, '--no-progress')
    assert ext.returncode == 0, ext.stderr + ext.stdout
    assert f'scheduler {cluster.address}, 2 workers' in ext.stdout
    emb = fo_control('campaign', f, '--output', tmp_path / 'emb', '--workers', '2', '--no-progress')
    assert emb.returncode == 0, emb.stderr + emb.stdout
    assert 'dashboard http://127.0.0.1:' in emb.stdout
    a = {r['cell_id']: r for r in rows(tmp_path / 'ext')}
    b = {r['cell_id']: r for r in rows(tmp_path / 'emb')}
    assert len(a) == 2 * 4 and set(a) == set(b)
    for k in a:
        assert {c: a[k][c] for c in SAME} == {c: b[k][c] for c in SAME}, k
        assert a[k]['error'] == '' and a[k]['rms_max'] > 0
    # both external workers took cells
    assert len({r['worker'] for r in a.values()}) == 2
    # the shipped columns
    for col in ('cell_id', 'controller', 'scenario', 'perturbation', 'seed', 'rms_max', 'diverged', 'error', 'wall_s'):
        assert col in a[k]


def test_failing_cell_recorded_campaign_goes_on(cluster, tmp_path):
    # one cell whose controller refuses its parameter when the worker builds it
    f = write_campaign(tmp_path / 'c.yaml', controllers=('pid',), duration=2.0, perturbations=[
        {'name': 'nominal'}, {'name': 'gyro', 'set': {'plant.gyro_noise': 0.005}}])
    from fo_control_ros.campaign.engine import dask_client, run_cells
    from fo_control_ros.campaign.spec import load_campaign
    from fo_control_ros.campaign.store import ResultStore
    c = load_campaign(f)
    bad = dict(c.cells[0], cell_id='broken', params=dict(c.cells[0]['params'], rate_p='stiff'))
    store = ResultStore(str(tmp_path / 'out'), c.metric_names)
    with dask_client(cluster.address, log=lambda *_: None) as client:
        counts = run_cells(client, [bad] + c.cells, store, progress=False)
    assert counts['run'] == 3 and counts['errors'] == 1
    store.merge()
    got = {r['cell_id']: r for r in rows(tmp_path / 'out')}
    assert 'rate_p' in got['broken']['error']
    assert all(got[s['cell_id']]['error'] == '' for s in c.cells)


def test_sigint_then_resume_skips_finished_cells(cluster, tmp_path):
    f = write_campaign(tmp_path / 'c.yaml', controllers=('pid', 'asc'), duration=5.0, repeats=3)   # 24 cells
    out = tmp_path / 'out'
    cluster.hold(2)                               # two cells finish, the others wait at the gate
    # the two rows reach the disk although no further cell finishes (flushed when idle)
    code, log = interrupt_when(cluster, ('campaign', f, '--output', out, '--batch', '1'),
                               lambda: part_rows(out) >= 2,
                               'no rows written')
    assert code == 130, log
    assert 'interrupted: finishing the writes' in log
    first = {r['cell_id']: r for r in rows(out)}
    assert len(first) == 2, log
    assert not os.listdir(out / 'parts')          # merged into results.parquet on the way out
    again = fo_control('campaign', f, '--output', out, '--scheduler', cluster.address, '--no-progress')
    assert again.returncode == 0, again.stdout + again.stderr
    assert '2 done already, 22 to run' in again.stdout
    final = {r['cell_id']: r for r in rows(out)}
    assert len(final) == 24 and all(r['error'] == '' for r in final.values())
    for k, r in first.items():                    # the finished cells were not run again
        assert final[k]['finished_at'] == r['finished_at'] and final[k]['worker'] == r['worker']
    third = fo_control('campaign', f, '--output', out, '--scheduler', cluster.address, '--no-progress')
    assert '24 done already, 0 to run' in third.stdout


@pytest.mark.parametrize('batch', [1, 3])
def test_worker_killed_mid_campaign_no_cell_lost_or_duplicated(tmp_path, batch):
    c = Cluster(2, log_dir=str(tmp_path))
    try:
        f = write_campaign(tmp_path / 'c.yaml', controllers=('pid', 'asc'), duration=5.0, repeats=3)  # 24 cells
        out = tmp_path / 'out'
        c.hold(1)                                 # one task (batch cells) finishes before the kill
        p = subprocess.Popen([FO, 'campaign', f, '--output', out, '--scheduler', c.address, '--no-progress',
                              '--batch', str(batch)],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            assert wait_for(lambda: part_rows(out) >= 1, timeout=300), 'no rows written'
            done_at_kill = part_rows(out)
            t_kill = time.time()
            c.workers[0].kill()                   # SIGKILL: no goodbye to the scheduler
            c.workers[0].wait()
            c.release()
            log, _ = p.communicate(timeout=600)
        finally:
            c.release()
            if p.poll() is None:
                p.kill()
        assert p.returncode == 0, log
        assert done_at_kill == batch
        got = rows(out)
        ids = [r['cell_id'] for r in got]
        assert len(ids) == 24 and len(set(ids)) == 24
        assert all(r['error'] == '' for r in got), [r['error'] for r in got if r['error']]
        # nothing came from the dead worker after the kill; the survivor finished the campaign
        dead = f':{c.workers[0].pid}'
        assert all(r['finished_at'] <= t_kill for r in got if r['worker'].endswith(dead))
        assert sum(r['finished_at'] > t_kill and not r['worker'].endswith(dead) for r in got) == 24 - batch
    finally:
        c.close()
