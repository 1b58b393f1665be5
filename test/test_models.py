"""Models: kinematics, vehicles and mixer, rigid body (RK4), actuators, dead zone, delays, reference model."""
import math

import numpy as np
import pytest

from fo_control_ros.models import kinematics as kin
from fo_control_ros.models.config import ConfigError
from fo_control_ros.models.deadzone import DeadZone, smooth_inverse
from fo_control_ros.models.plant import AttitudePlant
from fo_control_ros.models.reference import ReferenceModel
from fo_control_ros.models.vehicle import load_vehicle, vehicle_from_dict

RNG = np.random.default_rng(1234)


def random_angles(n):
    return np.column_stack([RNG.uniform(-3, 3, n), RNG.uniform(-1.5, 1.5, n), RNG.uniform(-3, 3, n)])


# ---- kinematics ------------------------------------------------------------------------------
def test_euler_quaternion_round_trip_and_rotation_matrix():
    a = random_angles(500)
    q = kin.euler_to_quaternion(a)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-14)
    assert np.all(q[:, 0] >= 0)
    assert np.allclose(kin.quaternion_to_euler(q), a, atol=1e-9)
    # the quaternion and the ZYX matrix are the same rotation
    assert np.allclose(kin.quaternion_to_rotation_matrix(q), kin.rotation_matrix(a), atol=1e-13)
    # R = Rz(psi) Ry(theta) Rx(phi) built from elementary rotations
    phi, theta, psi = a[7]
    Rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    Ry = np.array([[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]])
    Rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    assert np.allclose(kin.rotation_matrix(a[7]), Rz @ Ry @ Rx, atol=1e-14)
    # -q is the same rotation
    assert np.allclose(kin.quaternion_to_euler(-q), a, atol=1e-9)


def test_euler_rates_inverse_and_matrix():
    a = random_angles(200)
    w = RNG.normal(size=(200, 3))
    ad = kin.euler_rates(a, w)
    assert np.allclose(kin.body_rates_from_euler_rates(a, ad), w, atol=1e-9)
    W = kin.euler_rates_matrix(a)
    assert np.allclose(np.einsum('nij,nj->ni', W, w), ad, atol=1e-12)
    # nested lists of 3 samples take the broadcast path, not the single-vector one
    assert np.allclose(kin.euler_rates(a[:3].tolist(), w[:3].tolist()), ad[:3])
    # single vectors work too; level attitude: W = I
    assert np.allclose(kin.euler_rates([0, 0, 0], [0.1, 0.2, 0.3]), [0.1, 0.2, 0.3])
    assert np.allclose(kin.wrap_angle([3 * math.pi, -3 * math.pi + 0.1]), [math.pi, -math.pi + 0.1])


def test_euler_kinematics_agree_with_quaternion_kinematics():
    """Integrate a_dot = W(a) omega and q_dot = q (x) (0, omega)/2 for the same body rates: same attitude."""
    h, n = 1e-3, 2000
    a = np.array([0.2, -0.3, 0.5])
    q = kin.euler_to_quaternion(a)

    def omega(t):
        return np.array([0.5 * math.sin(2 * t), 0.4 * math.cos(t), 0.3])

    def qdot(t, q):
        p, qq, r = omega(t)
        w, x, y, z = q
        return 0.5 * np.array([-x * p - y * qq - z * r, w * p + y * r - z * qq,
                               w * qq + z * p - x * r, w * r + x * qq - y * p])

    def adot(t, a):
        return kin.euler_rates(a, omega(t))

    for k in range(n):
        t = k * h
        for f, name in ((qdot, 'q'), (adot, 'a')):
            x = q if name == 'q' else a
            k1 = f(t, x)
            k2 = f(t + h / 2, x + h / 2 * k1)
            k3 = f(t + h / 2, x + h / 2 * k2)
            k4 = f(t + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if name == 'q':
                q = x
            else:
                a = x
    assert np.allclose(kin.quaternion_to_euler(q), a, atol=1e-10)


# ---- vehicles and mixer ---------------------------------------------------------------------
@pytest.mark.parametrize('name', ['iris', 'crazyflie'])
def test_mixer_round_trip(name):
    v = load_vehicle(name)
    assert v.hover_thrust == pytest.approx(v.mass * 9.81)
    for _ in range(50):
        tau = RNG.uniform(-0.9, 0.9, 3) * v.torque_limit / 3
        w = v.mix(v.hover_thrust, tau)
        T, tau2 = v.unmix(w)
        assert T == pytest.approx(v.hover_thrust, rel=1e-12)
        assert np.allclose(tau2, tau, rtol=0, atol=1e-12 * v.hover_thrust)
    # the default torque limit is reachable exactly at one rotor bound, per axis
    for j in range(3):
        tau = np.zeros(3)
        tau[j] = v.torque_limit[j]
        w = v.mix(v.hover_thrust, tau)
        assert np.allclose(v.unmix(w)[1], tau, atol=1e-12)
        assert np.isclose(w.max(), v.w_max) or np.isclose(w.min(), v.w_min)
    # beyond the limits the rotor commands stay within [w_min, w_max]
    w = v.mix(v.hover_thrust, 10 * v.torque_limit)
    assert np.all(w <= v.w_max + 1e-9) and np.all(w >= v.w_min)


def test_iris_defaults_from_design():
    v = load_vehicle('iris')
    assert np.allclose(np.diag(v.inertia), [0.029125, 0.029125, 0.055225])
    assert v.k_moment / v.k_thrust == pytest.approx(0.06)
    # hover rotor speed sqrt(m g / (4 k)) and the hover torque limit from geometry
    assert np.allclose(v.mix(v.hover_thrust, np.zeros(3)), math.sqrt(1.5 * 9.81 / 4 / 5.84e-6))
    df = min(5.84e-6 * 1100 ** 2 - 1.5 * 9.81 / 4, 1.5 * 9.81 / 4)
    assert v.torque_limit[1] == pytest.approx(4 * 0.13 * df, rel=1e-9)


BASE = dict(mass=1.0, inertia=[0.01, 0.01, 0.02], k_thrust=1e-5, k_moment=1e-7, w_max=1000.0,
            tau_up=0.01, tau_down=0.02,
            rotors=[{'x': 0.1, 'y': 0.1, 'spin': 1}, {'x': -0.1, 'y': -0.1, 'spin': 1},
                    {'x': 0.1, 'y': -0.1, 'spin': -1}, {'x': -0.1, 'y': 0.1, 'spin': -1}])


@pytest.mark.parametrize('change,key,reason', [
    ({'mas': 1.0}, 'mas', 'unknown key'),
    ({'mass': -1.0}, 'mass', 'must be > 0'),
    ({'inertia': [0.01, 0.01]}, 'inertia', 'list of 3'),
    ({'inertia': [[0.01, 0.02, 0], [0, 0.01, 0], [0, 0, 0.02]]}, 'inertia', 'symmetric'),
    ({'rotors': []}, 'rotors', '4 rotors'),
    ({'k_thrust': 'big'}, 'k_thrust', 'must be a number'),
    ({'w_max': 10.0}, 'w_max', 'cannot lift'),
    ({'rotors': BASE['rotors'][:3] + [{'x': 0.1, 'y': 0.1, 'spin': 2}]}, 'rotors[3].spin', 'must be 1'),
])
def test_bad_vehicle_file_refused_with_file_key_reason(tmp_path, change, key, reason):
    import yaml
    data = dict(BASE, **change)
    if 'mas' in change:
        data = dict(BASE, mas=1.0)
    path = tmp_path / 'bad_vehicle.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as exc:
        load_vehicle(str(path))
    msg = str(exc.value)
    assert str(path) in msg and key in msg and reason in msg, msg
    assert exc.value.key == key


def test_good_vehicle_dict_and_unknown_name():
    v = vehicle_from_dict(BASE)
    assert v.torque_limit.shape == (3,) and np.all(v.torque_limit > 0)
    with pytest.raises(FileNotFoundError, match='iris'):
        load_vehicle('no_such_vehicle')
    v2 = vehicle_from_dict(dict(BASE, torque_limit=[0.1, 0.1, 0.05], w_min=100.0))
    assert np.array_equal(v2.torque_limit, [0.1, 0.1, 0.05])
    p = AttitudePlant(v2, 1e-3, {'actuator': 'ideal'})
    p.step([1.0, -1.0, 1.0])
    assert np.allclose(p.applied_torque, [0.1, -0.1, 0.05])
    # a minimum rotor speed lowers the torque margin at hover
    assert np.all(vehicle_from_dict(dict(BASE, w_min=300.0)).torque_limit < v.torque_limit)


# ---- rigid body ----------------------------------------------------------------------------
def test_torque_free_body_conserves_momentum_and_energy():
    """Torque-free asymmetric body: world angular momentum R J omega and energy are invariants.

    RK4 global error O(h^4): with |omega| ~ 2 rad/s, h = 1e-3 the drift over 10 s is ~1e-12;
    a broken cross-product term or kinematics gives O(1) drift."""
    v = vehicle_from_dict(dict(BASE, inertia=[[0.02, 0.001, 0.0], [0.001, 0.025, 0.0], [0.0, 0.0, 0.04]]))
    p = AttitudePlant(v, 1e-3, {'actuator': 'ideal'})
    p.reset([0.1, -0.2, 0.3], [0.3, -0.2, 2.0])
    J = p.inertia

    def invariants():
        h = J @ p.body_rates
        return kin.rotation_matrix(p.angles) @ h, 0.5 * p.body_rates @ h

    L0, E0 = invariants()
    for _ in range(10000):
        p.step([0, 0, 0])
    L1, E1 = invariants()
    assert np.linalg.norm(L1 - L0) / np.linalg.norm(L0) < 1e-9
    assert abs(E1 - E0) / E0 < 1e-10
    assert np.linalg.norm(p.body_rates - [0.3, -0.2, 2.0]) > 0.05   # it really precessed


@pytest.mark.parametrize('axis', [0, 1, 2])
def test_constant_torque_single_axis(axis):
    """From rest, tau on one axis: angle = tau t^2 / (2 J), rate = tau t / J (RK4 exact for quadratics)."""
    v = load_vehicle('iris')
    p = AttitudePlant(v, 1e-3, {'actuator': 'ideal'})
    tau = np.zeros(3)
    tau[axis] = 0.01
    for _ in range(1000):
        p.step(tau)
    J = v.inertia[axis, axis]
    assert p.t == pytest.approx(1.0, abs=1e-12)
    assert p.angles[axis] == pytest.approx(0.01 / (2 * J), rel=1e-10)
    assert p.body_rates[axis] == pytest.approx(0.01 / J, rel=1e-10)
    assert np.allclose(np.delete(p.angles, axis), 0, atol=1e-15)
    assert np.allclose(p.applied_torque, tau)


def test_torque_saturation_and_nonfinite_command_rejected():
    v = load_vehicle('iris')
    p = AttitudePlant(v, 1e-3, {'actuator': 'ideal'})
    p.step([10.0, -10.0, 0.1])
    assert np.allclose(p.applied_torque, [v.torque_limit[0], -v.torque_limit[1], 0.1])
    p.step([float('nan'), 0, 0])
    assert p.rejected_commands == 1
    assert np.allclose(p.applied_torque, [v.torque_limit[0], -v.torque_limit[1], 0.1])   # held
    assert np.all(np.isfinite(p.angles))


def test_motor_lag_time_constants():
    """A roll torque step: rotors speeding up follow exp(-t/tau_up), slowing down exp(-t/tau_down)."""
    v = load_vehicle('iris')
    dt = 1e-4
    p = AttitudePlant(v, dt, {'actuator': 'full'})
    w0 = p.rotor_speeds.copy()
    tau_cmd = np.array([0.5, 0.0, 0.0])
    wc = v.mix(v.hover_thrust, tau_cmd)
    up = wc > w0
    assert up.sum() == 2
    n = round(v.tau_up / dt)
    for _ in range(n):
        p.step(tau_cmd)
    frac = (p.rotor_speeds - w0) / (wc - w0)
    assert np.allclose(frac[up], 1 - math.exp(-1), atol=1e-9)
    assert np.allclose(frac[~up], 1 - math.exp(-v.tau_up / v.tau_down), atol=1e-9)
    for _ in range(round(20 * v.tau_down / dt)):
        p.step(tau_cmd)
    assert np.allclose(p.applied_torque, tau_cmd, atol=1e-6)
    m = p.measure()
    assert m.accel[2] == pytest.approx(-9.81, rel=1e-6)


def test_full_actuator_torque_is_first_order_lag_of_command():
    """Equal up/down time constants, small commands: the rotor torque is the first-order lag
    tau_a' = (tau_cmd - tau_a)/T of the command (exact ZOH recursion), up to the w^2 curvature.
    With the Iris' unequal constants the response is asymmetric (rotors spin up faster)."""
    from dataclasses import replace
    v = replace(load_vehicle('iris'), tau_up=0.02, tau_down=0.02)
    p = AttitudePlant(v, 1e-3, {'actuator': 'full'})
    lag = np.zeros(3)
    a = math.exp(-1e-3 / 0.02)
    worst = 0.0
    for k in range(1000):
        u = np.array([0.05, -0.04, 0.02]) * math.sin(2 * math.pi * 2 * k * 1e-3)
        p.step(u)
        lag = a * lag + (1 - a) * u
        worst = max(worst, np.abs(p.applied_torque - lag).max())
    assert worst < 2e-3 * 0.05
    q = AttitudePlant(load_vehicle('iris'), 1e-3, {'actuator': 'full'})
    for k in range(1000):
        q.step(np.array([0.05, -0.04, 0.02]) * math.sin(2 * math.pi * 2 * k * 1e-3))
    assert np.abs(q.applied_torque - p.applied_torque).max() > 10 * worst


def test_pulse_disturbance_delivers_exact_impulse_and_inertia_event():
    v = load_vehicle('iris')
    opts = {'actuator': 'ideal',
            'disturbances': [{'type': 'pulse', 'torque': [0.2, 0, 0], 't0': 0.5, 'duration': 0.1}],
            'events': [{'time': 1.0, 'inertia_scale': 2.0}]}
    p = AttitudePlant(v, 1e-3, opts)
    for _ in range(800):
        p.step([0, 0, 0])
    assert p.body_rates[0] == pytest.approx(0.2 * 0.1 / v.inertia[0, 0], rel=1e-12)
    # after t = 1 s the inertia is doubled: a pitch torque accelerates half as fast
    for _ in range(200):
        p.step([0, 0, 0])
    q0 = p.body_rates[1]
    for _ in range(100):
        p.step([0, 0.01, 0])
    assert np.allclose(p.inertia, 2 * v.inertia)
    assert p.body_rates[1] - q0 == pytest.approx(0.01 * 0.1 / (2 * v.inertia[1, 1]), rel=1e-3)


def test_sine_disturbance_and_inertia_scale():
    v = load_vehicle('iris')
    p = AttitudePlant(v, 1e-3, {'actuator': 'ideal', 'inertia_scale': [1.5, 1.0, 1.0],
                                'disturbances': [{'type': 'sine', 'amplitude': [0.01, 0, 0], 'omega': 2.0}]})
    assert p.inertia[0, 0] == pytest.approx(1.5 * v.inertia[0, 0])
    for _ in range(1000):
        p.step([0, 0, 0])
    # p(t) = A/(J w) (1 - cos(w t)) for a roll-only motion
    J = 1.5 * v.inertia[0, 0]
    assert p.body_rates[0] == pytest.approx(0.01 / (J * 2) * (1 - math.cos(2.0)), rel=1e-9)


# ---- dead zone ------------------------------------------------------------------------------
def test_dead_zone_model_eq3():
    dz = DeadZone(m_r=1.5, m_l=0.8, b_r=0.2, b_l=-0.1)
    v = np.array([-1.0, -0.1, -0.05, 0.0, 0.1, 0.2, 1.0])
    assert np.allclose(dz(v), [0.8 * (-0.9), 0.0, 0, 0, 0, 0.0, 1.5 * 0.8])
    with pytest.raises(ValueError, match='m_r'):
        DeadZone(m_r=0.0)
    with pytest.raises(ValueError, match='b_l'):
        DeadZone(b_l=0.1)


def test_smooth_inverse_composes_to_identity_outside_smoothing_region():
    dz = DeadZone(m_r=np.array([1.5, 1.0, 0.7]), m_l=np.array([0.8, 1.0, 1.2]),
                  b_r=np.array([0.2, 0.1, 0.05]), b_l=np.array([-0.1, -0.1, -0.3]))
    eps = 0.01
    u = np.concatenate([np.linspace(-2, -10 * eps, 400), np.linspace(10 * eps, 2, 400)])[:, None] * np.ones(3)
    err = np.abs(dz(dz.inverse(u, eps)) - u)
    bound = dz.inverse_error_bound(u, eps)
    assert np.all(err <= bound + 1e-15)
    assert err.max() < 1e-8          # e^{-20} scale at |u| = 10 eps
    # inside the smoothing region the inverse is smooth (no jump) but not exact
    near = np.linspace(-eps, eps, 101)[:, None] * np.ones(3)
    v = dz.inverse(near, eps)
    assert np.all(np.abs(np.diff(v, axis=0)) < 0.05)
    assert np.abs(dz(v) - near).max() > 1e-4
    # the functional form is the same map
    assert np.allclose(smooth_inverse(u, dz.m_r, dz.m_l, dz.b_r, dz.b_l, eps), dz.inverse(u, eps))


def test_plant_dead_zone_relative_to_torque_limit():
    v = load_vehicle('iris')
    p = AttitudePlant(v, 1e-3, {'actuator': 'ideal', 'dead_zone': {'b_r': 0.1, 'b_l': -0.1, 'relative': True}})
    lim = v.torque_limit
    p.step(0.05 * lim)
    assert np.allclose(p.applied_torque, 0)
    p.step(0.5 * lim)
    assert np.allclose(p.applied_torque, 0.4 * lim)
    p.step(-lim)
    assert np.allclose(p.applied_torque, -0.9 * lim)


# ---- delays and sensor noise ----------------------------------------------------------------
def test_input_and_measurement_delay_shift_by_exact_steps():
    v = load_vehicle('iris')
    N_in, N_m = 7, 4
    ref = AttitudePlant(v, 1e-3, {'actuator': 'ideal'})
    dl = AttitudePlant(v, 1e-3, {'actuator': 'ideal', 'input_delay': N_in * 1e-3, 'measurement_delay': N_m * 1e-3})
    cmds = [np.array([0.01 * math.sin(0.05 * k), 0.005 * math.cos(0.03 * k), 0.002]) for k in range(300)]
    applied_ref, applied_dl, true_ref, meas_dl = [], [], [], []
    for c in cmds:
        true_ref.append(ref.angles.copy())
        meas_dl.append(dl.measure().angles.copy())
        ref.step(c)
        dl.step(c)
        applied_ref.append(ref.applied_torque.copy())
        applied_dl.append(dl.applied_torque.copy())
    applied_ref, applied_dl = np.array(applied_ref), np.array(applied_dl)
    assert np.array_equal(applied_dl[N_in:], applied_ref[:-N_in])
    assert np.all(applied_dl[:N_in] == 0)
    # delayed plant's true angles = reference plant shifted by N_in; its measurement a further N_m
    true_dl_shifted = np.array(true_ref)[:-(N_in + N_m)]
    assert np.allclose(np.array(meas_dl)[N_in + N_m:], true_dl_shifted, atol=1e-15, rtol=0)
    with pytest.raises(ValueError, match='multiple of dt'):
        AttitudePlant(v, 1e-3, {'input_delay': 0.0015})


def test_gyro_noise_and_bias_seeded():
    v = load_vehicle('iris')
    opts = {'actuator': 'ideal', 'gyro_noise': 0.01, 'gyro_bias': [0.001, -0.002, 0.003], 'seed': 7}

    def record(o):
        p = AttitudePlant(v, 1e-3, o)
        out = []
        for _ in range(4000):
            out.append(p.measure().body_rates - p.body_rates)
            p.step([0, 0, 0])
        return np.array(out)

    a, b = record(opts), record(opts)
    assert np.array_equal(a, b)
    c = record(dict(opts, seed=8))
    assert not np.allclose(a, c)
    assert np.allclose(a.mean(0), [0.001, -0.002, 0.003], atol=4 * 0.01 / math.sqrt(4000))
    assert np.allclose(a.std(0), 0.01, rtol=0.05)


def test_bad_plant_option_named():
    v = load_vehicle('iris')
    with pytest.raises(ValueError, match=r'plant\.actuator: must be one of full, ideal'):
        AttitudePlant(v, 1e-3, {'actuator': 'magic'})
    with pytest.raises(ValueError, match=r'plant\.disturbances\[0\]\.t0: missing'):
        AttitudePlant(v, 1e-3, {'disturbances': [{'type': 'pulse', 'torque': [1, 0, 0], 'duration': 0.1}]})
    with pytest.raises(ValueError, match=r'plant\.gyro_nois: unknown key'):
        AttitudePlant(v, 1e-3, {'gyro_nois': 0.1})


# ---- reference model ------------------------------------------------------------------------
def test_reference_step_response_matches_analytic():
    """G_m = 2/(s^2+3s+2): y = A (1 - 2 e^-t + e^-2t), y_dot = A (2 e^-t - 2 e^-2t); ZOH is exact."""
    r = ReferenceModel(dt=1e-3)
    amp = np.array([1.0, -0.5, 0.6])
    for k in range(1, 5001):
        x = r.step(amp)
        if k % 500 == 0:
            t = k * 1e-3
            assert np.allclose(x[0:3], amp * (1 - 2 * math.exp(-t) + math.exp(-2 * t)), atol=1e-12)
            assert np.allclose(x[3:6], amp * (2 * math.exp(-t) - 2 * math.exp(-2 * t)), atol=1e-12)
    assert r.t == pytest.approx(5.0)
    assert np.allclose(r.derivative(amp)[0:3], r.x_m[3:6])
    r.reset()
    assert np.all(r.x_m == 0)


def test_reference_rejects_nan_and_bad_args():
    r = ReferenceModel()
    r.step([1, 1, 1])
    x = r.x_m.copy()
    r.step([np.nan, 0, 0])
    assert r.rejected_inputs == 1
    r2 = ReferenceModel()
    r2.step([1, 1, 1])
    r2.step([1, 1, 1])
    assert np.allclose(r.x_m, r2.x_m)   # the last finite input was held
    assert not np.allclose(x, r.x_m)
    with pytest.raises(ValueError, match='alpha'):
        ReferenceModel(alpha=1.5)
    with pytest.raises(ValueError, match='dt'):
        ReferenceModel(dt=0)


# ---- property tests ------------------------------------------------------------------------
from hypothesis import given, settings, strategies as st  # noqa: E402

angle = st.floats(-3.1, 3.1)
pitch = st.floats(-1.55, 1.55)
rate = st.floats(-20, 20)


@settings(max_examples=200, deadline=None)
@given(angle, pitch, angle, rate, rate, rate)
def test_property_kinematics_round_trips(phi, theta, psi, p, q, r):
    a = np.array([phi, theta, psi])
    assert np.allclose(kin.quaternion_to_euler(kin.euler_to_quaternion(a)), a, atol=1e-7)
    w = np.array([p, q, r])
    ad = kin.euler_rates(a, w)
    assert np.allclose(kin.body_rates_from_euler_rates(a, ad), w, atol=1e-7 * (1 + np.abs(ad).max()))
    # the single-vector fast path equals the broadcast path
    assert np.allclose(ad, kin.euler_rates(a[None, :], w[None, :])[0], rtol=1e-13, atol=1e-13)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.1, 3), st.floats(0.1, 3), st.floats(0, 0.5), st.floats(-0.5, 0), st.floats(0.6, 5))
def test_property_dead_zone_inverse(m_r, m_l, b_r, b_l, u_abs):
    dz = DeadZone(m_r, m_l, b_r, b_l)
    eps = 0.02
    for u in (u_abs, -u_abs):
        v = dz.inverse(u, eps)
        assert abs(dz(v) - u) <= dz.inverse_error_bound(u, eps) + 1e-12
