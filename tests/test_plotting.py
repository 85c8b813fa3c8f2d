"""plot_signals: units, references, bands, chattering envelopes and batch legends/colour scales, read
from the returned Figure's artists (no pixels)."""

from __future__ import annotations

from collections import namedtuple

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.lines import Line2D

from slidingmode.algorithms._super_twisting import sta_update_euler
from slidingmode.plotting import plot_signals
from slidingmode.results import RunParams, SimResult

T = np.arange(0.0, 1.0 + 1e-12, 1e-5)  # 100001 samples: far more than the ~700 pixel columns of a panel


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def single(signals, meta=None, t=T):
    return SimResult(t, signals, np.array("ok"), np.array("ok"), [{}], dict(meta or {}))


def batch(signals, params, status=None, meta=None, t=T):
    n = len(next(iter(signals.values())))
    status = np.array(["ok"] * n) if status is None else np.asarray(status)
    return SimResult(t, signals, status, status, params, dict(meta or {}))


def data_lines(ax):
    """The lines that draw data (not the reference)."""
    return [ln for ln in ax.get_lines() if ln.get_label() != "reference"]


def envelopes(ax):
    return [c for c in ax.collections if isinstance(c, PolyCollection)]


def colorbar_axes(fig, panels):
    extra = [ax for ax in fig.axes if ax not in panels]
    assert len(extra) == 1, "expected exactly one colour bar"
    return extra[0]


def sta_loop(noise, n=10000, tau=1e-3, seed=0):
    """σ' = u + 0.5 sin 2πt under the explicit super-twisting law (library kernel, C = 5), σ measured with
    uniform noise of amplitude ``noise``; one sample per control period."""
    P = namedtuple("P", "k1 k2 direction u_ff g")
    p = P(k1=1.5 * np.sqrt(5.0), k2=1.1 * 5.0, direction=1.0, u_ff=0.0, g=1.0)
    rng = np.random.default_rng(seed)
    x, y = np.zeros(1), np.zeros(1)
    t = np.arange(n) * tau
    u, s = np.empty(n), 1.0
    for k in range(n):
        sta_update_euler.py_func(x, np.array([s + noise * rng.uniform(-1.0, 1.0)]), p, tau, y)
        u[k] = y[0]
        s += tau * (y[0] + 0.5 * np.sin(2 * np.pi * t[k]))
    return t, u


# --------------------------------------------------------------------------- labels, references, bands
def test_units_label_the_y_axes_from_meta_and_the_argument():
    r = single({"plant.delta": np.sin(T), "plant.x.omega": np.cos(T), "ctrl.u": T},
               {"units": {"plant.delta": "rad", "plant.x.omega": "rad/s"}})
    fig = plot_signals(r, ["plant.delta", "plant.x.omega", "ctrl.u"], units={"plant.x.omega": "p.u."})
    assert [ax.get_ylabel() for ax in fig.axes] == ["plant.delta [rad]", "plant.x.omega [p.u.]", "ctrl.u"]
    assert fig.axes[-1].get_xlabel() == "time [s]"


def test_a_single_string_is_one_panel_and_unknown_names_list_the_recorded_ones():
    r = single({"plant.delta": np.sin(T), "ctrl.u": T})
    fig = plot_signals(r, "plant.delta")
    assert len(fig.axes) == 1 and fig.axes[0].get_ylabel() == "plant.delta"
    np.testing.assert_array_equal(data_lines(fig.axes[0])[0].get_ydata(), np.sin(T))
    with pytest.raises(KeyError, match=r"plant\.dleta.*recorded: \['ctrl\.u', 'plant\.delta'\]"):
        plot_signals(r, ["plant.dleta"])


def test_references_from_meta_and_argument_are_dashed_lines_at_their_values():
    ref_t, ref_y = np.array([0.0, 0.5, 1.0]), np.array([0.0, 1.0, 1.0])
    r = single({"plant.delta": 0.9 - 0.4 * np.exp(-5 * T), "ctrl.u": T, "other": T},
               {"references": {"plant.delta": 0.9, "other": 3.0}})  # 'other' is not plotted: ignored
    fig = plot_signals(r, ["plant.delta", "ctrl.u"], references={"ctrl.u": (ref_t, ref_y)})
    (ref,) = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "reference"]
    assert ref.get_linestyle() == "--"
    np.testing.assert_array_equal(ref.get_ydata(), [0.9, 0.9])
    (traj,) = [ln for ln in fig.axes[1].get_lines() if ln.get_label() == "reference"]
    np.testing.assert_array_equal(traj.get_xdata(), ref_t)
    np.testing.assert_array_equal(traj.get_ydata(), ref_y)
    assert "reference" in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    # the argument overrides meta
    fig = plot_signals(r, "plant.delta", references={"plant.delta": 0.7})
    (ref,) = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "reference"]
    np.testing.assert_array_equal(ref.get_ydata(), [0.7, 0.7])


def test_bands_are_shaded_between_their_limits():
    r = single({"plant.delta": np.sin(T)}, {"bands": {"plant.delta": (-2.0, 2.0)}})
    fig = plot_signals(r, "plant.delta", bands={"plant.delta": (0.85, 0.95)})
    (band,) = fig.axes[0].patches
    ys = band.get_path().transformed(band.get_patch_transform()).vertices[:, 1]  # x in axes, y in data units
    assert np.isclose(ys.min(), 0.85) and np.isclose(ys.max(), 0.95)
    assert band.get_label() == "band [0.85, 0.95]"


@pytest.mark.parametrize("kwargs, error, match", [
    ({"signals": []}, ValueError, "no signals given"),
    ({"signals": [1]}, TypeError, "signal key"),
    ({"references": {"ctrl.u": 1.0}}, ValueError, r"references names \['ctrl.u'\].*not among the plotted"),
    ({"references": {"x": "high"}}, ValueError, r"references\['x'\]='high' must be a finite number"),
    ({"references": {"x": (np.zeros(3), np.zeros(2))}}, ValueError, r"1-D t and as many y"),
    ({"bands": {"x": (1.0, 0.0)}}, ValueError, r"bands\['x'\]=\(1.0, 0.0\) needs finite lo <= hi"),
    ({"bands": {"x": 1.0}}, ValueError, r"must be a pair \(lo, hi\)"),
    ({"envelope": "yes"}, ValueError, "envelope='yes' must be 'auto', True or False"),
    ({"units": {"x": 3}}, TypeError, "unit of 'x' must be a str"),
    ({"color_by": "g.k"}, ValueError, "colours the runs of a batch; this result is one run"),
])
def test_bad_arguments_are_refused_with_what_was_expected(kwargs, error, match):
    r = single({"x": np.sin(T), "ctrl.u": T})
    kwargs = {"signals": ["x"], **kwargs}
    with pytest.raises(error, match=match):
        plot_signals(r, **kwargs)
    with pytest.raises(TypeError, match="must be a SimResult"):
        plot_signals({"x": T}, "x")


def test_a_path_saves_a_png_without_pyplot(tmp_path):
    r = single({"x": np.sin(T)})
    before = plt.get_fignums()
    fig = plot_signals(r, "x", title="a title", path=tmp_path / "x.png")
    assert (tmp_path / "x.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plt.get_fignums() == before and fig._suptitle.get_text() == "a title"
    assert matplotlib.get_backend().lower() == "agg"


# --------------------------------------------------------------------------- chattering
SMOOTH = {
    "decay": np.exp(-5 * T),
    "slow sine": np.sin(2 * np.pi * T),
    "sine of 100 periods": np.sin(2 * np.pi * 100 * T),
    "step": (T > 0.3).astype(float),
    "triangle": np.abs((5 * T) % 2 - 1),
    "damped oscillation": np.exp(-3 * T) * np.cos(2 * np.pi * 8 * T),
    "sine with 0.05 % noise": np.sin(2 * np.pi * T) + 5e-4 * np.random.default_rng(0).standard_normal(T.size),
    "diverged half": np.where(T < 0.5, np.sin(2 * np.pi * T), np.nan),
}
CHATTERING = {
    "sign(sin(1000 t))": np.sign(np.sin(1000 * T)),
    "switching in the second half": np.where(T > 0.5, 0.2 * np.sign(np.sin(3000 * T)), np.exp(-5 * T)),
    "3 % chattering on a slow sine": np.sin(2 * np.pi * T) + 0.06 * np.sign(np.sin(5000 * T)),
    "sine with 3 % noise": np.sin(2 * np.pi * T) + 0.03 * np.random.default_rng(0).standard_normal(T.size),
}


@pytest.mark.parametrize("name", SMOOTH)
def test_a_smooth_signal_is_a_line(name):
    fig = plot_signals(single({"y": SMOOTH[name]}), "y")
    assert envelopes(fig.axes[0]) == []
    assert len(data_lines(fig.axes[0])) == 1 and data_lines(fig.axes[0])[0].get_ydata().size == T.size


@pytest.mark.parametrize("name", CHATTERING)
def test_a_chattering_signal_is_an_envelope_with_its_mean(name):
    fig = plot_signals(single({"y": CHATTERING[name]}), "y")
    (env,) = envelopes(fig.axes[0])
    (mean,) = data_lines(fig.axes[0])
    assert 100 <= mean.get_ydata().size <= 1000  # one point per pixel column, not per sample
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["min–max", "mean"]
    assert env.get_alpha() < 1


def test_the_envelope_of_a_switching_signal_spans_it_and_its_mean_is_the_average():
    fig = plot_signals(single({"u": np.sign(np.sin(1000 * T))}), "u")
    (env,) = envelopes(fig.axes[0])
    (mean,) = data_lines(fig.axes[0])
    ys = np.concatenate([p.vertices[:, 1] for p in env.get_paths()])
    inner = (mean.get_xdata() > 0.05) & (mean.get_xdata() < 0.95)
    assert np.isclose(ys.max(), 1.0) and np.isclose(ys.min(), -1.0)
    assert np.max(np.abs(mean.get_ydata()[inner])) < 0.1  # the average of ±1 switching at 50 % duty


def test_a_super_twisting_control_with_a_noisy_sigma_is_an_envelope_and_a_clean_one_a_line():
    t, u_noisy = sta_loop(1e-3)
    _, u_clean = sta_loop(0.0)
    fig = plot_signals(single({"noisy": u_noisy, "clean": u_clean}, t=t), ["noisy", "clean"])
    assert len(envelopes(fig.axes[0])) == 1
    assert envelopes(fig.axes[1]) == []


def test_envelope_true_and_false_override_the_detection():
    r = single({"smooth": np.sin(2 * np.pi * T), "u": np.sign(np.sin(1000 * T))})
    fig = plot_signals(r, ["smooth", "u"], envelope=True)
    assert all(len(envelopes(ax)) == 1 for ax in fig.axes)
    (mean,) = data_lines(fig.axes[0])  # a smooth trace as an envelope is its pixel-column means
    np.testing.assert_allclose(mean.get_ydata(), np.sin(2 * np.pi * mean.get_xdata()), atol=5e-3)
    fig = plot_signals(r, ["smooth", "u"], envelope=False)
    assert not any(envelopes(ax) for ax in fig.axes)


# --------------------------------------------------------------------------- batches and wide signals
def test_a_few_runs_get_a_legend_by_the_swept_parameter_with_its_unit_and_status():
    H = np.array([2.0, 3.0, 4.5])
    r = batch({"plant.delta": np.stack([np.exp(-T / h) for h in H])},
              RunParams({"ctrl.k": 1.0}, {"plant.H": H}, 3), status=["ok", "ok", "diverged"],
              meta={"units": {"plant.H": "s"}})
    fig = plot_signals(r, "plant.delta")
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["plant.H = 2 s", "plant.H = 3 s",
                                                          "plant.H = 4.5 s (diverged)"]
    lines = data_lines(fig.axes[0])
    assert [ln.get_color() for ln in lines] == [h.get_color() for h in legend.legend_handles]
    for ln, h in zip(lines, H):
        np.testing.assert_array_equal(ln.get_ydata(), np.exp(-T / h))


def test_several_swept_parameters_label_every_one_unless_color_by_picks_one():
    params = [{"ctrl.alpha": a, "event.at": at, "g.k": 1.0} for a, at in [(2.5, 0.1), (5.0, 0.2)]]
    r = batch({"y": np.stack([T, 2 * T])}, params)  # params as a list of dicts (a result read from .npz)
    fig = plot_signals(r, "y")
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["ctrl.alpha = 2.5, event.at = 0.1",
                                                                  "ctrl.alpha = 5, event.at = 0.2"]
    fig = plot_signals(r, "y", color_by="event.at", units={"event.at": "s"})
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["event.at = 0.1 s", "event.at = 0.2 s"]
    with pytest.raises(ValueError, match=r"color_by='g.k' is not a parameter that varies.*\['ctrl.alpha', "
                                         r"'event.at'\]"):
        plot_signals(r, "y", color_by="g.k")


def test_many_runs_get_a_colour_scale_by_the_swept_parameter():
    k1 = np.linspace(3.0, 6.0, 20)
    r = batch({"ctrl.u": np.stack([k * np.exp(-5 * T) for k in k1]), "plant.y": np.stack([np.sin(k * T) for k in k1])},
              RunParams({}, {"ctrl.k1": k1}, 20), meta={"units": {"ctrl.k1": "N/m"}})
    fig = plot_signals(r, ["ctrl.u", "plant.y"])
    bar = colorbar_axes(fig, fig.axes[:2])
    assert bar.get_ylabel() == "ctrl.k1 [N/m]" and fig.legends == []
    cmap, norm = matplotlib.colormaps["viridis"], matplotlib.colors.Normalize(3.0, 6.0)
    for ax in fig.axes[:2]:
        lines = data_lines(ax)
        assert len(lines) == 20
        for ln, k in zip(lines, k1):
            np.testing.assert_allclose(matplotlib.colors.to_rgba(ln.get_color()), cmap(norm(k)))


def test_many_runs_with_several_swept_parameters_are_scaled_by_run_index():
    n = 12
    r = batch({"y": np.stack([i * T for i in range(n)])},
              RunParams({}, {"a.k": np.arange(n) * 1.0, "b.k": np.arange(n) ** 2.0}, n))
    fig = plot_signals(r, "y")
    assert colorbar_axes(fig, fig.axes[:1]).get_ylabel() == "run"
    with pytest.raises(ValueError, match="color_by='c.name' has values that are not numbers"):
        plot_signals(batch({"y": np.stack([T] * n)}, RunParams({}, {"c.name": np.array(list("abcdefghijkl"))}, n)),
                     "y", color_by="c.name")


def test_wide_signals_draw_one_labelled_line_per_component():
    y = np.stack([np.sin(2 * np.pi * T), np.cos(2 * np.pi * T), T], axis=-1)
    fig = plot_signals(single({"plant.y": y}), "plant.y")
    lines = data_lines(fig.axes[0])
    assert len(lines) == 3
    for i, ln in enumerate(lines):
        np.testing.assert_array_equal(ln.get_ydata(), y[:, i])
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["plant.y[0]", "plant.y[1]", "plant.y[2]"]
    # in a batch the runs keep their colours and the components get line styles
    yb = np.stack([y, 2 * y])
    fig = plot_signals(batch({"plant.y": yb}, RunParams({}, {"g.k": np.array([1.0, 2.0])}, 2)), "plant.y")
    lines = data_lines(fig.axes[0])
    assert [ln.get_color() for ln in lines] == ["C0"] * 3 + ["C1"] * 3
    assert [ln.get_linestyle() for ln in lines][:3] == ["-", "--", ":"]
    assert isinstance(fig.axes[0].get_legend().legend_handles[1], Line2D)


def test_runs_of_a_chattering_batch_are_envelopes_in_their_colours():
    r = batch({"u": np.stack([a * np.sign(np.sin(1000 * T)) + a for a in (1.0, 2.0)])},
              RunParams({}, {"ctrl.k": np.array([1.0, 2.0])}, 2))
    fig = plot_signals(r, "u")
    envs = envelopes(fig.axes[0])
    assert len(envs) == 2
    assert [matplotlib.colors.to_hex(e.get_facecolor()[0]) for e in envs] == [
        matplotlib.colors.to_hex(c) for c in ("C0", "C1")]
    means = [ln.get_ydata() for ln in data_lines(fig.axes[0])]
    assert np.allclose(np.median(means[0]), 1.0, atol=0.1) and np.allclose(np.median(means[1]), 2.0, atol=0.2)
