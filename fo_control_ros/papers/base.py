"""What a paper example returns: its stated claims next to the measured values."""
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
        return {'what': self.what, 'bound': self.bound, 'measured': float(self.measured),
                'met': bool(self.met)}


@dataclass
class PaperResult:
    """An example's outcome: claims, the figures written (paths), the time series behind them."""
    name: str
    title: str
    claims: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    series: dict = field(default_factory=dict)

    @property
    def met(self) -> bool:
        return all(c.met for c in self.claims)

    def as_dict(self) -> dict:
        return {'name': self.name, 'claims': [c.as_dict() for c in self.claims]}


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
