"""`fo-control sim --params-file`: a shipped parameter set reaches the controller; a mismatched one is refused."""
import pytest

from fo_control_ros.cli import main
from fo_control_ros.paths import share_path
from fo_control_ros.simulation.runner import RunResult


def _initial_error_gain(outdir, *extra):
    rc = main(['sim', '--scenario', 'steps', '--controller', 'asc', '--duration', '0.05', '--no-plots',
               '--no-progress', '--output', str(outdir), *extra])
    assert rc == 0
    return RunResult.load_npz(str(outdir / 'asc.npz')).diagnostics['K_Ie.roll'][0]


def test_params_file_sets_the_controller_parameters(tmp_path):
    # the shipped asc.yaml starts the error gains at k_i0_e = 50; a file of one's own sets 5
    assert _initial_error_gain(tmp_path / 'default') == pytest.approx(50.0, abs=1e-2)
    own = tmp_path / 'own.yaml'
    own.write_text('/**/controller:\n  ros__parameters:\n    algorithm: asc\n'
                   '    k_i0_e: [5.0, 5.0, 5.0]\n')
    with_file = _initial_error_gain(tmp_path / 'file', '--params-file', str(own))
    assert with_file == pytest.approx(5.0, abs=1e-2)
    overridden = _initial_error_gain(tmp_path / 'override', '--params-file', str(own),
                                     '--param', 'k_i0_e=[10, 10, 10]')
    assert overridden == pytest.approx(10.0, abs=1e-2)


def test_params_file_for_another_algorithm_is_refused(tmp_path, capsys):
    rc = main(['sim', '--scenario', 'steps', '--controller', 'dsac', '--duration', '0.05', '--no-plots',
               '--output', str(tmp_path), '--params-file', share_path('config', 'asc_actuators.yaml')])
    assert rc == 1
    assert "algorithm = 'asc'" in capsys.readouterr().err
