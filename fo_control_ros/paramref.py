"""`fo-control params`: a controller's effective parameter values, and the parameter reference.

    fo-control params pid                      effective values of config/pid.yaml on the Iris
    fo-control params asc --file F --vehicle crazyflie
    fo-control params --reference [--write docs/params.md]

Effective values are the ParamSpec defaults with the file's values on top, and, with
`scaling: vehicle`, the physical values derived for the vehicle (Controller.physical()). The unit
of a value is read from its ParamSpec description (the parenthesised unit, e.g. '(N m)'); the
reference in docs/params.md is generated from the ParamSpecs by `--reference --write`, and a test
checks that it is up to date.
"""
import re

# the words a unit is made of: '(N m)', '(s)', '(rad/s)', '(1/(rad s))', '(N m; default ...)'
_GROUP = re.compile(r'\(((?:[^()]|\([^()]*\))*)\)')
_UNIT = re.compile(r'^(?:1/)?\(?(?:N m|kg m\^2|rad|s|Hz|m|N)(?:[ /^*](?:\(?(?:N m|rad|s|Hz|m|N|'
                   r'2)\)?))*\)?$')
SCALING = {'J': 'x axis inertia ratio', '1/J': '/ axis inertia ratio',
           'L': 'x torque-limit ratio', 'tau': 'x motor-lag ratio'}


def unit_of(spec) -> str:
    """The unit named in a ParamSpec's description, '' if it names none."""
    for group in _GROUP.findall(spec.description):
        head = re.split(r'[;,]| per ', group)[0].strip()
        if _UNIT.match(head):
            return head
    return ''


def _fmt(v) -> str:
    if isinstance(v, list):
        return '[' + ', '.join(_fmt(x) for x in v) + ']'
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v).lower() if isinstance(v, bool) else str(v)


def effective(controller, path=None, vehicle=None):
    """[(name, file value, physical value, unit, changed from the default)] of a controller."""
    from fo_control_ros.control import controller_class, load_params, make_controller
    from fo_control_ros.control.base import validate_value
    controller_class(controller)
    params = load_params(controller, path) if path else None
    ctrl = (make_controller(controller, params, defaults='code', vehicle=vehicle) if path
            else make_controller(controller, vehicle=vehicle))
    given, phys = ctrl.params(), ctrl.physical()
    rows = [('stages', given['stages'], given['stages'], '', bool(given['stages']))]
    for s in ctrl.PARAMS:
        default = validate_value(controller, s, s.default)
        rows.append((s.name, given[s.name], phys.get(s.name, given[s.name]), unit_of(s),
                     given[s.name] != default))
    return rows


def effective_text(controller, path=None, vehicle=None) -> str:
    rows = effective(controller, path, vehicle)
    w = max(len(r[0]) for r in rows)
    out = [f'# {controller}: {path or "config/" + controller + ".yaml"} on '
           f'{vehicle or "iris"}; * = differs from the default; physical = after vehicle scaling']
    for name, given, phys, unit, changed in rows:
        line = f'{"*" if changed else " "} {name:{w}s}  {_fmt(phys)}'
        if unit:
            line += f'  {unit}'
        if phys != given:
            line += f'   (file: {_fmt(given)})'
        out.append(line)
    return '\n'.join(out)


def reference_markdown() -> str:
    """docs/params.md: every controller's ParamSpecs (name, default, unit, vehicle scaling, runtime
    or construction-time, range, description)."""
    from fo_control_ros.control import CONTROLLERS
    from fo_control_ros.control.stages import STAGES
    from fo_control_ros.validation import range_text
    out = ['# Controller parameters', '',
           'Generated from the ParamSpecs by '
           '`fo-control params --reference --write docs/params.md` (a test checks it is up to '
           'date). Shipped files in `config/` hold only the values '
           'that differ from these defaults; `fo-control params CONTROLLER [--file F]` prints the '
           'effective values. With `scaling: vehicle` a value marked J, 1/J, L or tau is '
           'normalised to the Iris and scaled for the vehicle flown; "construction" parameters '
           'cannot change at run time. A controller lists its stages in `stages` (any of '
           + ', '.join(f'`{n}`' for n in STAGES) + '); each stage adds its parameters.', '']
    groups = [(f'controller {name}', cls.PARAMS) for name, cls in CONTROLLERS.items()]
    groups += [(f'stage {name}', st.PARAMS) for name, st in STAGES.items()]
    for title, params in groups:
        out += [f'## {title}', '']
        if not params:
            out += ['No parameters of its own.', '']
            continue
        out += ['| parameter | default | unit | scaling | set | range | meaning |',
                '|---|---|---|---|---|---|---|']
        for s in params:
            desc = s.description.replace('|', '/').replace('\n', ' ')
            out.append(f'| `{s.name}` | `{_fmt(s.default)}` | {unit_of(s)} | {s.unit or ""} | '
                       f'{"runtime" if s.runtime else "construction"} | '
                       f'{range_text(s).replace("|", "/")} | {desc} |')
        out.append('')
    return '\n'.join(out)


def register(sub):
    p = sub.add_parser('params', help="a controller's effective parameter values with units, or "
                                      'the parameter reference (docs/params.md)')
    p.add_argument('controller', nargs='?', help='asc | dsac | fodsac | sac | pid')
    p.add_argument('--file', default=None,
                   help='a parameter file of it (default config/NAME.yaml)')
    p.add_argument('--vehicle', default=None, help='vehicle name or file (default iris)')
    p.add_argument('--reference', action='store_true',
                   help='print the parameter reference of every controller (Markdown)')
    p.add_argument('--write', default=None, help='with --reference: write it to this file')
    p.set_defaults(func=_run)


def _run(args):
    if args.reference:
        text = reference_markdown()
        if args.write:
            with open(args.write, 'w') as f:
                f.write(text)
            print(f'wrote {args.write}')
        else:
            print(text)
        return 0
    if not args.controller:
        raise ValueError('params: give a CONTROLLER (asc, dsac, fodsac, sac, pid) or --reference')
    print(effective_text(args.controller, args.file, args.vehicle))
    return 0
