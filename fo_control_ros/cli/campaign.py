"""`fo-control campaign`, `fo-control tune` and `fo-control report`.

    fo-control campaign FILE --output DIR [--scheduler tcp://HOST:8786] [--workers N]
                        [--retry-errors] [--batch N]
    fo-control tune FILE --output DIR [--scheduler ...] [--workers N] [--storage URL]
    fo-control report DIR [--worst N]
"""


def _progress(args) -> bool:
    return not args.no_progress


def cmd_campaign(args) -> int:
    from fo_control_ros.campaign.engine import run_campaign
    from fo_control_ros.campaign.spec import load_campaign
    campaign = load_campaign(args.file)
    counts = run_campaign(campaign, args.output, scheduler=args.scheduler, workers=args.workers,
                          progress=_progress(args), retry_errors=args.retry_errors,
                          batch=args.batch)
    return 1 if counts['engine_errors'] else 0


def cmd_tune(args) -> int:
    from fo_control_ros.campaign.tune import load_tuning, run_tuning
    spec = load_tuning(args.file)
    out = run_tuning(spec, args.output, scheduler=args.scheduler, workers=args.workers,
                     storage=args.storage,
                     progress=_progress(args))
    return 0 if all(v.get('best_file') for v in out.values()) else 1


def cmd_report(args) -> int:
    from fo_control_ros.campaign.report import write_report
    paths = write_report(args.dir, worst=args.worst)
    for p in paths:
        print(f'report: {p}')
    return 0


def _cells_per_task(text: str) -> int:
    import argparse
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f'--batch must be an integer >= 1, got {text!r}')
    return n


def _engine_args(p):
    p.add_argument('--output', required=True,
                   help='output directory (resumable: finished cells are skipped)')
    p.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                   help='run on an existing Dask cluster (default: an embedded LocalCluster)')
    p.add_argument('--workers', type=int, default=None,
                   help='worker processes of the embedded cluster (default: one per core)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


def register(sub):
    from fo_control_ros.models.config import available
    shipped = ', '.join(available('campaigns')) or 'none found'
    p = sub.add_parser('campaign',
                       help='run a robustness campaign (controllers x scenarios x perturbations x '
                                        'seeds) on Dask; results in DIR/results.parquet')
    p.add_argument('file', help=f'campaign name in sim/campaigns/ ({shipped}) or a YAML path')
    _engine_args(p)
    p.add_argument('--retry-errors', action='store_true',
                   help='run again the cells that failed with an error')
    p.add_argument('--batch', type=_cells_per_task, default=None, metavar='N',
                   help='cells per Dask task (default: about four tasks per worker, at most '
                        '16; 1 sends single cells)')
    p.set_defaults(func=cmd_campaign)

    p = sub.add_parser('tune',
                       help='tune controllers with Optuna (same trial budget each) on a nominal '
                                    'scenario set; writes the best set as ROS parameter files')
    p.add_argument('file', help='tuning file (YAML, see fo_control_ros/campaign/tune.py)')
    _engine_args(p)
    p.add_argument('--storage', default=None,
                   help='Optuna storage URL (default sqlite:///DIR/study.db, resumable)')
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser('report',
                       help='figures and one self-contained HTML page of a campaign directory')
    p.add_argument('dir', help='a campaign output directory (with results.parquet)')
    p.add_argument('--worst', type=int, default=3,
                   help='time series of the N worst cells (rerun; default 3)')
    p.set_defaults(func=cmd_report)

