"""The IEEE 39-bus (New England) 10-machine system shipped as package data (issue 21, parts 1-2).

``load_case("ieee39")`` reads src/slidingmode/data/ieee39.json, the variant ANDES 2.0.0 bundles (its ``sources``
list the differences from MATPOWER's case39). The file stores ANDES's power-flow solution in bus VM/VA and the
slack's P and every machine's Q in gen PG/QG, which the tests below reproduce; the dynamic checks are physics
(an equilibrium that stays put, electromechanical modes from the eigenvalues of the swing equations' Jacobian).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.plants import classical_model
from slidingmode.power import (
    MACHINE_FIELDS,
    electrical_power,
    internal_emfs,
    load_case,
    power_flow,
    reduced_admittance,
)

BR_TAP, BS, VM, VA, PG, QG = 8, 5, 7, 8, 1, 2


@pytest.fixture(scope="module")
def ieee39():
    case = load_case("ieee39")
    return case, power_flow(case)


def test_the_case_is_the_bundled_variant_with_its_taps_shunts_and_ten_machines(ieee39):
    case, _ = ieee39
    assert (case.n_bus, case.branch.shape[0], case.n_machines) == (39, 46, 10)
    taps = case.branch[case.branch[:, BR_TAP] != 0]
    assert taps.shape[0] == 12  # the 12 transformers, 23-36 at ratio 1.0 included
    np.testing.assert_allclose(sorted(taps[:, BR_TAP]), sorted([1.025, 0.9, 1.07, 1.006, 1.006, 1.06, 1.07, 1.009,
                                                                1.025, 1.0, 1.025, 1.025]))
    shunts = {int(b[0]): b[BS] for b in case.bus if b[BS] != 0}
    assert shunts == {4: 100.0, 5: 200.0}
    assert case.gen[case.gen_rows, 0].astype(int).tolist() == list(range(30, 40))
    assert case.machines.names[9] == "G10 (bus 39)" and case.bus[case.bus_position(39), 1] == 3  # G10 is the slack
    assert "ANDES" in case.source and "case39" in case.source  # provenance and the differences travel along
    for f in MACHINE_FIELDS:  # one schema: every field read, one value per machine
        assert getattr(case.machines, f.name).shape == (10,)


def test_power_flow_reproduces_the_stored_solution(ieee39):
    case, pf = ieee39
    assert pf.mismatch < 1e-10
    # measured: max |dV| = 1.73e-7 pu, max |dθ| = 1.40e-5 deg (the file: ANDES adds 1e-8 to r and x)
    assert np.max(np.abs(pf.vm - case.bus[:, VM])) < 1e-6
    assert np.max(np.abs(np.degrees(pf.va) - case.bus[:, VA])) < 1e-4
    pv = case.gen[:, PG][:9] / case.base_MVA
    np.testing.assert_allclose(pf.S_gen.real[:9], pv, atol=1e-12)  # PV set points met exactly
    # the slack's P and all Q as stored (measured: 5.7e-6 pu)
    np.testing.assert_allclose(pf.S_gen.real[9], case.gen[9, PG] / case.base_MVA, atol=2e-5)
    np.testing.assert_allclose(pf.S_gen.imag, case.gen[:, QG] / case.base_MVA, atol=2e-5)


@pytest.mark.parametrize("change", ["taps", "shunts"])
def test_the_taps_and_shunts_are_read(ieee39, change):
    """Without its taps (or shunts) the network no longer has the stored solution: the loader really uses them."""
    case, pf = ieee39
    bus, branch = np.array(case.bus), np.array(case.branch)
    if change == "taps":
        branch[:, BR_TAP] = 0.0
    else:
        bus[:, BS] = 0.0
    other = power_flow(dataclasses.replace(case, bus=bus, branch=branch))
    assert np.max(np.abs(other.vm - pf.vm)) > 5e-3


def test_the_reduced_network_carries_the_power_flow(ieee39):
    case, pf = ieee39
    Y = reduced_admittance(pf)
    np.testing.assert_allclose(Y, Y.T, atol=1e-10)  # taps without phase shift keep it symmetric
    E = internal_emfs(pf)
    np.testing.assert_allclose(electrical_power(Y, np.angle(E), np.abs(E)), pf.S_gen.real, atol=1e-10)


def test_classical_equilibrium_stays_put_for_20_s(ieee39):
    case, pf = ieee39
    plant, x = classical_model(case, pf=pf)
    dx = np.zeros(x.size)
    plant.deriv(0.0, x, np.zeros(0), plant.kernel_params(), dx)
    assert np.max(np.abs(dx)) < 1e-12  # measured: 1.1e-14 (P_m := P_e(x*) to round-off)
    res = simulate(Diagram([plant], connect={}), {"plant": x}, grid=Grid(dt=1e-3, T=20.0),
                   config=SimConfig(record=["plant.delta", "plant.omega"], decimation=100))
    assert res.ok
    drift = np.max(np.abs(res["plant.delta"] - x[:10]))
    speed = np.max(np.abs(res["plant.omega"] - case.omega_s))
    # measured: 0 rad and 0 rad/s (accelerations of 1e-14 rad/s² stay below the ulp of ω ≈ 377 rad/s)
    assert drift < 1e-9 and speed < 1e-10, (drift, speed)


def _jacobian(plant, x, h=1e-6):
    p = plant.kernel_params()

    def f(z):
        dx = np.zeros(z.size)
        plant.deriv(0.0, z, np.zeros(0), p, dx)
        return dx

    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h * max(1.0, abs(x[k]))
        cols.append((f(x + e) - f(x - e)) / (2 * e[k]))
    return np.array(cols).T


#: Electromechanical modes of the classical 39-bus model at its power-flow equilibrium [Hz], measured by
#: test_linearized_classical_modes_lie_in_the_electromechanical_band (the project's own values, not a published
#: table: this case's inertias are ANDES's, not Pai's; see the file's sources)
MODES_HZ = (0.6127, 0.9036, 1.0531, 1.1641, 1.2799, 1.3848, 1.4505, 1.5245, 1.5328)


def test_linearized_classical_modes_lie_in_the_electromechanical_band(ieee39):
    case, pf = ieee39
    plant, x = classical_model(case, pf=pf)
    n = plant.n
    lam = np.linalg.eigvals(_jacobian(plant, x))
    zero = np.abs(lam) < 1e-4  # the angle-reference pair (only differences matter; a Jordan block, so the
    assert np.sum(zero) == 2   # finite-difference round-off splits it to about ±3e-5)
    assert np.max(np.abs(lam[~zero].real)) < 1e-9  # D = 0: the oscillatory modes are undamped
    f = np.sort(lam.imag[lam.imag > 1e-3]) / (2 * np.pi)
    assert f.size == n - 1 == 9
    assert np.all((f > 0.5) & (f < 2.0)), f
    # the same modes analytically: ω_k² are the eigenvalues of M⁻¹ K, K_ij = ∂P_e,i/∂δ_j at δ*
    P, d = plant.params, x[:n]
    a = d[:, None] - d[None, :]
    K = -P.E[:, None] * P.E[None, :] * (P.B * np.cos(a) - P.G * np.sin(a))
    np.fill_diagonal(K, 0.0)
    np.fill_diagonal(K, -K.sum(axis=1))
    w2 = np.sort(np.linalg.eigvals(K * (P.omega_s / (2 * P.H))[:, None]).real)
    np.testing.assert_allclose(np.sqrt(w2[1:]) / (2 * np.pi), f, rtol=1e-6)
    assert abs(w2[0]) < 1e-9
    np.testing.assert_allclose(f, MODES_HZ, atol=6e-5)


def test_one_axis_model_is_at_rest_and_its_modes_are_lightly_damped(ieee39):
    """The one-axis model (eq. 18.17) of the 39-bus system at constant E_fd*: an exact equilibrium whose 9
    electromechanical modes keep the classical frequencies and decay slowly (flux-decay damping only)."""
    from slidingmode.plants import one_axis_model

    case, pf = ieee39
    plant, x, efd = one_axis_model(case, pf=pf)
    p = plant.kernel_params()

    def f(z):
        dx = np.zeros(z.size)
        plant.deriv(0.0, z, efd, p, dx)
        return dx

    assert np.max(np.abs(f(x))) < 1e-12 and np.all(efd > 0)  # measured 1.7e-14
    h = 1e-6 * np.maximum(1.0, np.abs(x))
    J = np.array([(f(x + e) - f(x - e)) / (2 * h[k]) for k, e in enumerate(np.diag(h))]).T
    lam = np.linalg.eigvals(J)
    assert np.sum(np.abs(lam) < 1e-4) == 2  # the angle-reference pair
    osc = np.array(sorted(lam[lam.imag > 1e-3], key=lambda z: z.imag))
    assert osc.size == 9
    np.testing.assert_allclose(osc.imag / (2 * np.pi), MODES_HZ, atol=2e-3)  # measured within 1e-3 Hz
    assert np.all(osc.real < 0) and np.all(osc.real > -0.2)  # measured -0.011 .. -0.083 1/s


# -- issue 21 part 3: one network-generic builder ------------------------------------------------------------------

def test_the_network_scenarios_are_instances_of_one_builder():
    import inspect

    from slidingmode.scenarios import (
        build_ieee39_classical,
        build_ieee39_fault,
        build_network_fault,
        build_wscc9_classical,
        build_wscc9_fault,
        build_wscc9_fault_noise,
    )

    base = inspect.signature(build_network_fault).parameters
    assert "_name" not in base and {"case", "model", "controller", "fault_bus", "trip_line", "noise"} <= set(base)
    for b in (build_wscc9_fault, build_wscc9_fault_noise, build_wscc9_classical, build_ieee39_fault,
              build_ieee39_classical):
        assert list(inspect.signature(b).parameters) == list(base)
    sig = inspect.signature(build_ieee39_fault).parameters
    assert (sig["case"].default, sig["fault_bus"].default, sig["trip_line"].default) == ("ieee39", 16, "16-17")
    # an instance is the generic builder with its defaults: the same diagram, state and networks
    for inst, kw in ((build_wscc9_fault, dict(case="wscc9", equilibrium="chapter")),
                     (build_ieee39_classical, dict(case="ieee39", model="classical", controller="open-loop",
                                                   fault_bus=16, trip_line="16-17", t_fault=0.0, clear_after=0.1))):
        (d1, x1), (d2, x2) = inst(), build_network_fault(**kw)
        assert sorted(d1.blocks) == sorted(d2.blocks)
        np.testing.assert_array_equal(x1["plant"], x2["plant"])
        for e1, e2 in zip(d1.events, d2.events):
            assert e1.at == e2.at
            np.testing.assert_array_equal(e1.set["plant.G"], e2.set["plant.G"])


def test_the_39_bus_builder_starts_from_its_own_equilibrium_with_one_loop_per_machine(ieee39):
    from slidingmode.scenarios import build_ieee39_fault

    case, pf = ieee39
    d, x0 = build_ieee39_fault()
    assert sorted(d.subsystems) == sorted(f"exc{i}" for i in range(1, 11))
    plant = d.blocks["plant"]
    dx = np.zeros(x0["plant"].size)
    efd = np.array([d.blocks[f"exc{i}.ctrl"].params.u_ff for i in range(1, 11)])
    plant.deriv(0.0, x0["plant"], efd, plant.kernel_params(), dx)
    assert np.max(np.abs(dx)) < 1e-12
    np.testing.assert_allclose(x0["plant"][:10], np.angle(internal_emfs(pf)), atol=1e-12)


def test_network_builder_refusals_name_the_parameter():
    from slidingmode.scenarios import build_ieee39_fault, build_network_fault

    with pytest.raises(ValueError, match=r"build_ieee39_fault: trip_line='2-30' islands the network: parts .*\{30\}"
                                         r".*generators at buses .*30"):
        build_ieee39_fault(trip_line="2-30")
    with pytest.raises(ValueError, match=r"build_network_fault: case='ieee14' must be one of the shipped cases"):
        build_network_fault(case="ieee14")
    with pytest.raises(ValueError, match=r"build_ieee39_fault: .*no bus 40; buses are"):
        build_ieee39_fault(fault_bus=40)
    with pytest.raises(ValueError, match=r"build_ieee39_fault: fault_bus=16.0 must be a bus number \(int\) of case "
                                         r"'ieee39', 1..39"):
        build_ieee39_fault(fault_bus=16.0)
    with pytest.raises(ValueError, match=r"model='classical' has no excitation input: it takes controller="
                                         r"'open-loop'"):
        build_network_fault(model="classical")
    with pytest.raises(ValueError, match=r"build_ieee39_fault: equilibrium='chapter' is the WSCC 9-bus chapter's EP1"):
        build_ieee39_fault(equilibrium="chapter")
    with pytest.raises(ValueError, match=r"build_ieee39_fault: model='two-axis' must be one of \['one-axis', "
                                         r"'classical'\]"):
        build_ieee39_fault(model="two-axis")


def test_the_39_bus_figure_shows_ten_machines_per_case_with_the_fault_marked():
    import matplotlib.pyplot as plt

    from slidingmode.scenarios import run_scenario

    sr = run_scenario("ieee39-classical", quick=True)
    fig = sr.figure()
    try:
        ax = fig.axes[0]
        assert ax.get_ylabel() == "δ_i − δ_COI [deg]" and fig.axes[1].get_ylabel() == "f_i − f_0 [Hz]"
        assert len([ln for ln in ax.lines if ln.get_label().startswith("G")]) == 10
        marks = [ln.get_xdata()[0] for ln in ax.lines if ln.get_linestyle() == ":"]
        assert marks == pytest.approx([0.0, 0.1])
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert labels == [f"G{i}" for i in range(1, 11)]
        res = sr["open-loop"]
        H = np.asarray(res.params[0]["plant.H"])
        drawn = np.array([ln.get_ydata() for ln in ax.lines[:10]])
        np.testing.assert_allclose(H @ drawn, 0.0, atol=1e-8)  # centre-of-inertia frame, in degrees
    finally:
        plt.close(fig)
