"""One cell of the robustness table as a pure function: evaluate_cell(spec) -> record.

A spec is a plain dict (picklable, JSON-able) so any executor can map it (campaign.executor):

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
    peak_u       [3] peak |u| of the nominal run (needed by the dead-zone perturbations)

The record: controller, variant, model, maneuver, perturbation, combined, duration, the metrics
row of simulation.metrics.reduce_run (rms [3], max_abs_e, saturated, diverged, hf_fraction,
offset, gain_travel, gain_slope, estimate_slope, peak_u [3]; non-finite values as 1e9), ratio and
pid_ratio (None here; the table fills them), physical (a few of the controller's physical
values), wall (s).
"""
import math
import time

from fo_control_ros.campaign.variants import (  # noqa: F401  (the table's names)
    DELAY, OFFSET, OVERLAYS, VARIANT_OPTIONS, build_controller, option_params, params_file_path,
    parse_variant, variant_name)
from fo_control_ros.simulation.metrics import (  # noqa: F401
    DIVERGED_ERROR, ESTIMATES, gain_slope, reduce_run)
from fo_control_ros.simulation.perturbations import (  # noqa: F401
    ENVELOPE_CORNER, NEEDS_PEAK, PERTURBATIONS, SINGLE, cell_scenario)

# columns reported as 1e9 when not finite (JSON has no inf)
_FINITE = ('max_abs_e', 'gain_slope', 'estimate_slope', 'offset', 'gain_travel', 'hf_fraction')


def build_scenario(spec):
    """The Scenario of a cell spec (see the module docstring)."""
    return cell_scenario(spec['maneuver'], spec['perturbation'], spec['duration'],
                         spec.get('dt', 1e-3), spec['model'], spec.get('t_from'),
                         spec.get('peak_u'))


def evaluate_cell(spec: dict) -> dict:
    """Fly one cell and return its record (module docstring). Pure: no files, no globals."""
    from fo_control_ros.simulation.runner import run
    t0 = time.perf_counter()
    sc = build_scenario(spec)
    ctrl = build_controller(spec, sc)
    rec = {'controller': spec['controller'], 'variant': variant_name(spec), 'model': spec['model'],
           'maneuver': spec['maneuver'], 'perturbation': spec['perturbation'],
           'combined': '&' in spec['perturbation'], 'duration': sc.duration}
    row = reduce_run(run(sc, ctrl), sc.t_from)
    row.pop('rms_max')
    row.pop('finite')
    rec.update(row, ratio=None, pid_ratio=None,
               physical={k: v for k, v in ctrl.physical().items()
                         if k in ('torque_limit', 'gamma_i_e', 'k_i0_e', 'pfc_D', 'rate_p')},
               wall=time.perf_counter() - t0)
    rec['rms'] = [x if math.isfinite(x) else 1e9 for x in rec['rms']]
    for k in _FINITE:
        if not math.isfinite(rec[k]):
            rec[k] = 1e9
    return rec
