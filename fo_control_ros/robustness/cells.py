"""One cell of the robustness table: evaluate_cell(spec) -> record, a one-cell campaign of the
engine (campaign.cell.run_cell, the row turned into the table's record by table.record).

A spec is a plain dict (picklable, JSON-able):

    controller   asc | dsac | fodsac | sac | pid (parameters from config/<controller>.yaml)
    params_file  another parameter file of that controller, optional: a name of config/ (e.g.
                 'asc_actuators') or a path; variant 'asc@asc_actuators' (variants.parse_variant)
    options      list of overlay names of variants.OVERLAYS (e.g. ['dob']); variant = '+'.join
    params       extra parameter overrides (normalised values), optional
    model        'ideal' | 'full' actuator model
    maneuver     'thesis' | 'hard' (simulation.perturbations.MANEUVERS)
    perturbation name (simulation.perturbations.PERTURBATIONS, or 'a&b' for a combination)
    duration     s; t_from (s, metrics window start)
    dt           s (default 1e-3)
    peak_u       [3] peak |u| of the nominal run (the dead-zone perturbations; without it the
                 cell flies its nominal run first)
    core         'auto' (default) | 'compiled' | 'python': the closed-loop core that flies it
                 (simulation.runner.run; the same trajectory either way)

The record: controller, variant, model, maneuver, perturbation, combined, duration, the metrics
row of result.reduce_run (rms [3], max_abs_e, saturated, diverged, hf_fraction, offset,
gain_travel, gain_slope, estimate_slope, peak_u [3]; non-finite values as 1e9), ratio and
pid_ratio (None here; the table fills them), physical (a few of the controller's physical
values), wall (s), core (the closed-loop core that flew it: 'compiled' or 'python').
"""
from fo_control_ros.campaign.variants import (  # noqa: F401  (the table's names)
    DELAY, OFFSET, OVERLAYS, VARIANT_OPTIONS, build_controller, option_params, params_file_path,
    parse_variant, variant_name)
from fo_control_ros.simulation.metrics import (  # noqa: F401
    DIVERGED_ERROR, ESTIMATES, gain_slope, reduce_run)
from fo_control_ros.simulation.perturbations import (  # noqa: F401
    ENVELOPE_CORNER, NEEDS_PEAK, PERTURBATIONS, SINGLE, cell_scenario)


def build_scenario(spec):
    """The Scenario of a cell spec (see the module docstring)."""
    return cell_scenario(spec['maneuver'], spec['perturbation'], spec['duration'],
                         spec.get('dt', 1e-3), spec['model'], spec.get('t_from'),
                         spec.get('peak_u'))


def campaign_cell(spec: dict) -> dict:
    """The campaign cell (campaign.spec) of a table cell spec."""
    from fo_control_ros.campaign.spec import campaign_from_dict
    from fo_control_ros.robustness.table import BASELINE, campaign_dict
    pert = spec['perturbation']
    duration = float(spec['duration'])
    t_from = spec.get('t_from')
    plan = {'variants': [spec], 'models': (spec['model'],), 'maneuvers': (spec['maneuver'],),
            'perturbations': () if pert == 'nominal' else (pert,), 'duration': duration,
            't_from': min(5.0, duration / 2) if t_from is None else t_from,
            'dt': spec.get('dt', 1e-3), 'combined': False, 'core': spec.get('core', 'auto')}
    data = campaign_dict(plan)
    if variant_name(spec) != BASELINE:           # the table's baseline is not this cell's
        data['controllers'].pop(BASELINE)
    cells = [c for c in campaign_from_dict(data, name='robustness').cells
             if c['perturbation'] == pert]
    cell = cells[0]
    if spec.get('peak_u') is not None:
        cell['peak_u'] = [float(x) for x in spec['peak_u']]
    return cell


def evaluate_cell(spec: dict) -> dict:
    """Fly one cell and return its record (module docstring). Pure: no files, no globals."""
    from fo_control_ros.campaign.cell import run_cell
    from fo_control_ros.robustness.table import record
    cell = campaign_cell(spec)
    return record(run_cell(cell), cell)
