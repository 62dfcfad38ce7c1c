"""Offline evaluation of a predicted ankle torque against the reference (paper, Table II).

The protocol of section II.H: segment the trial into repetitions, normalise each to 0–100 %,
average them, and compare the averaged curves with R² and NRMSE; sample-wise figures over the
whole window are reported beside them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .metrics import nrmse, r2, rmse
from .paper import TABLE_II
from .segmentation import RepetitionAverage, repetition_average, segment_repetitions


@dataclass(frozen=True)
class TorqueEvaluation:
    """Agreement of predicted and reference torque over one trial, or pooled over a task.

    Attributes
    ----------
    name : str
        Trial name (or the joined names of a task's trials).
    task : str
    repetitions : int
        Repetitions averaged.
    r2, nrmse : float
        On the repetition-averaged curves (the paper's Table II protocol).
    r2_samplewise, nrmse_samplewise, rmse_samplewise : float
        Over every sample of the window (N·m for the RMSE); NaN for pooled tasks.
    segmentation : str
        How repetitions were found.
    time_range : str
        ``T0:T1`` of the window evaluated (s).
    reference, predicted : RepetitionAverage
        The averaged curves (for figures).
    """

    name: str
    task: str
    repetitions: int
    r2: float
    nrmse: float
    r2_samplewise: float
    nrmse_samplewise: float
    rmse_samplewise: float
    segmentation: str
    time_range: str
    reference: RepetitionAverage
    predicted: RepetitionAverage

    def to_dict(self) -> dict:
        """JSON-ready summary, with the paper's Table II values of the task where they exist."""
        summary = {
            'name': self.name, 'task': self.task, 'repetitions': self.repetitions,
            'r2': self.r2, 'nrmse': self.nrmse, 'r2_samplewise': self.r2_samplewise,
            'nrmse_samplewise': self.nrmse_samplewise, 'rmse_samplewise': self.rmse_samplewise,
            'segmentation': self.segmentation, 'time_range': self.time_range,
            'mean_reference': self.reference.mean.tolist(),
            'mean_predicted': self.predicted.mean.tolist(),
        }
        paper = TABLE_II.get(self.task)
        if paper is not None:
            summary['paper'] = {'label': paper.label, 'r2': paper.r2, 'nrmse': paper.nrmse}
        return summary


def evaluate_torque(name: str, task: str, sample_rate: float, reference, predicted, *,
                    angle=None, grf_vertical=None, time_range: str = ':',
                    points: int = 101) -> TorqueEvaluation:
    """Compare a predicted ankle torque with the reference over one trial window.

    Parameters
    ----------
    name, task : str
        Trial name; task, one of ``segmentation.TASKS``.
    sample_rate : float
        Hz.
    reference, predicted : array_like, shape (n,)
        Reference (inverse dynamics) and predicted ankle torque, N·m, + dorsiflexion.
    angle, grf_vertical : array_like, shape (n,), optional
        Clinical angle (rad) and vertical GRF (N), used to segment the repetitions.
    time_range : str
        The window these samples came from, for the report.
    points : int
        Samples per normalised repetition.

    Returns
    -------
    TorqueEvaluation
    """
    reference = np.asarray(reference, dtype=float)
    predicted = np.asarray(predicted, dtype=float)
    segmentation = segment_repetitions(task, sample_rate, angle=angle, torque=reference,
                                       grf_vertical=grf_vertical)
    averages = [repetition_average(signal, segmentation.boundaries, points, segmentation.keep)
                for signal in (reference, predicted)]
    return TorqueEvaluation(
        name=name, task=task, repetitions=segmentation.repetitions,
        r2=r2(averages[0].mean, averages[1].mean), nrmse=nrmse(averages[0].mean, averages[1].mean),
        r2_samplewise=r2(reference, predicted), nrmse_samplewise=nrmse(reference, predicted),
        rmse_samplewise=rmse(reference, predicted), segmentation=segmentation.method,
        time_range=time_range, reference=averages[0], predicted=averages[1])


def pool_by_task(evaluations: list[TorqueEvaluation]) -> list[TorqueEvaluation]:
    """Pool the repetitions of all trials of the same task ("averaged all the repetitions across
    the same task", section II.H); sample-wise figures are NaN for the pooled rows."""
    pooled = []
    for task in dict.fromkeys(e.task for e in evaluations):
        members = [e for e in evaluations if e.task == task]
        averages = []
        for side in ('reference', 'predicted'):
            curves = np.concatenate([getattr(e, side).curves for e in members])
            averages.append(RepetitionAverage(members[0].reference.percent, curves,
                                              curves.mean(axis=0), curves.std(axis=0)))
        pooled.append(TorqueEvaluation(
            name=' + '.join(e.name for e in members), task=task,
            repetitions=averages[0].curves.shape[0],
            r2=r2(averages[0].mean, averages[1].mean),
            nrmse=nrmse(averages[0].mean, averages[1].mean),
            r2_samplewise=float('nan'), nrmse_samplewise=float('nan'),
            rmse_samplewise=float('nan'),
            segmentation='; '.join(dict.fromkeys(e.segmentation for e in members)),
            time_range=', '.join(dict.fromkeys(e.time_range for e in members)),
            reference=averages[0], predicted=averages[1]))
    return pooled


def markdown_table(evaluations: list[TorqueEvaluation]) -> str:
    """A Markdown table of the evaluations beside the paper's Table II row of each task."""
    lines = ['| trial | task | window (s) | repetitions | NRMSE | R² | NRMSE samplewise | '
             'R² samplewise | paper NRMSE | paper R² |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for e in evaluations:
        paper = TABLE_II.get(e.task)
        paper_cells = (f'{paper.nrmse:.4f} | {paper.r2:.4f}' if paper else '– | –')
        samplewise = ('– | –' if np.isnan(e.r2_samplewise)
                      else f'{e.nrmse_samplewise:.4f} | {e.r2_samplewise:.4f}')
        lines.append(f'| {e.name} | {e.task} | {e.time_range} | {e.repetitions} | '
                     f'{e.nrmse:.4f} | {e.r2:.4f} | {samplewise} | {paper_cells} |')
    return '\n'.join(lines) + '\n'
