"""`fo-control paper list` / `fo-control paper NAME [--output DIR] [--json]`."""
import json
import os

from fo_control_ros import papers


def register(sub):
    p = sub.add_parser('paper', help="reproduce a source paper's numerical example",
                       description="Run a source paper's example; print its stated bounds next to "
                                   'the measured values and write figures in the paper\'s layout.')
    p.add_argument('name', help="an example name, or 'list'")
    p.add_argument('--output', default=None,
                   help='folder for the figures (default paper_output/NAME)')
    p.add_argument('--json', action='store_true',
                   help='print the claims, unstated parameters and alternative runs as JSON '
                        'on the last line')
    p.set_defaults(func=run)


def run(args) -> int:
    if args.name == 'list':
        for name, mod in papers.available().items():
            print(f'{name:10s} {mod.TITLE}')
        return 0
    mod = papers.load(args.name)
    out = args.output or os.path.join('paper_output', args.name)
    os.makedirs(out, exist_ok=True)
    result = mod.run(output_dir=out)
    print(f'{result.name}: {result.title}')
    for c in result.claims:
        print(f"  {'met ' if c.met else 'MISS'}  {c.what}: paper {c.bound}, measured "
              f"{c.measured:.6g}")
    if result.unstated:
        print('  not given in the paper (value used, why):')
        for k, v in result.unstated.items():
            print(f"    {k} = {v['value']}: {v['why']}")
    if result.alternatives:
        print('  other choices or readings (not the claims):')
        for a in result.alternatives:
            print(f"    {'met ' if a.met else 'MISS'}  {a.what} [{a.choice}]: measured "
                  f"{a.measured:.6g}")
    for f in result.figures:
        print(f'  figure: {f}')
    if args.json:
        print(json.dumps(result.as_dict()))
    return 0 if result.met else 1
