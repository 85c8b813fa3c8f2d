"""Multi-machine figures a power engineer reads at a glance, for any number of machines (issue 21, part 4).

One column per case (controller), one row per quantity, every machine in each axes with one colour per machine
(a shared legend G1 .. Gn): rotor angles against the centre of inertia (or the case's ``angle_reference``) in
degrees, frequency deviations (ω_i − ω_s)/2π in Hz, and the field voltage E_fd,i per machine (one-axis model).
The fault and clearing instants are dotted vertical lines; a case that loses synchronism keeps the angle axes
at ±180° around the others and says when it slipped. docs: models/multimachine#ieee39.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np

from slidingmode.power import relative_angles, rotor_angle_separation
from slidingmode.results import SimResult

__all__ = ["draw_network", "event_times", "mark_events"]

PLANT = "plant"


def event_times(res: SimResult) -> dict[str, float]:
    """``{"fault": t_f, "clear": t_c}`` of a run [s] (the events it has)."""
    p = res.params[0]
    return {e: float(p[f"{e}.at"]) for e in ("fault", "clear") if f"{e}.at" in p}


def mark_events(ax, events: dict[str, float], *, label: bool) -> None:
    """Dotted lines at the fault and clearing instants; their names at the top of the axes when ``label``."""
    for k, (name, t) in enumerate(events.items()):
        ax.axvline(t, color="0.3", ls=":", lw=0.9)
        if label:
            ax.annotate(name, (t, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -10 - 9 * k),
                        textcoords="offset points", fontsize=7, color="0.3")


def _deltas(res: SimResult) -> np.ndarray:
    d = res[f"{PLANT}.delta"]
    return d[:, None] if d.ndim == 1 else d  # (t, n)


def _angles(res: SimResult) -> np.ndarray:
    ref = res.scenario.params.get("angle_reference", "coi")
    H = np.atleast_1d(np.asarray(res.params[0][f"{PLANT}.H"], dtype=float))
    return np.degrees(relative_angles(_deltas(res), ref, H=H))


def _freq(res: SimResult) -> np.ndarray:
    n = _deltas(res).shape[1]
    ws = float(res.params[0][f"{PLANT}.omega_s"])
    return np.array([res[f"{PLANT}.x.omega{i + 1}"] for i in range(n)]).T / (2 * math.pi) - ws / (2 * math.pi)


def _efd(res: SimResult) -> np.ndarray | None:
    key = f"{PLANT}.Efd"
    src = res.meta.get("connections", {}).get(key)
    if src is None:
        return None
    v = res[src.split("[")[0]]
    return v[:, None] if v.ndim == 1 else v


def _case_label(case: str, res: SimResult) -> str:
    sp = res.scenario.params
    ctrl = sp.get("controller")
    if sp.get("model") == "classical":
        return f"{case}: classical model, constant E'"
    if ctrl == "open-loop":
        return f"{case}: open loop, E_fd = E_fd*"
    if ctrl == "avr-pss":
        return f"{case}: static exciter + PSS (tuned)"
    return f"{case}: HOSM, α = {sp.get('alpha', math.nan):g}, Ts = {1e3 * sp.get('Ts', math.nan):g} ms"


def draw_network(results, spec):
    """The figure function of a multi-machine scenario: ``draw(results) -> Figure`` (module docstring)."""
    import matplotlib.pyplot as plt

    first = next(iter(results.values()))
    n = _deltas(first).shape[1]
    ref = first.scenario.params.get("angle_reference", "coi")
    ref_txt = {"coi": "δ_COI", "absolute": "synchronous frame"}.get(ref, f"δ_{ref[1:]}")
    rows = [(f"δ_i − {ref_txt} [deg]" if ref != "absolute" else "δ_i [deg]", _angles),
            ("f_i − f_0 [Hz]", _freq)]
    if any(_efd(r) is not None for r in results.values()):
        rows.append(("E_fd,i [pu]", _efd))
    cols = len(results)
    fig, axes = plt.subplots(len(rows), cols, sharex=True, squeeze=False,
                             figsize=(max(7.0, 4.6 * cols), 2.3 * len(rows) + 1.6))
    colours = plt.get_cmap("tab10" if n <= 10 else "viridis")
    colour = [colours(i if n <= 10 else i / max(1, n - 1)) for i in range(n)]
    stable = {c: float(np.max(rotor_angle_separation(_deltas(r)))) < math.pi for c, r in results.items()}
    for j, (case, res) in enumerate(results.items()):
        ev = event_times(res)
        for r_i, (label, fn) in enumerate(rows):
            ax = axes[r_i, j]
            v = fn(res)
            if v is None:
                ax.set_visible(False)
                continue
            for i in range(v.shape[1]):
                ax.plot(res.time, v[:, i], color=colour[i], lw=0.8, label=f"G{i + 1}")
            if not stable[case] and r_i < 2:  # a slipping machine runs away: keep the axes readable
                others = [fn(r) for c, r in results.items() if stable[c]]
                if others:
                    lo = min(float(np.min(o)) for o in others)
                    hi = max(float(np.max(o)) for o in others)
                    pad = 0.15 * (hi - lo) + 1e-9
                    ax.set_ylim(lo - pad, hi + pad) if r_i else ax.set_ylim(min(lo - pad, -180), max(hi + pad, 180))
            mark_events(ax, ev, label=r_i == 0)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(label, fontsize=9)
        title = _case_label(case, res)
        if not stable[case]:
            sep = rotor_angle_separation(_deltas(res))
            t_slip = float(res.time[np.flatnonzero(sep > math.pi)[0]])
            title += f"\nloses synchronism at t = {t_slip:.2f} s"
        axes[0, j].set_title(title, fontsize=9, color="tab:red" if not stable[case] else "black")
        axes[-1, j].set_xlabel("time t [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    width = int(fig.get_figwidth() * 11)  # characters that fit at 10 pt
    title = textwrap.fill(f"{first.scenario.id}: {spec.title}", width)
    fig.suptitle(title, fontsize=10)
    ncol = n if n <= 5 or cols > 1 else math.ceil(n / 2)
    # the legend below however many lines the title took, the axes below the legend (in inches of the figure)
    height = fig.get_figheight()
    legend_top = 1.0 - (0.12 + 0.19 * (title.count("\n") + 1)) / height
    legend_rows = math.ceil(n / ncol)
    fig.legend(handles, labels, loc="upper center", ncol=ncol, fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, legend_top))
    fig.tight_layout(rect=(0, 0, 1, legend_top - (0.08 + 0.17 * legend_rows) / height))
    return fig
