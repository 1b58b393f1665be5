"""Test session set-up: DDS on loopback only, a ROS domain of this session's own.

The domain: FO_TEST_DOMAIN_ID if set, else an exported ROS_DOMAIN_ID (the user chose it), else a
free id 1..100 claimed with a lock file, so parallel sessions on one machine never share one.
"""
import fcntl
import os
import random
import tempfile

import pytest


def _claim_domain_id() -> str:
    """A ROS_DOMAIN_ID no other live test session on this machine holds (flock'ed lock files)."""
    ids = list(range(1, 101))  # valid on Linux with Fast DDS's default port mapping
    random.Random(os.getpid()).shuffle(ids)
    for domain in ids:
        path = os.path.join(tempfile.gettempdir(), f'fo_control_ros-domain-{domain}.lock')
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _HELD.append(fd)  # held until this process exits; the kernel releases it even after SIGKILL
        return str(domain)
    raise RuntimeError('all ROS domain ids 1..100 are held by other test sessions')


_HELD: list = []
# Set before anything imports rclpy; subprocesses started by tests inherit it.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def session_domain_id(environ) -> str:
    """The ROS_DOMAIN_ID of this test session (see the module docstring)."""
    return (environ.get('FO_TEST_DOMAIN_ID') or environ.get('ROS_DOMAIN_ID') or '').strip() \
        or _claim_domain_id()


os.environ['ROS_DOMAIN_ID'] = session_domain_id(os.environ)
os.environ.setdefault('MAVLINK20', '1')
os.environ.setdefault('MPLBACKEND', 'Agg')
# Small matrices only: BLAS worker threads just fight the nodes for the 2 cores (ms-long stalls).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')


@pytest.fixture
def ros_context():
    """An rclpy context of the test's own, shut down afterwards (rclpy imported only when used)."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


# ---------------------------------------------------------------- test tiers
# Markers (registered in setup.cfg, --strict-markers) are given here, by file and by test name,
# not in the test files. `make test` runs `-m 'not slow'`: the fast tier, a few minutes on a busy
# 2-core machine, with real DDS and real UDP tests in it; `make test-all` runs everything.
# Slow means long on a busy machine (closed-loop cells of tens of simulated seconds, node suites,
# flights); a slow property keeps a short copy in the fast tier where that keeps its coverage.

# file -> markers of every test in it
FILE_MARKS = {
    # real DDS: node processes, the suite, rclpy in the test process
    'test_bag_recorder.py': ('ros', 'slow'),
    # both closed-loop cores on every shipped file, scenario and perturbation (and the first
    # compilation of the compiled one, about a minute of CPU once per installation)
    'test_compiled.py': ('slow',),
    'test_config_errors.py': ('ros', 'slow'),
    'test_hostile_inputs.py': ('ros', 'slow'),
    'test_nodes_common.py': ('ros', 'slow'),
    'test_nodes_failsafe_log.py': ('ros', 'slow'),
    'test_nodes_lockstep.py': ('ros', 'slow'),
    'test_nodes_wall.py': ('ros', 'slow'),
    'test_replay.py': ('ros', 'slow'),
    'test_restart.py': ('ros', 'slow'),
    'test_ros_install.py': ('ros',),
    'test_nodes_controller_stages.py': ('ros', 'slow'),
    'test_nodes_fleet.py': ('ros', 'slow'),
    'test_nodes_fast_path.py': ('ros',),
    'test_suite.py': ('ros', 'slow'),
    # real UDP MAVLink
    'test_mavlink.py': ('mavlink', 'slow'),
    'test_mavlink_ardupilot.py': ('mavlink', 'ros', 'slow'),
    'test_mavlink_gcs.py': ('mavlink', 'slow'),
    'test_mavlink_node.py': ('mavlink', 'ros', 'slow'),
    'test_mavlink_up.py': ('mavlink', 'ros', 'slow'),
    'test_signing_poison.py': ('mavlink', 'slow'),
    'test_sitl.py': ('mavlink', 'slow'),
    'test_px4_protocol.py': ('mavlink',),
    'test_px4_safety.py': ('mavlink', 'slow'),
    'test_px4_mavsdk.py': ('mavlink', 'slow'),
    'test_px4_sitl.py': ('mavlink', 'slow'),
    # Dask clusters, campaigns
    'test_campaign_engine.py': ('dask', 'slow'),
    'test_campaign_report.py': ('slow',),
    # closed-loop cells of 6-240 simulated seconds, the papers' examples (10-40 s each)
    'test_control_closed_loop.py': ('slow',),
    'test_control_asc_actuators.py': ('slow',),
    'test_robustness_claims.py': ('slow',),
    'test_robustness_delay.py': ('slow',),
    'test_robustness_drift.py': ('slow',),
    'test_robustness_offset.py': ('slow',),
    'test_papers_000.py': ('slow',),
    'test_papers_001.py': ('slow',),
    'test_papers_002.py': ('slow',),
    'test_papers_003.py': ('slow',),
    'test_bag_analyze.py': ('slow',),
}
# 'file::test' (every parametrisation) or 'file::test[id]' (one) -> markers added to it
TEST_MARKS = {
    'test_topics.py::test_namespace_moves_every_topic_of_a_node': ('ros', 'slow'),
    'test_results.py::test_lockstep_controller_node_applies_the_scenario_dead_zone_inverse':
        ('ros', 'slow'),
    'test_results.py::test_flight_result_is_a_run_result_and_there_is_one_rms': ('slow',),
    'test_cdr.py::test_diagnostic_array_as_rclpy_reads_it': ('ros',),
    'test_cdr.py::test_bad_bytes_named': ('ros',),
    'test_control_asc_actuators.py::test_asc_actuator_set_flies_the_sitl_vehicle_over_mavlink':
        ('mavlink',),
    'test_campaign_tune.py::test_tune_pid_and_asc_same_budget_resumed_after_interrupt':
        ('dask', 'slow'),
    'test_campaign_report.py::test_report_opens_in_headless_chromium': ('browser',),
    'test_campaign_report.py::test_console_probe_sees_errors': ('browser',),
    'test_packaging.py::test_regular_install_ships_share_data_and_ament_index': ('slow',),
    'test_campaign_spec.py::test_campaign_package_imports_without_rclpy': ('slow',),
    'test_campaign_spec.py::test_shipped_campaigns_load': ('slow',),
    'test_campaign_spec.py::test_the_core_is_in_the_cell_not_in_its_id': ('slow',),
    'test_campaign_spec.py::test_cell_is_the_runner_run_and_scales_apply': ('slow',),
    'test_bag_format.py::test_bag_info_cli_and_bad_input': ('slow',),
    'test_bag_format.py::test_bag_info_exits_non_zero_on_a_damaged_bag_and_prints_exact_start':
        ('slow',),
    'test_simulation.py::test_pd_tracks_thesis_case_and_dead_zone_hurts_then_inverse_helps':
        ('slow',),
    'test_simulation_cli.py::test_cli_sim_writes_table_npz_and_pngs': ('slow',),
    'test_simulation_cli.py::test_cli_compare_one_table_one_figure_set': ('slow',),
    'test_simulation_cli.py::test_plot_runs_single_and_overlaid': ('slow',),
    'test_simulation_cli.py::test_cli_sim_bag_read_back_by_rosbags': ('slow',),
    'test_simulation_cli.py::test_offline_bag_analysed_like_a_ros_bag': ('slow',),
    'test_control_asc_pfc_reference.py'
    '::test_without_it_the_error_is_the_pfc_output_and_with_it_much_smaller':
        ('slow',),
    'test_control_asc_bounds.py::test_bound_leaves_nominal_tracking_alone': ('slow',),
    'test_robust_deadzone_inverse.py'
    '::test_adaptation_in_the_loop_learns_the_dead_zones_and_cancels_them_per_channel':
        ('slow',),
    'test_robust_deadzone_inverse.py'
    '::test_filtered_update_follows_a_slow_correlation_and_ignores_a_fast_one':
        ('slow',),
    'test_robust_fuzzy_observer.py'
    '::test_observer_converges_on_a_known_plant_with_an_unknown_nonlinearity':
        ('slow',),
    'test_robust_fuzzy_observer.py'
    '::test_gradient_law_learns_a_function_and_projection_bounds_theta':
        ('slow',),
    'test_robustness_dither.py::test_the_dither_stops_the_hunting_in_the_thesis_dead_zone_cell':
        ('slow',),
    'test_robustness_gyro_bias.py::test_estimate_removes_most_of_the_bias_offset': ('slow',),
    'test_robustness.py::test_one_normalised_asc_file_flies_the_crazyflie_within_2x_of_the_iris':
        ('slow',),
    'test_robustness.py::test_pfc_design_takes_the_loop_delay_into_account': ('slow',),
    'test_robustness.py::test_leakage_pulls_the_gains_back_to_their_initial_values': ('slow',),
    'test_robustness.py::test_disturbance_observer_estimates_a_constant_torque': ('slow',),
    'test_robustness.py::test_adaptive_deadzone_inverse_learns_the_break_points': ('slow',),
    'test_robustness.py::test_prescribed_performance_keeps_more_of_the_error_inside_the_envelope':
        ('slow',),
    'test_robustness.py::test_robustness_quick_command_writes_the_table': ('slow',),
    'test_robustness.py::test_robustness_command_runs_a_subset_and_refuses_unknown_names':
        ('slow',),
    'test_robustness.py::test_the_table_flies_the_delay_and_lag_corner_on_the_full_model':
        ('slow',),
    'test_robustness.py::test_a_variant_can_name_another_parameter_file_of_its_controller':
        ('slow',),
    'test_robustness.py::test_gain_slope_reads_the_drift_of_the_window_means': ('slow',),
    'test_robustness.py::test_the_command_and_the_campaign_file_are_one_engine': ('slow',),
    # fractional engine: the long parametrisations; one of each stays in the fast tier (FAST)
    'test_fractional_fde.py::test_relaxation_fde_solver': ('slow',),
    'test_fractional_fde.py::test_relaxation_fde_solver_abm_nonlinear_interface': ('slow',),
    'test_fractional_fde.py::test_relaxation_streaming_caputo_l1_implicit': ('slow',),
    'test_fractional_fde.py::test_relaxation_streaming_operator': ('slow',),
    'test_fractional_fde.py::test_nonlinear_fractional_self_convergence_and_memories_agree':
        ('slow',),
    'test_fractional_fde.py::test_nonlinear_newton_path': ('slow',),
    'test_fractional_fde.py::test_linear_system_with_input_matches_scalar_solutions': ('slow',),
    'test_fractional_fde.py::test_array_input_reset_and_state': ('slow',),
    'test_fractional_operators.py::test_caputo_of_power_identity': ('slow',),
    'test_fractional_operators.py::test_rl_integral_of_power_identity': ('slow',),
    'test_fractional_operators.py::test_soe_matches_exact_over_1e5_steps': ('slow',),
    'test_fractional_operators.py::test_variable_order_definitions_on_linear_and_constant_inputs':
        ('slow',),
    'test_fractional_operators.py::test_variable_order_constant_equals_constant_order': ('slow',),
    'test_fractional_operators.py::test_soe_kernel_fit_meets_eps_and_grows_slowly': ('slow',),
    'test_fractional_args.py::test_step_rejects_non_finite_and_wrong_shape[GLDerivative]':
        ('slow',),
    'test_models_fractional.py::test_fractional_reference_step_matches_mittag_leffler[0.5-exact]':
        ('slow',),
}
# tests of a slow file or test kept in the fast tier: the real-DDS and real-UDP representatives,
# the cheap checks of slow files, and one parametrisation of each long fractional property
FAST = {
    'test_mavlink.py::test_keep_rate_answers_every_attitude_sample_when_outputs_come_unevenly',
    'test_mavlink.py::test_bridge_config_rejects_bad_values_with_reasons',
    'test_nodes_common.py::test_core_and_nodes_share_one_validator',
    'test_nodes_common.py::test_input_guard_rejects_and_counts',
    'test_nodes_common.py::test_message_conversions_round_trip',
    'test_suite.py::test_session_domain_id_honours_an_exported_ros_domain_id',
    'test_suite.py::test_launch_file_builds_its_nodes_with_the_shared_builder',
    'test_nodes_lockstep.py::test_lockstep_short_run_equals_offline_runner',
    'test_control_closed_loop.py::test_every_shipped_controller_tracks_a_short_thesis_run',
    'test_control_asc_actuators.py::test_shipped_full_actuator_scenarios_are_covered',
    'test_robustness_delay.py::test_delay_option_is_refused_for_the_pid',
    'test_robustness_delay.py::test_settle_option_is_for_asc_only',
    'test_robustness_offset.py::test_offset_option_is_refused_where_the_law_has_no_such_entry',
    'test_robustness_offset.py'
    '::test_constant_entry_integrates_the_output_error_by_the_trapezoid_rule',
    'test_papers_000.py::test_bad_parameters_refused',
    'test_papers_001.py::test_bad_parameters_refused',
    'test_papers_002.py::test_bad_parameters_are_refused_with_their_name',
    'test_papers_003.py::test_bad_design_parameter_is_refused_with_its_name',
    'test_fractional_fde.py::test_relaxation_fde_solver[0.5-soe]',
    'test_fractional_fde.py::test_relaxation_streaming_caputo_l1_implicit[0.3]',
    'test_fractional_fde.py::test_relaxation_streaming_operator[0.5]',
    'test_fractional_operators.py::test_caputo_of_power_identity[0.5]',
    'test_fractional_operators.py::test_rl_integral_of_power_identity[0.5]',
    'test_compiled.py::test_uncovered_configuration_falls_back_with_its_reason',
    'test_compiled.py::test_core_option_is_checked',
}


def _key(item):
    return f'{item.path.name}::{getattr(item, "originalname", None) or item.name}'


def _in(key, item, table):
    """Whether the table names the test (all its parametrisations) or this parametrisation."""
    return key in table or f'{item.path.name}::{item.name}' in table


def pytest_collection_modifyitems(config, items):
    seen_files = {item.path.name for item in items}
    seen = {_key(item) for item in items} | {f'{item.path.name}::{item.name}' for item in items}
    stale = sorted(k for k in set(TEST_MARKS) | FAST
                   if k.split('::')[0] in seen_files and k not in seen)
    whole_files = not any('::' in a for a in config.args) and not config.getoption('keyword')
    if stale and whole_files:
        raise pytest.UsageError(f'test/conftest.py names tests that do not exist: {stale}')
    for item in items:
        key = _key(item)
        marks = set(FILE_MARKS.get(item.path.name, ()))
        for k in (key, f'{item.path.name}::{item.name}'):
            marks |= set(TEST_MARKS.get(k, ()))
        if _in(key, item, FAST):
            marks.discard('slow')
        for name in sorted(marks):
            item.add_marker(getattr(pytest.mark, name))
