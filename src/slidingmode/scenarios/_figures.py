"""Figures over the cases of a scenario: one panel per quantity, every case in the same axes.

Scenarios sit below ``plotting`` (layers import only downward), so the figure
functions of the specs draw with Matplotlib directly through this helper.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from slidingmode.results import SimResult

__all__ = ["Panel", "compare_cases"]


@dataclasses.dataclass(frozen=True)
class Panel:
    """One axes of a case-comparison figure.

    Attributes
    ----------
    label : str
        Quantity and unit for the y axis, e.g. ``"δ [rad]"``.
    value : callable
        ``value(result) -> array over result.time`` or ``None`` when the case
        does not have this quantity (the case is then not drawn in this panel).
    log : bool
        Logarithmic y axis (for errors spanning decades).
    reference : callable, optional
        ``reference(result) -> float``: a horizontal dashed line (a set point),
        drawn once, from the first case that has it.
    """

    label: str
    value: Callable[[SimResult], np.ndarray | None]
    log: bool = False
    reference: Callable[[SimResult], float | None] | None = None


#: Largest value a log panel draws (matplotlib's decade ticks overflow a float near 1e300).
LOG_CEILING = 1e100


def compare_cases(results: Mapping[str, SimResult], panels: Sequence[Panel], *, title: str,
                  labels: Mapping[str, str] | None = None, styles: Mapping[str, Mapping] | None = None):
    """Stack ``panels`` over a shared time axis, each case a line in every panel that it has.

    Parameters
    ----------
    results : mapping of str to SimResult
        Case name -> result (unbatched), drawn in this order.
    panels : sequence of Panel
    title : str
        Figure title (scenario id and what it shows).
    labels : mapping, optional
        Legend text per case (default: the case name).
    styles : mapping, optional
        Matplotlib line keywords per case (colour, width, dashes).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if not results:
        raise ValueError("compare_cases: results is empty (no case to draw)")
    labels, styles = dict(labels or {}), dict(styles or {})
    height = 1.75 * len(panels) + 1.0
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(8.5, height), squeeze=False)
    handles: dict[str, object] = {}
    for ax, panel in zip(axes[:, 0], panels):
        ref_drawn = False
        for i, (case, res) in enumerate(results.items()):
            if res.batch_shape:
                raise ValueError(f"compare_cases: case {case!r} is a batch; draw one run per case")
            y = panel.value(res)
            if y is None:
                continue
            y = np.asarray(y, dtype=float)
            if panel.log:  # beyond LOG_CEILING matplotlib's log ticks overflow; such a run has diverged anyway
                if np.any(y >= LOG_CEILING):
                    ax.text(0.99, 0.03, f"{case}: values >= {LOG_CEILING:g} not drawn", transform=ax.transAxes,
                            ha="right", va="bottom", fontsize=7, color="0.3")
                y = np.where((y > 0) & (y < LOG_CEILING), y, np.nan)
            # the first case (the chapter's) on top: chattering signals of later cases would hide it
            style = {"lw": 0.8, "zorder": 3.0 - 0.1 * i, **styles.get(case, {})}
            (line,) = ax.plot(res.time, y, label=labels.get(case, case), **style)
            handles.setdefault(case, line)
            if panel.reference is not None and not ref_drawn:
                ref = panel.reference(res)
                if ref is not None:
                    ax.axhline(ref, color="k", lw=0.7, ls="--", alpha=0.6, zorder=4)
                    ref_drawn = True
        if panel.log:
            ax.set_yscale("log")
        ax.set_ylabel(panel.label, fontsize=9)
        ax.grid(alpha=0.3, which="both" if panel.log else "major")
    axes[-1, 0].set_xlabel("time t [s]")
    fig.suptitle(title, fontsize=10, y=1 - 0.12 / height)
    fig.legend(list(handles.values()), [labels.get(c, c) for c in handles], loc="upper center", fontsize=8,
               ncol=min(len(handles), 3), frameon=False, bbox_to_anchor=(0.5, 1 - 0.38 / height))
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.6 / height))
    return fig
