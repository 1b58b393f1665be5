"""The robustness claims that hold for the shipped DSAC file (config/dsac.yaml, drift protection on),
checked on short cells (6 s, metrics after 2 s) of the robustness table. The full table and the
claims that do NOT hold are in docs/robustness.md (section 7)."""
import pytest

from fo_control_ros.robustness.cells import evaluate_cell


def cell(controller, pert, model, maneuver, peak=None):
    s = dict(controller=controller, model=model, maneuver=maneuver, perturbation=pert, duration=6.0, t_from=2.0)
    if peak is not None:
        s['peak_u'] = peak
    return evaluate_cell(s)


def ratio(r, nominal):
    return max(a / b for a, b in zip(r['rms'], nominal['rms']))


@pytest.fixture(scope='module')
def hard_nominal():
    return cell('dsac', 'nominal', 'full', 'hard')


@pytest.mark.parametrize('pert', ['inertia_x2', 'motor_lag_x2', 'input_delay_10ms', 'crazyflie'])
def test_dsac_within_2x_of_nominal_on_the_hard_maneuver(hard_nominal, pert):
    r = cell('dsac', pert, 'full', 'hard')
    x = ratio(r, hard_nominal)
    print(f'dsac full/hard/{pert}: ratio {x:.3f}, saturated {r["saturated"]:.3f}, max|e| {r["max_abs_e"]:.3f}')
    assert not r['diverged'] and r['saturated'] <= 0.05
    assert x <= 2.0


@pytest.mark.parametrize('pert', ['input_delay_20ms', 'input_delay_30ms'])
def test_dsac_no_limit_cycle_at_the_torque_limit_with_input_delay(pert):
    """The unprotected thesis set saturates 56-79 % of the time here (limit cycle); the protected one
    stays bounded with the torque off its limit."""
    r = cell('dsac', pert, 'full', 'thesis')
    print(f'dsac full/thesis/{pert}: rms {max(r["rms"]):.3e}, saturated {r["saturated"]:.3f}')
    assert not r['diverged'] and r['saturated'] <= 0.05 and max(r['rms']) < 0.02


def test_dsac_degrades_less_than_pid_at_three_times_the_reference_frequency():
    out = {}
    for c in ('dsac', 'pid'):
        nom, f3 = cell(c, 'nominal', 'full', 'thesis'), cell(c, 'ref_freq_x3', 'full', 'thesis')
        out[c] = ratio(f3, nom)
    print(f'reference frequency x3, full/thesis: ratio dsac {out["dsac"]:.2f}, pid {out["pid"]:.2f}')
    assert out['pid'] > 2.0 and out['dsac'] < out['pid']
