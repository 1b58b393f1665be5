"""Gain drift in 60 s runs and the adaptive dead-zone inverse on the hard maneuver (docs/robustness.md,
section 7): numbers measured with the shipped files, asserted with margin."""
from fo_control_ros.robustness.cells import evaluate_cell

STRONG = {'sigma_e': [0.3] * 3, 'sigma_x': [0.3] * 6, 'sigma_u': [0.3] * 3}
WEAK = {'sigma_e': [0.05] * 3, 'sigma_x': [0.05] * 6, 'sigma_u': [0.05] * 3}
FREEZE = dict(STRONG, dead_band=[1.5e-3] * 3, dead_band_freeze=True)


def cell(controller, pert, maneuver, duration, t_from, **kw):
    return evaluate_cell(dict(controller=controller, model='full', maneuver=maneuver, perturbation=pert,
                              duration=duration, t_from=t_from, **kw))


def test_the_shipped_leak_cuts_the_nominal_gain_drift_of_a_60s_run():
    """dsac.yaml leaks K_Ix, K_Iu at 0.5 1/s toward their model-matching start (leak_to initial):
    the 60 s relative gain slope 0.022 /s against 0.027 /s with the leaks at 0.05 1/s, RMS
    3.9e-5 / 3.5e-5 rad (the gains are still settling: below 1e-3 /s at 240 s, next test)."""
    shipped = cell('dsac', 'nominal', 'thesis', 60.0, 5.0)
    weak = cell('dsac', 'nominal', 'thesis', 60.0, 5.0, params=WEAK)
    print(f'dsac full/thesis/nominal 60 s gain slope: shipped {shipped["gain_slope"]:.2e} /s, '
          f'sigma 0.05 {weak["gain_slope"]:.2e} /s; rms {max(shipped["rms"]):.2e} / {max(weak["rms"]):.2e}')
    assert shipped['gain_slope'] < 0.9 * weak['gain_slope']
    assert max(shipped['rms']) < 1e-4 and max(weak['rms']) < 1e-4


def test_dead_band_freeze_holds_every_gain_in_a_60s_nominal_run():
    """Goal: final slope of every gain under 1e-3 of its value per second; met on the nominal thesis
    flight with the freezing dead band, at the cost of an error of the order of the band."""
    r = cell('dsac', 'nominal', 'thesis', 60.0, 5.0, params=FREEZE)
    print(f'dsac + freezing dead band 60 s: gain slope {r["gain_slope"]:.2e} /s, rms {max(r["rms"]):.2e}')
    assert r['gain_slope'] < 1e-3
    assert not r['diverged'] and max(r['rms']) < 1.5e-3


def _dead_zone_ratio(controller, options=(), params=None):
    s = dict(controller=controller, model='full', maneuver='hard', duration=6.0, t_from=2.0,
             options=list(options), params=dict(params or {}))
    nom = evaluate_cell(dict(s, perturbation='nominal'))
    dz = evaluate_cell(dict(s, perturbation='dead_zone', peak_u=nom['peak_u']))
    return max(a / b for a, b in zip(dz['rms'], nom['rms'])), dz


def test_adaptive_deadzone_inverse_halves_the_pid_error_on_the_hard_dead_zone():
    """Measured (6 s, RMS after 2 s, max axis): dead zone dsac+adzi (source 003's update) 0.100
    rad, dsac without an inverse 0.181, PID 0.200; to each one's nominal 2.78x, 4.56x, 2.61x
    (DSAC's nominal is half the PID's)."""
    adzi, rec = _dead_zone_ratio('dsac', ['adzi'])
    plain, bare = _dead_zone_ratio('dsac', params={'stages': ['gyro_bias']})
    pid, prec = _dead_zone_ratio('pid')
    print(f'full/hard/dead_zone RMS: dsac+adzi {max(rec["rms"]):.3f}, dsac {max(bare["rms"]):.3f}, '
          f'pid {max(prec["rms"]):.3f}; ratio to nominal {adzi:.2f} / {plain:.2f} / {pid:.2f}')
    assert not rec['diverged'] and rec['saturated'] <= 0.05
    assert max(rec['rms']) <= 0.6 * max(prec['rms'])
    assert max(rec['rms']) <= max(bare['rms']) / 1.5          # the inverse does the work
    assert adzi < 3.0


def test_shipped_gains_settle_below_the_drift_goal_in_a_240s_run():
    """The 60 s slope of the shipped file (0.022 /s) is the gains still settling, not a drift:
    measured 9.2e-4 /s at 240 s, with the RMS at 3.8e-5 rad (3.9e-5 over the 60 s run)."""
    r = cell('dsac', 'nominal', 'thesis', 240.0, 5.0)
    print(f'dsac full/thesis/nominal 240 s: gain slope {r["gain_slope"]:.2e} /s, rms {max(r["rms"]):.2e}')
    assert r['gain_slope'] < 1e-3
    assert not r['diverged'] and max(r['rms']) < 1e-4
