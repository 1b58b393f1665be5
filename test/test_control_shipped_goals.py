"""The shipped parameter files (config/asc.yaml, dsac.yaml, fodsac.yaml, pid.yaml) on short cells of
the full actuator model: accuracy against the shipped PID on the same cell, no standing offset under
a constant disturbance torque, and the ablation (the same file with `adapt: false`)."""
import numpy as np
import pytest

from fo_control_ros.control import make_controller
from fo_control_ros.models.vehicle import load_vehicle
from fo_control_ros.result import DIVERGED_ERROR
from fo_control_ros.simulation.perturbations import thesis_setpoint
from fo_control_ros.simulation.runner import run
from fo_control_ros.simulation.scenario import scenario_from_dict

T_FROM = 4.0


def _scenario(duration, vehicle='iris', disturbance=0.0, t_step=4.0, inertia=None, payload=None):
    v = load_vehicle(vehicle)
    plant = {'actuator': 'full', 'disturbances': []}
    if disturbance:
        plant['disturbances'].append({'type': 'pulse', 't0': t_step, 'duration': duration,
                                      'torque': [disturbance * x for x in v.torque_limit]})
    if inertia is not None:
        plant['inertia_scale'] = inertia
    if payload is not None:
        plant['events'] = [{'time': t_step, 'inertia_scale': payload}]
    return scenario_from_dict({'name': 'goal', 'duration': duration, 'vehicle': v.path,
                               'setpoint': thesis_setpoint(1.0), 'plant': plant})


def _fly(name, sc, **params):
    c = make_controller(name, params, vehicle=load_vehicle(sc.vehicle.name))
    return run(sc, c)


def _rms(r, t_from=T_FROM):
    m = r.t >= t_from
    return float(np.max(np.sqrt(np.mean(r.error[m] ** 2, axis=0))))


def _offset(r, last=3.0):
    m = r.t >= r.t[-1] - last
    return float(np.max(np.abs(np.mean(r.error[m], axis=0))))


@pytest.fixture(scope='module')
def nominal():
    sc = _scenario(8.0)
    return {n: _rms(_fly(n, sc)) for n in ('pid', 'asc', 'dsac')}


def test_asc_and_dsac_beat_the_pid_on_the_nominal(nominal):
    # the more accurate of them (ASC with the PFC reference offset) by more than 2x
    assert nominal['asc'] <= 0.5 * nominal['pid']
    assert nominal['dsac'] <= 1.0 * nominal['pid']
    assert nominal['asc'] < 1e-4


@pytest.mark.parametrize('name', ['asc', 'pid', 'dsac', 'fodsac'])
def test_no_standing_offset_under_a_constant_disturbance(name):
    # 10 % of the torque limit from t = 4 s; the last 3 s of a 12 s flight (measured: DSAC
    # 2.8e-5 rad against its nominal 3.9e-5, FO-DSAC 2.2e-5 against 4.1e-5)
    base = _rms(_fly(name, _scenario(8.0)))
    r = _fly(name, _scenario(12.0, disturbance=0.1))
    assert np.all(np.isfinite(r.error))
    assert _offset(r) <= max(2.0 * base, 2e-5), (name, _offset(r), base)


def test_fodsac_offset_of_fractional_order_leaves_a_slow_residual():
    # the torque offset integrated at order alpha = 0.8 (offset_order 'alpha') instead of 1: the
    # error a fractional integral leaves decays as t^-alpha, over 10x the integer order's
    sc = _scenario(12.0, disturbance=0.1)
    integer = _offset(_fly('fodsac', sc))
    fractional = _offset(_fly('fodsac', sc, offset_order='alpha'))
    assert fractional >= 10.0 * integer, (fractional, integer)


def test_dsac_disturbance_rejection_keeps_the_delay_margin():
    # 30 ms input delay and 10 % of the torque limit from t = 8 s: the error gain K_e, pushed
    # to its bound by the step transient, stays where the delayed loop is stable (at the
    # earlier bound 1.0 the loop limit-cycled, 41 % of the samples saturated, RMS 4.6x the PID's)
    from fo_control_ros.robustness.cells import evaluate_cell
    cell = dict(model='full', maneuver='thesis', perturbation='input_delay_30ms&disturbance_10',
                duration=14.0, t_from=5.0)
    dsac = evaluate_cell(dict(cell, controller='dsac'))
    pid = evaluate_cell(dict(cell, controller='pid'))
    assert dsac['saturated'] <= 0.01 and not dsac['diverged']
    assert max(dsac['rms']) <= 0.8 * max(pid['rms']), (dsac['rms'], pid['rms'])


@pytest.mark.parametrize('name', ['asc', 'dsac'])
def test_adaptation_does_the_work_on_the_disturbance(name):
    sc = _scenario(12.0, disturbance=0.1)
    on, off = _fly(name, sc), _fly(name, sc, adapt=False)
    pid = _fly('pid', sc)
    assert _rms(off) >= 1.5 * _rms(on)
    if name == 'asc':
        # where the PID degrades (here 30x its nominal), at least 2x better than the PID
        assert _rms(on) <= 0.5 * _rms(pid)
    else:
        # the offset's proportional and integral parts: measured 0.50x the PID
        assert _rms(on) <= 0.6 * _rms(pid)


def test_frozen_gains_stay_at_their_initial_values():
    r = _fly('dsac', _scenario(2.0, disturbance=0.1, t_step=0.5), adapt=False)
    c = make_controller('dsac')
    assert np.all(r.diagnostics['K_Ie.roll'] == c.p['k_i0_e'][0])
    assert np.all(r.diagnostics['K_Ib.pitch'] == 0.0)
    assert np.all(r.diagnostics['K_e.yaw'] == c.p['k_i0_e'][2])


@pytest.mark.parametrize('name,bound', [('asc', 1e-3), ('dsac', 2e-3), ('fodsac', 1e-3)])
def test_crazyflie_with_a_constant_torque_of_its_own_limit(name, bound):
    r = _fly(name, _scenario(10.0, vehicle='crazyflie', disturbance=0.1))
    lim = np.asarray(r.torque_limit)
    sat = float(np.mean(np.any(np.abs(r.u) >= lim * (1 - 1e-9), axis=1)))
    # 10 % of the Crazyflie's limit is 60 % of the Iris's in angular acceleration: the step
    # transient is large, but the loop neither diverges (DIVERGED_ERROR) nor saturates
    assert np.all(np.isfinite(r.error)) and np.max(np.abs(r.error)) < DIVERGED_ERROR
    assert sat <= 0.05
    # 6 s after the step (0.5 rad without the offset; measured DSAC 1.2e-3, FO-DSAC 3.0e-4 rad,
    # still above 2x the nominal error)
    assert _offset(r) < bound
