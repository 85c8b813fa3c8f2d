"""Plots of :class:`~slidingmode.SimResult` objects (reads results, never runs the engine)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from slidingmode.results import SimResult

__all__ = ["plot_signals"]


def plot_signals(result: SimResult, signals: Sequence[str], *, title: str = "", path: str | Path | None = None):
    """One panel per signal against time; saves a PNG when ``path`` is given.

    Batched results draw every run in the same panel.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(signals), 1, sharex=True, figsize=(8, 1.9 * len(signals) + 0.6), squeeze=False)
    for ax, name in zip(axes[:, 0], signals):
        y = np.asarray(result[name])
        runs = y if result.batch_shape else y[None]
        for r in runs:
            ax.plot(result.time, r, lw=0.8)
        ax.set_ylabel(name, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig
