"""Gain drift in 60 s runs and the adaptive dead-zone inverse on the hard maneuver (docs/robustness.md,
section 7): numbers measured with the shipped files, asserted with margin."""
from fo_control_ros.robustness.cells import evaluate_cell

STRONG = {'sigma_e': [0.3] * 3, 'sigma_x': [0.3] * 6, 'sigma_u': [0.3] * 3}
FREEZE = dict(STRONG, dead_band=[1.5e-3] * 3, dead_band_freeze=True)


def cell(controller, pert, maneuver, duration, t_from, **kw):
    return evaluate_cell(dict(controller=controller, model='full', maneuver=maneuver, perturbation=pert,
                              duration=duration, t_from=t_from, **kw))


def test_stronger_leak_cuts_the_nominal_gain_drift_of_a_60s_run():
    """sigma 0.05 1/s (shipped) leaves the gains settling at 60 s (relative slope 0.033 /s);
    sigma 0.3 1/s: 0.016 /s (still above the 1e-3 /s goal), at 1.07x the nominal RMS (5.8e-5 ->
    6.2e-5 rad): the leak pulls the gains toward their model-matching start (leak_to initial),
    which already tracks."""
    shipped = cell('dsac', 'nominal', 'thesis', 60.0, 5.0)
    strong = cell('dsac', 'nominal', 'thesis', 60.0, 5.0, params=STRONG)
    print(f'dsac full/thesis/nominal 60 s gain slope: sigma 0.05 {shipped["gain_slope"]:.2e} /s, '
          f'sigma 0.3 {strong["gain_slope"]:.2e} /s; rms {max(shipped["rms"]):.2e} / {max(strong["rms"]):.2e}')
    assert shipped['gain_slope'] > 0.03
    assert strong['gain_slope'] < 0.6 * shipped['gain_slope']
    assert max(shipped['rms']) < 1e-4 and max(strong['rms']) < 1.5e-4


def test_dead_band_freeze_holds_every_gain_in_a_60s_nominal_run():
    """Goal: final slope of every gain under 1e-3 of its value per second; met on the nominal thesis
    flight with the freezing dead band, at the cost of an error of the order of the band."""
    r = cell('dsac', 'nominal', 'thesis', 60.0, 5.0, params=FREEZE)
    print(f'dsac + freezing dead band 60 s: gain slope {r["gain_slope"]:.2e} /s, rms {max(r["rms"]):.2e}')
    assert r['gain_slope'] < 1e-3
    assert not r['diverged'] and max(r['rms']) < 1.5e-3


def _dead_zone_ratio(controller, options=()):
    s = dict(controller=controller, model='full', maneuver='hard', duration=6.0, t_from=2.0, options=list(options))
    nom = evaluate_cell(dict(s, perturbation='nominal'))
    dz = evaluate_cell(dict(s, perturbation='dead_zone', peak_u=nom['peak_u']))
    return max(a / b for a, b in zip(dz['rms'], nom['rms'])), dz


def test_adaptive_deadzone_inverse_degrades_less_than_the_pid_on_the_hard_dead_zone():
    """Measured (6 s, RMS after 2 s, ratio to each one's nominal): dsac+adzi 2.52x, PID 2.61x."""
    adzi, rec = _dead_zone_ratio('dsac', ['adzi'])
    pid, _ = _dead_zone_ratio('pid')
    print(f'full/hard/dead_zone ratio: dsac+adzi {adzi:.2f}, pid {pid:.2f}')
    assert not rec['diverged'] and rec['saturated'] <= 0.05
    assert adzi < 3.0 and adzi < pid


def test_shipped_gains_settle_below_the_drift_goal_in_a_240s_run():
    """The 60 s slope of the shipped file (0.033 /s) is the gains still settling, not a drift:
    measured 8.2e-4 /s at 240 s, with the RMS at 5.8e-5 rad (5.8e-5 over the 60 s run)."""
    r = cell('dsac', 'nominal', 'thesis', 240.0, 5.0)
    print(f'dsac full/thesis/nominal 240 s: gain slope {r["gain_slope"]:.2e} /s, rms {max(r["rms"]):.2e}')
    assert r['gain_slope'] < 1e-3
    assert not r['diverged'] and max(r['rms']) < 1e-4
