"""Plots of :class:`~slidingmode.SimResult` objects (reads results, never runs the engine)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slidingmode.params import check_interval
from slidingmode.results import RunParams, SimResult

__all__ = ["plot_signals"]

_WIDTH_IN, _PANEL_IN, _DPI = 8.0, 1.9, 110  # figure width, height per panel (inches), PNG resolution
_COLUMNS = int(0.8 * _WIDTH_IN * _DPI)  # about the pixel columns of a panel in the saved PNG
_LEGEND_RUNS = 8  # up to this many runs get a legend; more get a colour scale
_CHATTER_AMPLITUDE = 0.01  # a crossing counts when the trace leaves its trend by 1 % of the panel's range
_CHATTER_FRACTION = 0.1  # a trace chatters when it crosses its trend in 10 % of the pixel columns
_STYLES = ("-", "--", ":", "-.")  # components of a wide signal in a batch


def plot_signals(result: SimResult, signals: str | Sequence[str], *, title: str = "",
                 path: str | Path | None = None, units: Mapping[str, str] | None = None,
                 references: Mapping[str, Any] | None = None, bands: Mapping[str, tuple[float, float]] | None = None,
                 envelope: bool | str = "auto", color_by: str | None = None):
    """One panel per signal against time, labelled with units, references, bands and the swept parameter.

    Parameters
    ----------
    result : SimResult
        A single run or a batch (``result.batch_shape == (B,)``).
    signals : str or sequence of str
        Signal keys (``"plant.delta"``, ``"ctrl.u"``, ``"plant.x.omega"``), one panel each; a single
        string is one panel. An unknown key raises ``KeyError`` listing the recorded signals.
    title : str, optional
        Figure title.
    path : str or Path, optional
        Where to save the figure as a PNG (drawn without pyplot, on Matplotlib's Agg canvas, so no
        backend is switched and no window opens).
    units : mapping of str to str, optional
        Units by signal or parameter key; they override and extend ``result.meta["units"]``. The
        y label reads ``"plant.delta [rad]"``, or just the key when no unit is known.
    references : mapping, optional
        Per signal a set point (a float, a horizontal line) or a pair ``(t, y)`` of arrays, drawn
        dashed and labelled "reference"; they override and extend ``result.meta["references"]``.
        Keys must be among ``signals`` (those of ``meta`` not plotted are ignored).
    bands : mapping of str to (float, float), optional
        Per signal a range ``(lo, hi)`` drawn as a shaded horizontal band (an expected band of a
        check); they override and extend ``result.meta["bands"]``. Keys must be among ``signals``.
    envelope : {"auto", True, False}, optional
        Draw traces as their min/max over a window of pixel columns (light) with the mean (solid)
        instead of every sample. ``"auto"`` does so in the panels where a trace chatters (see
        Notes); ``True`` in every panel; ``False`` never.
    color_by : str, optional
        For a batch, the parameter key (``"ctrl.alpha"``, ``"event.at"``) that labels and colours
        the runs. By default the one swept parameter, if exactly one varies.

    Returns
    -------
    matplotlib.figure.Figure

    Notes
    -----
    **Batches.** Up to 8 runs get a legend beside the panels, one entry per run, ``"ctrl.alpha = 2.5"``
    (with the parameter's unit when known; every swept parameter, comma-separated, when several vary
    and ``color_by`` is not given; ``"run i"`` when none does). More runs are coloured by a scale
    (viridis) with a colour bar labelled by the parameter and its unit; when there is no single numeric
    parameter to scale by, the scale is the run index. A run whose status is not ``"ok"`` says so in
    its legend entry. Components of a wide signal are one line each, labelled ``name[i]``; in a batch
    the runs keep their colours and the components get line styles.

    **Chattering.** A trace is cut into about as many bins as the panel has pixel columns (700; at
    most half as many as it has samples), and its trend is the cubic spline through the bin means
    (each corrected from the mean over its bin to the value at its centre). The trace *crosses* its
    trend when it goes from more than 1 % of the panel's range above the trend to more than 1 % below,
    or back. A trace chatters when it crosses in at least 10 % of the bins: it oscillates faster than
    the pixel columns resolve, with an amplitude that shows, over a good part of the run. The spline
    follows a smooth trace to within its fourth derivative times the bin width to the fourth, far
    below 1 % of the range for anything with more than about 5 pixel columns per period, so a decay,
    a step or a sine of 120 periods across the panel is drawn as a line, while a switching control,
    a super-twisting control fed by a noisy σ, or noise that reaches 1 % of the range (Gaussian
    noise from a standard deviation of about 0.5 %) is an envelope. The test costs a few vector
    operations over the samples of a trace.

    An envelope is the min and max of the samples over a window (light) and their mean (solid), on
    one point per pixel column. The window is one column, or the fewest columns (2, 4, 8, ...) that
    hold about two periods of the chattering, so that the band shows the envelope rather than the
    oscillation itself; the mean is weighted by a triangle two windows wide, so that it does not
    ripple when a window holds a fractional number of periods. In a panel where any trace chatters,
    every trace is drawn as an envelope in its own colour (one column wide where it does not chatter).

    Examples
    --------
    >>> import numpy as np
    >>> from slidingmode import SimResult
    >>> t = np.linspace(0.0, 1.0, 20001)
    >>> r = SimResult(t, {"plant.delta": 0.9 - 0.5 * np.exp(-5 * t), "ctrl.u": np.sign(np.sin(1000 * t))},
    ...               np.array("ok"), np.array("ok"), [{}], {"units": {"plant.delta": "rad"},
    ...                                                      "references": {"plant.delta": 0.9}})
    >>> fig = plot_signals(r, ["plant.delta", "ctrl.u"])
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['plant.delta [rad]', 'ctrl.u']
    >>> len(fig.axes[0].collections), len(fig.axes[1].collections)  # ctrl.u is drawn as an envelope
    (0, 1)
    >>> import matplotlib.pyplot as plt
    >>> plt.close(fig)
    """
    names, units, references, bands, envelope = _checked(result, signals, title, path, units, references, bands,
                                                         envelope)
    batched = bool(result.batch_shape)
    if color_by is not None and not batched:
        raise ValueError(f"plot_signals: color_by={color_by!r} colours the runs of a batch; this result is one run")
    n_runs = int(np.prod(result.batch_shape)) if batched else 1
    colors, run_labels, scale = _run_styles(result, n_runs, color_by, units) if batched else (["C0"], None, None)

    if path is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(_WIDTH_IN, _PANEL_IN * len(names) + 0.6), layout="constrained")
    else:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(_WIDTH_IN, _PANEL_IN * len(names) + 0.6), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names):
        _panel(ax, result, name, colors, batched, n_runs, envelope, references.get(name), bands.get(name))
        unit = units.get(name)
        ax.set_ylabel(f"{name} [{unit}]" if unit else name, fontsize=8)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]", fontsize=8)
    if run_labels is not None:
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color=c, lw=1.2) for c in colors]
        fig.legend(handles, run_labels, loc="outside right upper", fontsize=7, frameon=False)
    if scale is not None:
        mappable, label = scale
        bar = fig.colorbar(mappable, ax=list(axes), aspect=40, pad=0.01)
        bar.set_label(label, fontsize=8)
        bar.ax.tick_params(labelsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=_DPI)
    return fig


# --------------------------------------------------------------------------- arguments
def _checked(result, signals, title, path, units, references, bands, envelope):
    """The arguments, validated, with the result's own units, references and bands merged in (meta first)."""
    if not isinstance(result, SimResult):
        raise TypeError(f"plot_signals: result must be a SimResult, got {type(result).__name__}")
    names = [signals] if isinstance(signals, str) else signals
    if not isinstance(names, Sequence) or not all(isinstance(n, str) for n in names):
        raise TypeError(f"plot_signals: signals must be a signal key or a sequence of them, got {signals!r}")
    names = list(names)
    if not names:
        raise ValueError(f"plot_signals: no signals given; recorded: {sorted(result.signals)}")
    for name in names:
        result[name]  # noqa: B018 - raises KeyError naming the recorded signals
    if not isinstance(title, str):
        raise TypeError(f"plot_signals: title must be a str, got {type(title).__name__}")
    if path is not None and not isinstance(path, (str, Path)):
        raise TypeError(f"plot_signals: path must be a str or Path, got {type(path).__name__}")
    if not (isinstance(envelope, (bool, np.bool_)) or (isinstance(envelope, str) and envelope == "auto")):
        raise ValueError(f"plot_signals: envelope={envelope!r} must be 'auto', True or False")
    envelope = envelope if isinstance(envelope, str) else bool(envelope)
    merged_units = dict(_mapping(result.meta.get("units", {}), "meta['units']"))
    merged_units.update(_mapping(units, "units"))
    for k, u in merged_units.items():
        if not isinstance(u, str):
            raise TypeError(f"plot_signals: the unit of {k!r} must be a str, got {u!r}")
    refs = {k: _reference(k, v, "meta['references']")
            for k, v in _mapping(result.meta.get("references", {}), "meta['references']").items() if k in names}
    refs.update({k: _reference(k, v, "references") for k, v in _plotted(references, "references", names).items()})
    spans = {k: _band(k, v, "meta['bands']")
             for k, v in _mapping(result.meta.get("bands", {}), "meta['bands']").items() if k in names}
    spans.update({k: _band(k, v, "bands") for k, v in _plotted(bands, "bands", names).items()})
    return names, merged_units, refs, spans, envelope


def _mapping(m, what: str) -> Mapping:
    if m is None:
        return {}
    if not isinstance(m, Mapping):
        raise TypeError(f"plot_signals: {what} must be a mapping keyed by signal, got {type(m).__name__}")
    return m


def _plotted(m, what: str, names: list[str]) -> Mapping:
    m = _mapping(m, what)
    extra = [k for k in m if k not in names]
    if extra:
        raise ValueError(f"plot_signals: {what} names {extra}, which are not among the plotted signals {names}")
    return m


def _reference(name: str, value, what: str):
    """A set point as a float, or a reference trajectory as a pair of equally long 1-D arrays."""
    pair = (isinstance(value, Sequence) and not isinstance(value, str)) or (isinstance(value, np.ndarray)
                                                                           and value.ndim > 0)
    if not pair:
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not np.isfinite(v):
            raise ValueError(f"plot_signals: {what}[{name!r}]={value!r} must be a finite number or a pair (t, y)")
        return v
    try:
        t, y = value
        t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"plot_signals: {what}[{name!r}] must be a finite number or a pair (t, y) of arrays") \
            from None
    if t.ndim != 1 or len(y) != len(t):
        raise ValueError(f"plot_signals: {what}[{name!r}] = (t, y) needs a 1-D t and as many y values, got "
                         f"shapes {t.shape} and {y.shape}")
    return t, y


def _band(name: str, value, what: str) -> tuple[float, float]:
    return check_interval(f"plot_signals: {what}[{name!r}]", value)


# --------------------------------------------------------------------------- runs of a batch
def _run_styles(result: SimResult, n: int, color_by: str | None, units: Mapping[str, str]):
    """Per run a colour, the legend labels (or None) and the colour scale (mappable, label) (or None)."""
    import matplotlib as mpl

    columns = _swept(result.params, n)
    if color_by is not None:
        if not isinstance(color_by, str):
            raise TypeError(f"plot_signals: color_by must be a parameter key (str), got {color_by!r}")
        if color_by not in columns:
            raise ValueError(f"plot_signals: color_by={color_by!r} is not a parameter that varies across the "
                             f"{n} runs; swept: {sorted(columns) or 'none'}")
        keys = [color_by]
    else:
        keys = list(columns)
    if n <= _LEGEND_RUNS:
        colors = [f"C{i}" for i in range(n)]
        labels = [", ".join(_param_text(k, columns[k][i], units) for k in keys) if keys else f"run {i}"
                  for i in range(n)]
        bad = np.asarray(result.status).reshape(-1)
        labels = [lab if bad[i] == "ok" else f"{lab} ({bad[i]})" for i, lab in enumerate(labels)]
        return colors, labels, None
    if len(keys) == 1 and _numeric(columns[keys[0]]):
        values, unit = columns[keys[0]].astype(float), units.get(keys[0])
        label = f"{keys[0]} [{unit}]" if unit else keys[0]
    elif color_by is not None:
        raise ValueError(f"plot_signals: color_by={color_by!r} has values that are not numbers; a colour scale "
                         f"over {n} runs needs a numeric parameter")
    else:
        values, label = np.arange(n, dtype=float), "run"
    cmap = mpl.colormaps["viridis"]
    norm = mpl.colors.Normalize(np.min(values), np.max(values))
    return [cmap(norm(v)) for v in values], None, (mpl.cm.ScalarMappable(norm=norm, cmap=cmap), label)


def _swept(params, n: int) -> dict[str, np.ndarray]:
    """The parameter columns whose value differs between runs (none when the records do not match the runs)."""
    try:
        rp = params if isinstance(params, RunParams) else RunParams.concat([list(params)])
    except (TypeError, KeyError, ValueError):
        return {}
    if len(rp) != n:
        return {}
    return {k: v for k, v in rp.columns.items() if not np.all(v == v[:1])}


def _numeric(v: np.ndarray) -> bool:
    return v.ndim == 1 and np.issubdtype(v.dtype, np.number) and bool(np.all(np.isfinite(v)))


def _param_text(key: str, value, units: Mapping[str, str]) -> str:
    unit = units.get(key, "")
    number = np.ndim(value) == 0 and np.issubdtype(np.asarray(value).dtype, np.number)
    text = f"{value:.4g}" if number else str(np.asarray(value).tolist())
    return f"{key} = {text}" + (f" {unit}" if unit and unit != "-" else "")


# --------------------------------------------------------------------------- one panel
def _panel(ax, result: SimResult, name: str, colors, batched: bool, n_runs: int, envelope, reference, band):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    t = np.asarray(result.time, dtype=float)
    y = np.asarray(result[name], dtype=float)
    y = y.reshape(n_runs, t.size, -1)  # runs x time x components
    width = y.shape[2]
    finite = y[np.isfinite(y)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    traces = [(r, c, y[r, :, c]) for r in range(n_runs) for c in range(width)]
    chatters = [envelope is not False and _chatters(_crossings(tr, span), t.size) for _, _, tr in traces]
    if envelope == "auto":
        envelope = any(chatters)
    handles = []
    for (r, c, tr), chatter in zip(traces, chatters):
        color = colors[r] if batched else f"C{c}"
        style = _STYLES[c % len(_STYLES)] if batched and width > 1 else "-"
        lw = 0.7 if n_runs > _LEGEND_RUNS else 0.9
        if envelope:
            bins = _n_bins(t.size)
            tm, lo, mean, hi = _envelope(t, tr, bins, _window(tr, span, bins) if chatter else 1)
            ax.fill_between(tm, lo, hi, color=color, alpha=0.3 if n_runs <= _LEGEND_RUNS else 0.1, lw=0)
            ax.plot(tm, mean, color=color, ls=style, lw=lw)
        else:
            ax.plot(t, tr, color=color, ls=style, lw=lw)
        if width > 1 and r == 0:
            handles.append(Line2D([], [], color="0.3" if batched else color, ls=style, lw=1.0, label=f"{name}[{c}]"))
    if envelope:
        handles += [Patch(color="0.5", alpha=0.4, lw=0, label="min–max"), Line2D([], [], color="0.3", lw=0.9,
                                                                                  label="mean")]
    if band is not None:
        handles.append(ax.axhspan(*band, color="tab:green", alpha=0.15, lw=0,
                                  label=f"band [{band[0]:.4g}, {band[1]:.4g}]"))
    if reference is not None:
        if isinstance(reference, float):
            line = ax.axhline(reference, color="k", ls="--", lw=0.9, label="reference")
        else:
            (line, *_) = ax.plot(*reference, color="k", ls="--", lw=0.9, label="reference")
        handles.append(line)
    if handles:
        ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False,
                  borderaxespad=0.0)


# --------------------------------------------------------------------------- envelopes
def _n_bins(n: int) -> int:
    """About one bin per pixel column, at least two samples per bin."""
    return max(1, min(_COLUMNS, n // 2))


def _window(y: np.ndarray, span: float, bins: int) -> int:
    """Pixel-column bins per envelope window: the fewest (1, 2, 4, ...) that hold about two periods of the chattering.

    A window narrower than a period shows the oscillation itself (the min and max inside one half wave are
    equal) rather than its envelope. At each width, ``y`` is compared with the straight lines through the
    means of windows of that width; the width is enough once the windows that ``y`` crosses this trend in
    (by ±1 % of ``span``) have a median of three crossings or more.
    """
    n = y.size
    k = 1
    while bins // k >= 8:
        e = _edges(n, bins // k)
        mean = _bin_sums(y, e)[0]
        ok = np.isfinite(mean)
        if ok.sum() >= 2:
            centers = 0.5 * (e[:-1] + e[1:] - 1)
            hits = _hysteresis_crossings(y - np.interp(np.arange(n), centers[ok], mean[ok]), span)
            if hits.size:
                per_window = np.bincount(np.searchsorted(e, hits, side="right") - 1, minlength=bins // k)
                if np.median(per_window[per_window > 0]) >= 3:
                    return k
        k *= 2
    return 1


def _envelope(t: np.ndarray, y: np.ndarray, bins: int, k: int):
    """Per pixel-column bin: mid time, and over a window of ``k`` bins the min and max and a mean.

    The mean is weighted by a triangle twice the window wide, so that it does not ripple with the
    chattering when a window holds a fractional number of periods.
    """
    e = _edges(y.size, bins)
    mean, lo, hi, total, count = _bin_sums(y, e)
    tm = 0.5 * (t[e[:-1]] + t[e[1:] - 1])
    if k == 1:
        return tm, lo, mean, hi
    pad = np.full(k // 2, np.nan), np.full(k - 1 - k // 2, np.nan)
    lo = np.fmin.reduce(np.lib.stride_tricks.sliding_window_view(np.concatenate([pad[0], lo, pad[1]]), k), axis=1)
    hi = np.fmax.reduce(np.lib.stride_tricks.sliding_window_view(np.concatenate([pad[0], hi, pad[1]]), k), axis=1)
    w = np.convolve(np.ones(k), np.ones(k))
    total, count = np.convolve(total, w, "same"), np.convolve(count, w, "same")
    return tm, lo, np.divide(total, count, out=np.full(bins, np.nan), where=count > 0), hi


def _edges(n: int, bins: int) -> np.ndarray:
    return np.linspace(0, n, bins + 1).round().astype(int)


def _bin_sums(y: np.ndarray, e: np.ndarray):
    """Per bin of samples ``e[i]:e[i+1]``: mean, min, max, sum and count of the finite samples (NaN if none)."""
    starts = e[:-1]
    finite = np.isfinite(y)
    z = np.where(finite, y, np.nan)
    count = np.add.reduceat(finite.astype(float), starts)
    total = np.add.reduceat(np.where(finite, y, 0.0), starts)
    mean = np.divide(total, count, out=np.full(starts.size, np.nan), where=count > 0)
    return mean, np.fmin.reduceat(z, starts), np.fmax.reduceat(z, starts), total, count


def _hysteresis_crossings(d: np.ndarray, span: float) -> np.ndarray:
    """Indices where ``d`` goes from above ``+1 % span`` to below ``-1 % span`` or back (NaN counts as neither)."""
    side = np.where(np.abs(d) > _CHATTER_AMPLITUDE * span, np.sign(d), 0.0)
    away = np.flatnonzero(side)
    return away[1:][side[away[1:]] != side[away[:-1]]]


def _crossings(y: np.ndarray, span: float) -> np.ndarray | None:
    """Sample indices where ``y`` crosses its trend from 1 % of ``span`` above to 1 % below or back (Notes).

    The trend is the cubic spline through the bin means (one bin per pixel column), each corrected from
    the mean over its bin to the value at its centre. None when there are too few samples or no range.
    """
    from scipy.interpolate import CubicSpline

    n = y.size
    bins = _n_bins(n)
    if bins < 16 or not span > 0:
        return None
    e = _edges(n, bins)
    mean = _bin_sums(y, e)[0]
    centers = 0.5 * (e[:-1] + e[1:] - 1)
    ok = np.isfinite(mean)
    if ok.sum() < 4:
        return None
    m = mean[ok]
    m[1:-1] -= (m[:-2] - 2.0 * m[1:-1] + m[2:]) / 24.0  # a bin's mean -> the value at its centre, to O(h^4)
    return _hysteresis_crossings(y - CubicSpline(centers[ok], m)(np.arange(n)), span)


def _chatters(crossings: np.ndarray | None, n: int) -> bool:
    """True when crossings of the trend occur in at least 10 % of the ``n`` samples' pixel-column bins."""
    if crossings is None:
        return False
    bins = _n_bins(n)
    hit = np.unique(np.searchsorted(_edges(n, bins), crossings, side="right") - 1)
    return hit.size >= _CHATTER_FRACTION * bins
