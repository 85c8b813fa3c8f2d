"""Power scenarios (MODELS.md §4) and the critical clearing time: bands, laws, robustness, the search itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slidingmode import Diagram, Event, Grid, SimConfig, simulate
from slidingmode.analysis import critical_clearing_time
from slidingmode.blocks import Constant, ConstantParams
from slidingmode.plants import SMIB3, SMIB3Params, smib3_equilibrium
from slidingmode.power import smib_thevenin
from slidingmode.scenarios import (
    ScenarioSpec,
    build_smib_cl,
    build_smib_fault,
    build_wscc9_classical,
    build_wscc9_fault,
    get_scenario,
    run_scenario,
)

POWER = ["smib-cl", "smib-fault", "wscc9-fault", "wscc9-fault-noise", "wscc9-classical", "ieee39-fault",
         "ieee39-classical"]


# -- MODELS.md §4 bands on the full grids ------------------------------------------------------------------------

#: per scenario and case, checks that must be present (the MODELS.md numbers, not only the general laws)
REQUIRED = {
    "smib-cl": {"hosm": {"undershoot min δ", "settling time (reference)", "last 2 s max |δ − δ*|"},
                "hosm-fast": {"last 2 s max |δ − δ*|"}},
    "smib-fault": {"hosm": {"first swing max δ", "back-swing min δ", "max |ω − ω_s|", "post-fault mean E_fd (last 2 s)",
                            "post-fault E'_q (end)", "settling time (reference)"},
                   "hosm-slow": {"Ts = 10 ms: last 2 s max |δ − δ*|"},
                   "open-loop": {"open loop: first swing max δ", "open loop: min δ over 5-10 s"}},
    "wscc9-fault": {"hosm": {"peak δ2 − δ1", "last settling time |δ_i − δ_i*| < 0.01", "min E_fd", "max E_fd",
                             "last 2 s max |δ1 − δ1*|", "post-fault E'_q2 (end)"},
                    "hosm-fast": {"Ts = 0.1 ms: last 2 s max |δ_i − δ_i*|"},
                    "hosm-a10": {"alpha 10: peak δ2 − δ1", "alpha 10: last settling time"},
                    "hosm-a2": {"alpha 2: last 2 s max |δ_i − δ_i*|"},
                    "open-loop": {"open loop: pole slip (separation > 180°) at", "open loop: E'_q2 at clearing"},
                    "avr-pss": {"AVR+PSS: max rotor-angle separation"}},
    "wscc9-fault-noise": {"hosm": {"noise: peak δ2 − δ1", "noise: last 2 s max |δ_i − δ_i*|"}},
    "wscc9-classical": {"open-loop": {"peak δ2 − δ1", "peak δ3 − δ1", "post-fault energy balance (range)"}},
    # the 39-bus scenarios: physics and the project's own reference values (issue 21 part 3)
    "ieee39-fault": {"hosm": {"max rotor-angle separation", "first-swing max separation", "max |E_fd − E_fd*|",
                              "HOSM: last 2 s max |δ_i − δ_i*|",
                              "HOSM: residual swing, separation's peak-to-peak over the last 2 s"},
                     "open-loop": {"open loop: pole slip (separation > 180°) at"},
                     "avr-pss": {"max rotor-angle separation", "E_fd within the exciter ceiling: max",
                                 "AVR+PSS damping: separation's peak-to-peak over the last 2 s"}},
    "ieee39-classical": {"open-loop": {"cross-check: max |δ − δ_SciPy|", "first-swing max separation",
                                       "post-fault energy balance (range)"}},
}


@pytest.mark.full  # the registered full grid: `pytest -m 'not full'` leaves it out
@pytest.mark.parametrize("name", POWER)
def test_scenario_reproduces_the_models_bands(name):
    sr = run_scenario(name)
    assert sr.passed, {c: {k: (v.value, v.band) for k, v in ch.items() if not v} for c, ch in sr.checks.items()}
    for case, names in REQUIRED[name].items():
        assert names <= set(sr.checks[case]), (case, sorted(sr.checks[case]))
    # every case records the rotor angles as one signal, one column per machine in the data's order
    for res in sr.results.values():
        d = res["plant.delta"]
        n = 1 if d.ndim == 1 else d.shape[1]
        if n > 1:
            for i in range(n):
                np.testing.assert_array_equal(d[:, i], res[f"plant.x.delta{i + 1}"])
        else:
            np.testing.assert_array_equal(d, res["plant.x.delta"])


def test_checks_follow_the_parameters():
    """A run with parameters MODELS.md gives no numbers for is checked by the laws only (and passes them)."""
    sr = run_scenario("wscc9-fault", {"alpha": 7.0}, cases=["hosm"], quick=True)
    assert set(sr.checks["hosm"]) == {"max |E_fd − E_fd*|"}
    assert sr.checks["hosm"]["max |E_fd − E_fd*|"].hi == pytest.approx(7.0)
    assert sr.passed


def test_excitation_is_decentralized_one_subsystem_per_machine():
    d, x0 = build_wscc9_fault()
    assert sorted(d.subsystems) == ["exc1", "exc2", "exc3"]
    for i in range(3):  # each differentiator reads only its own machine's σ_i
        assert str(d.connections[(f"exc{i + 1}.diff", "f")]) == f"sigma.y[{i}:{i + 1}]"
        assert str(d.connections[("cmd", f"u{i}")]) == f"exc{i + 1}.ctrl.u[0:1]"
    assert d.params["exc2.ctrl.direction"] == -1.0 and d.params["exc3.diff.L"] == 500.0
    assert [e.name for e in d.events] == ["fault", "clear"]
    assert d.params["clear.at"] == pytest.approx(1.083)


def test_differentiators_converge_in_finite_time_to_the_sampling_accuracy():
    """RED n = 2 on σ = δ − δ*: after a finite transient z_1, z_2 follow σ̇, σ̈ to μ_i L τ^(3−i) (MODELS.md §2.2)."""
    d, x0 = build_smib_cl()
    Ts = 1e-3
    res = simulate(d, x0, grid=Grid(dt=1e-4, T=3.0), config=SimConfig(decimation=10))
    plant = d.blocks["plant"]
    p = plant.kernel_params()
    states = np.array([res[f"plant.x.{s}"] for s in plant.states]).T
    efd = res["cmd.y"]
    acc = np.empty(len(res.time))
    for k, (x, u) in enumerate(zip(states, efd)):
        dx = np.zeros(6)
        plant.deriv(0.0, x, np.array([u]), p, dx)
        acc[k] = dx[1]
    z = res["exc.diff.z"]  # (t, 3), each the prediction for the next sample (euler, MODELS.md §1)
    err1 = np.abs(z[:-1, 1] - (states[1:, 1] - 377.0))
    err2 = np.abs(z[:-1, 2] - acc[1:])
    t = res.time[:-1]
    L = 200.0
    assert err1[t < 0.02].max() > 0.1 and err2[t < 0.02].max() > 10.0  # far off at first (z = (σ(0), 0, 0))
    # then within the sampling law (μ ≈ 7.3 and 4.3 for n = 2, MODELS.md §2.2), with margin 3 for the
    # plant's own sub-transient dynamics
    late = t >= 0.5
    assert err1[late].max() < 3 * 7.3 * L * Ts**2, err1[late].max()
    assert err2[late].max() < 3 * 4.3 * L * Ts, err2[late].max()


def _inertia_batch(build, H_scale, T=8.0, **kw):
    d, x0 = build(**kw)
    P = d.params.with_values({"plant.H": 3.542 * np.asarray(H_scale)})
    res = simulate(d, x0, grid=Grid(dt=1e-4, T=T), params=P, config=SimConfig(record=["plant.delta"], decimation=10))
    assert np.all(res.status == "ok")
    return res.time, np.abs(res["plant.delta"] - 0.744)


def test_smib_hosm_is_robust_to_inertia_errors_of_20_percent():
    """The output-feedback loop knows nothing of H: ±20 % in the plant's inertia changes little (a batch)."""
    scale = [0.8, 0.9, 1.1, 1.2]
    t, e = _inertia_batch(build_smib_cl, scale)
    assert np.all(e[:, t >= 1.5].max(axis=1) < 0.01)  # settled (nominal: after 0.97 s)
    assert np.all(e[:, t >= 6.0].max(axis=1) < 5e4 * 1e-9 + 1e-7)  # to the τ³ accuracy at Ts = 1 ms
    # through the fault the differentiator bound must cover the lighter rotor's larger |d³σ/dt³|: with L = 400
    t, e = _inertia_batch(build_smib_fault, scale, L=400.0)
    assert np.all(e[:, t >= 5.0].max(axis=1) < 0.01)
    # ... while the chapter's L = 200 has no margin: at 80 % inertia the loop loses synchronism (L >= C + α K_M
    # of eq. 18.20 is violated), where the open loop survives
    t, e = _inertia_batch(build_smib_fault, [0.8], T=6.0)
    assert e.max() > np.pi
    t, e = _inertia_batch(build_smib_fault, [0.8], T=6.0, controller="open-loop")
    assert e.max() < 1.0


def test_build_parameters_are_validated():
    with pytest.raises(ValueError, match=r"build_smib_cl: controller='pid' must be one of"):
        build_smib_cl(controller="pid")
    with pytest.raises(ValueError, match=r"build_smib_fault: clear_after=-0.1 \[s\] must be a finite number >= 0"):
        build_smib_fault(clear_after=-0.1)
    with pytest.raises(ValueError, match=r"build_wscc9_fault: equilibrium='x' must be 'chapter' or 'power-flow'"):
        build_wscc9_fault(equilibrium="x")
    with pytest.raises(ValueError, match=r"no in-service branch 5-9"):
        build_wscc9_classical(trip_line="5-9")
    with pytest.raises(ValueError, match=r"efd_limits=\(3.0, 1.0\) \[pu\] must be finite with E_min < E_max"):
        build_smib_cl(efd_limits=(3.0, 1.0))
    with pytest.raises(ValueError, match=r"build_wscc9_classical: angle_reference='G4' must be one of \['absolute', "
                                         r"'coi', 'G1', 'G2', 'G3'\]"):
        build_wscc9_classical(angle_reference="G4")
    with pytest.raises(ValueError, match=r"build_wscc9_fault: fault_bus='7' must be a bus number \(int\) of case "
                                         r"'wscc9', 1..9"):
        build_wscc9_fault(fault_bus="7")


@pytest.mark.parametrize("reference, label", [("coi", "δ_i − δ_COI [rad]"), ("G2", "δ_i − δ_2 [rad]"),
                                              ("absolute", "δ_i [rad]")])
def test_multi_machine_figures_draw_angles_against_the_chosen_reference(reference, label):
    """Issue 21 part 4: the stable classical case no longer reads as a runaway in the centre-of-inertia frame."""
    import matplotlib.pyplot as plt

    sr = run_scenario("wscc9-classical", {"angle_reference": reference})
    fig = sr.figure()
    try:
        axes = np.array(fig.axes[:6]).reshape(2, 3)
        assert axes[0, 0].get_ylabel() == label
        drawn = np.array([ax.lines[0].get_ydata() for ax in axes[0]])  # (3, t) δ rows
        speeds = np.array([ax.lines[0].get_ydata() for ax in axes[1]])
    finally:
        plt.close(fig)
    res = sr["open-loop"]
    d = res["plant.delta"].T
    H = np.asarray(res.params[0]["plant.H"])
    if reference == "absolute":
        np.testing.assert_array_equal(drawn, d)
        assert d[:, -1].min() > 10.0  # the whole system speeds up after the fault: absolute angles ramp
    else:
        coi = H @ d / H.sum() if reference == "coi" else d[1]
        np.testing.assert_allclose(drawn, d - coi, atol=1e-12)
        assert np.ptp(drawn, axis=1).max() < 1.5  # a bounded swing, not a ramp
        if reference == "coi":
            np.testing.assert_allclose(H @ drawn, 0.0, atol=1e-9)
            np.testing.assert_allclose(H @ speeds, 0.0, atol=1e-9)
        else:
            np.testing.assert_array_equal(drawn[1], 0.0)


def test_ceiling_and_exciter_lag_blocks_sit_in_the_loop():
    d, x0 = build_wscc9_fault(efd_limits=(-2.0, 4.0), exciter_lag=0.02, Ts=1e-3)
    assert str(d.connections[("plant", "Efd")]) == "field.Efd[0:3]"
    assert str(d.connections[("field", "u")]) == "lag.Efd[0:3]"
    res = simulate(d, x0, grid=Grid(dt=1e-4, T=1.5), config=SimConfig(decimation=10))
    assert res.ok and res["field.Efd"].min() >= -2.0 and res["field.Efd"].max() <= 4.0
    assert res["cmd.y"].max() > 4.0  # the command exceeds the ceiling, the field voltage does not


# -- critical clearing time -----------------------------------------------------------------------------------------

def test_cct_search_is_consistent_across_tolerances():
    results = [critical_clearing_time("wscc9-classical", tol=tol) for tol in (1e-2, 1e-3, 1e-4)]
    for r, tol in zip(results, (1e-2, 1e-3, 1e-4)):
        s, u = r.bracket
        assert 0 < u - s <= tol + 1e-12 and r.cct == s
        assert r.runs == len(r.durations) and r.rounds >= 1
        assert np.all(r.durations[r.stable] < u) and np.all(r.durations[~r.stable] > s)
    # monotone in the tolerance: every duration found stable lies below every one found unstable, across searches
    stable = np.concatenate([r.durations[r.stable] for r in results])
    unstable = np.concatenate([r.durations[~r.stable] for r in results])
    assert stable.max() < unstable.min()
    ccts = [r.cct for r in results]
    assert ccts == sorted(ccts) and ccts[-1] - ccts[0] <= 1e-2
    assert 0.15 < ccts[-1] < 0.17  # A&F's 5-cycle (0.083 s) clearing is well inside


def _classical_smib_spec():
    """A classical SMIB (one-axis with constant E'_q: T'_do huge, X_d ≈ X'_d, X_q = X'_d) through §3.3's fault."""
    P = SMIB3Params(T_do=1e9, X_d=0.4245 + 1e-9)

    def build(*, t_fault: float = 0.5, clear_after: float = 0.1):
        plant = SMIB3("plant", P, saliency=False)
        x, efd = smib3_equilibrium(plant.params, delta=0.744, saliency=False)
        ev = [Event(n, at=t, set={f"plant.{k}": v for k, v in smib_thevenin(s).as_params().items()})
              for n, t, s in (("fault", t_fault, "fault"), ("clear", t_fault + clear_after, "postfault"))]
        return Diagram([plant, Constant("efd", ConstantParams(value=[efd]))], connect={"plant.Efd": "efd.y"},
                       events=ev), {"plant": x}

    return ScenarioSpec(id="t-classical-smib@v1", title="classical SMIB", figure="-", equations=(), build=build,
                        cases={"open-loop": {}}, draw=lambda r, spec: None, checks=lambda r: [],
                        grid=Grid(dt=1e-4, T=3.0), quick_grid=Grid(dt=1e-4, T=1.0)), P


def test_cct_agrees_with_the_equal_area_criterion():
    spec, P = _classical_smib_spec()
    x, _ = smib3_equilibrium(P, delta=0.744, saliency=False)
    E, d0, Pm = x[2], 0.744, P.T_M
    Pmax3 = E * 1.0 / (P.X_dp + 0.92)  # post-fault: line 2 tripped, X = X'_d + 0.47 + 0.45
    d_max = math.pi - math.asin(Pm / Pmax3)
    d_cr = math.acos((Pm * (d_max - d0) + Pmax3 * math.cos(d_max)) / Pmax3)  # the fault transfers no power
    t_cr = math.sqrt(4 * P.H * (d_cr - d0) / (P.omega_s * Pm))
    r = critical_clearing_time(spec, tol=1e-4, horizon=4.0)
    assert r.bracket[0] <= t_cr + 1e-4 and r.bracket[1] >= t_cr - 1e-4, (r, t_cr)


def test_cct_refuses_what_it_cannot_search():
    with pytest.raises(ValueError, match=r"tol=1e-05 s is below the grid step dt=0.0001 s"):
        critical_clearing_time("wscc9-classical", tol=1e-5)
    with pytest.raises(ValueError, match=r"has no build parameter 't_fault'"):
        critical_clearing_time(get_scenario("smib3-cl"))
    with pytest.raises(ValueError, match=r"need 0 <= lo < hi <= horizon"):
        critical_clearing_time("wscc9-classical", lo=0.3, hi=0.2)


def test_reference_bands_never_judge_a_run_with_block_parameters_set_by_path():
    """Issue 19/20: `--set exc1.ctrl.alpha=8` left the build's alpha = 5, so the [ref] bands for alpha = 5 judged
    an alpha = 8 run; now they are left out, and the run says why."""
    from slidingmode.scenarios import run_scenario

    plain = run_scenario("wscc9-fault", cases=["hosm"], quick=True)
    assert any("[ref]" in c.note for c in plain.checks["hosm"].values())
    sr = run_scenario("wscc9-fault", {"exc1.ctrl.alpha": 8.0}, cases=["hosm"], quick=True)
    assert not any("[ref]" in c.note for c in sr.checks["hosm"].values())
    why = sr.summary()["cases"]["hosm"]["skipped"]["reference values ([ref] bands)"]
    assert "exc1.ctrl.alpha=8.0" in why
    assert sr.checks["hosm"]  # the laws (E_fd bound, synchronism) still judge it
