"""`fo-control fractional`: relaxation C D^alpha x = -lambda x solved numerically vs
Mittag-Leffler."""
import time

import numpy as np


def _parse_alphas(text):
    try:
        out = [float(a) for a in text.split(',') if a.strip()]
    except ValueError:
        raise ValueError(
            f'--alphas must be comma-separated numbers in (0, 1], got {text!r}') from None
    if not out:
        raise ValueError('--alphas must list at least one order in (0, 1]')
    return out


def run_relaxation(args):
    from fo_control_ros.fractional import mittag_leffler, solve_fde
    alphas = _parse_alphas(args.alphas)
    for name, v, lo in (('--h', args.h, 0.0), ('--t-end', args.t_end, 0.0),
                        ('--lam', args.lam, 0.0)):
        if not (np.isfinite(v) and v > lo):
            raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
    print(f'Relaxation  C D^alpha x = -{args.lam:g} x,  x(0) = 1,  h = {args.h:g},  t in [0, '
          f'{args.t_end:g}]')
    print(f'numerical: FDE solver (product-integration trapezoid, {args.memory} memory) '
          f'vs analytic x(t) = E_alpha(-{args.lam:g} t^alpha)')
    print(f'{"alpha":>6} {"x(t_end) num":>14} {"x(t_end) exact":>15} {"max |error|":>12} '
          f'{"N_exp":>6} {"time":>7}')
    worst = 0.0
    for a in alphas:
        t0 = time.perf_counter()
        t, x = solve_fde(([[-args.lam]], None), a, args.h, [1.0], args.t_end, memory=args.memory)
        dt = time.perf_counter() - t0
        ref = mittag_leffler(-args.lam * t ** a, a)
        err = float(np.max(np.abs(x[:, 0] - ref)))
        worst = max(worst, err)
        n_exp = '-' if args.memory == 'exact' else str(_n_exp(a, args))
        print(f'{a:>6g} {x[-1, 0]:>14.8f} {ref[-1]:>15.8f} {err:>12.2e} {n_exp:>6} {dt:>6.2f}s')
    print(f'worst max error {worst:.2e}')
    return 0


def _n_exp(a, args):
    from fo_control_ros.fractional import RLIntegral
    return RLIntegral(a, args.h, method='soe').n_exp


def register(sub):
    """Add this subpackage's subcommands to the fo-control parser."""
    p = sub.add_parser('fractional',
                       help='fractional-order relaxation example vs the Mittag-Leffler solution',
                       description='Solve C D^alpha x = -lambda x, x(0) = 1 with the streaming '
                                   'FDE solver '
                                   'and print the error against x0 E_alpha(-lambda t^alpha).')
    p.add_argument('--alphas', default='0.3,0.5,0.7,0.9,1.0',
                   help='comma-separated orders in (0, 1]')
    p.add_argument('--h', type=float, default=1e-3, help='step size (s), default 1e-3')
    p.add_argument('--t-end', type=float, default=10.0, help='end time (s), default 10')
    p.add_argument('--lam', type=float, default=1.0, help='lambda > 0, default 1')
    p.add_argument('--memory', choices=('soe', 'exact'), default='soe',
                   help='history: soe (default) or exact')
    p.set_defaults(func=run_relaxation)
