"""What a paper example returns: its stated claims next to the measured values, the parameters
the paper does not give (with the value chosen and why) and the runs under other choices."""
import math
import os
from dataclasses import dataclass, field


@dataclass
class Claim:
    """One statement of the paper, e.g. what='|z_11| for t >= 2 s', bound='< 0.015'."""
    what: str
    bound: str
    measured: float
    met: bool

    def as_dict(self) -> dict:
        return {'what': self.what, 'bound': self.bound, 'measured': _num(self.measured),
                'met': bool(self.met)}


@dataclass
class Alternative:
    """A run under another choice or reading than the one the claims use: what is measured, the
    choice made for this run, the value, and whether the paper's statement is met under it."""
    what: str
    choice: str
    measured: float
    met: bool

    def as_dict(self) -> dict:
        return {'what': self.what, 'choice': self.choice, 'measured': _num(self.measured),
                'met': bool(self.met)}


def _num(v):
    # JSON has no NaN / inf: a diverged run is reported as null
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass
class PaperResult:
    """An example's outcome: claims, the figures written (paths), the time series behind them;
    `unstated`: {name: {'value': ..., 'why': str}} for the parameters the paper does not give;
    `alternatives`: Alternative runs (another reading of the text or another choice)."""
    name: str
    title: str
    claims: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    series: dict = field(default_factory=dict)
    unstated: dict = field(default_factory=dict)
    alternatives: list = field(default_factory=list)

    @property
    def met(self) -> bool:
        return all(c.met for c in self.claims)

    def as_dict(self) -> dict:
        return {'name': self.name, 'claims': [c.as_dict() for c in self.claims],
                'unstated': {k: {'value': v['value'], 'why': v['why']}
                             for k, v in self.unstated.items()},
                'alternatives': [a.as_dict() for a in self.alternatives]}


def figure_saver(output_dir: str, files: list):
    """save(fig, name): the figure laid out tight, written as output_dir/name at 72 dpi, closed,
    and its path appended to `files` (matplotlib, Agg backend, loaded on first use)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    def save(fig, name):
        path = os.path.join(output_dir, name)
        fig.tight_layout()
        fig.savefig(path, dpi=72)
        plt.close(fig)
        files.append(path)
    return save
