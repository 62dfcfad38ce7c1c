"""Figures in the style of the paper's Fig. 2: repetition-averaged curves, mean ± SD shaded.

Predicted: dashed blue; reference (inverse dynamics, or the intact side): solid red. Drawn with
matplotlib's object API on the Agg backend (no display, no global pyplot state).
"""
from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from .paper import PaperAccuracy
from .segmentation import RepetitionAverage


def draw_average(ax, average: RepetitionAverage, *, color: str, linestyle: str = '-',
                 label: str = '') -> None:
    """Draw one repetition average on ``ax``: the mean as a line, ± SD shaded."""
    ax.fill_between(average.percent, average.mean - average.std, average.mean + average.std,
                    color=color, alpha=0.2, linewidth=0)
    ax.plot(average.percent, average.mean, color=color, linestyle=linestyle, linewidth=2,
            label=f'{label} (n = {average.curves.shape[0]})')


def draw_repetition_comparison(ax, reference: RepetitionAverage, predicted: RepetitionAverage, *,
                               reference_label: str = 'inverse dynamics',
                               predicted_label: str = 'EMG-driven MSK model',
                               ylabel: str = 'ankle torque (N·m), + dorsiflexion') -> None:
    """Draw mean ± SD of a reference and a predicted repetition average on ``ax``."""
    for average, color, style, label in ((reference, 'tab:red', '-', reference_label),
                                         (predicted, 'tab:blue', '--', predicted_label)):
        draw_average(ax, average, color=color, linestyle=style, label=label)
    ax.axhline(0.0, color='0.6', linewidth=0.8)
    ax.set_xlim(0.0, 100.0)
    ax.set_xlabel('% of repetition')
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)


def save_comparison_figure(path, reference: RepetitionAverage, predicted: RepetitionAverage, *,
                           title: str, r2: float, nrmse: float, paper: PaperAccuracy | None = None,
                           **labels) -> Path:
    """Write a Fig. 2-style PNG comparing two repetition averages.

    Parameters
    ----------
    path : str or Path
        Output PNG (its directory is created).
    reference, predicted : RepetitionAverage
    title : str
        First title line (task, trial names).
    r2, nrmse : float
        The measured agreement of the averaged curves, shown in the title.
    paper : PaperAccuracy, optional
        The paper's Table II row for this task, shown beside the measured values.
    **labels
        ``reference_label``, ``predicted_label``, ``ylabel`` of ``draw_repetition_comparison``.

    Returns
    -------
    Path
        The written file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure = Figure(figsize=(6.4, 4.2), layout='constrained')
    ax = figure.add_subplot()
    draw_repetition_comparison(ax, reference, predicted, **labels)
    subtitle = f'R² {r2:.3f}, NRMSE {nrmse:.3f}'
    if paper is not None:
        subtitle += f'  (paper, {paper.label}: R² {paper.r2:.3f}, NRMSE {paper.nrmse:.3f})'
    ax.set_title(f'{title}\n{subtitle}', fontsize=9)
    ax.legend(loc='best', fontsize=8)
    figure.savefig(path, dpi=120)
    return path
