"""The network layer (MODELS.md §3.3, §3.5): power flow, internal nodes, faults, trips and Kron reduction."""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode.power import (
    MachineTable,
    PowerCase,
    classical_equilibrium,
    electrical_power,
    fault_sequence,
    internal_emfs,
    kron_reduce,
    load_admittances,
    load_case,
    one_axis_equilibrium,
    power_flow,
    reduced_admittance,
    smib_thevenin,
)

# Reference results for the package's own case data (``load_case("wscc9")`` reads src/slidingmode/data/wscc9.json,
# which holds the network and machines only, no results), copied from the project's reference record of the WSCC
# 9-bus system so that these checks always run: the power flow (ANDES 2.0.0 on A&F's data, 4 decimals in V, 3 in θ),
# the internal EMFs (A&F Example 2.6 to its 4 decimals), the load admittances (A&F Table 2.6), the reduced matrices
# of A&F Table 2.7 (3 decimals) and the full-removal postfault matrix of MODELS.md §3.5 (4 decimals).
REF = {
    "network": {
        "powerflow_V": [1.04, 1.025, 1.025, 1.0258, 0.9956, 1.0127, 1.0258, 1.0159, 1.0324],
        "powerflow_theta_deg": [0.0, 9.28, 4.665, -2.217, -3.989, -3.687, 3.72, 0.728, 1.967],
        "load_admittance_constZ": {"value": {"5": [1.261, -0.5044], "6": [0.8776, -0.2925], "8": [0.969, -0.3391]}},
    },
    "equilibrium": {"own_full_precision": {"delta_rad": [0.039648, 0.344381, 0.229797],
                                           "Eq_prime": [1.056642, 1.050201, 1.016966]}},
    "reduced_Y_internal_nodes": {
        "prefault": {"AF_table_2_7": {
            "G": [[0.846, 0.287, 0.21], [0.287, 0.42, 0.213], [0.21, 0.213, 0.277]],
            "B": [[-2.988, 1.513, 1.226], [1.513, -2.724, 1.088], [1.226, 1.088, -2.368]]}},
        "fault_bus7": {"AF_table_2_7": {
            "G": [[0.657, 0.0, 0.07], [0.0, 0.0, 0.0], [0.07, 0.0, 0.174]],
            "B": [[-3.816, 0.0, 0.631], [0.0, -5.486, 0.0], [0.631, 0.0, -2.796]]}},
        "postfault_line57_removed": {
            "AF_table_2_7": {
                "G": [[1.181, 0.138, 0.191], [0.138, 0.389, 0.199], [0.191, 0.199, 0.273]],
                "B": [[-2.229, 0.726, 1.079], [0.726, -1.953, 1.229], [1.079, 1.229, -2.342]]},
            "own_computed_full_removal": {
                "G": [[1.1386, 0.129, 0.1824], [0.129, 0.3744, 0.1921], [0.1824, 0.1921, 0.2691]],
                "B": [[-2.2966, 0.7063, 1.0637], [0.7063, -2.0151, 1.2067], [1.0637, 1.2067, -2.3516]]}},
    },
}


@pytest.fixture(scope="module")
def wscc9():
    case = load_case("wscc9")
    return case, power_flow(case)


def _Y(entry):
    return np.array(entry["G"]) + 1j * np.array(entry["B"])


def test_power_flow_reproduces_the_published_9_bus_solution(wscc9):
    case, pf = wscc9
    net = REF["network"]
    np.testing.assert_allclose(pf.vm, net["powerflow_V"], atol=6e-5)  # published to 4 decimals
    np.testing.assert_allclose(np.degrees(pf.va), net["powerflow_theta_deg"], atol=6e-3)  # 3 decimals
    assert abs(pf.S_gen[0].real - 0.71641) < 1e-5 and pf.mismatch < 1e-10
    np.testing.assert_allclose(pf.S_gen.real[1:], [1.63, 0.85], atol=1e-12)  # the PV set points are met


def test_internal_emfs_and_load_admittances(wscc9):
    _, pf = wscc9
    E = internal_emfs(pf)
    own = REF["equilibrium"]["own_full_precision"]
    np.testing.assert_allclose(np.abs(E), own["Eq_prime"], atol=1e-6)
    np.testing.assert_allclose(np.angle(E), own["delta_rad"], atol=1e-6)
    y = load_admittances(pf)
    for bus, (g, b) in REF["network"]["load_admittance_constZ"]["value"].items():
        assert abs(y[int(bus) - 1] - (g + 1j * b)) < 1e-4, bus
    assert np.all(y[[0, 1, 2, 3, 6, 8]] == 0)


def test_reduced_matrices_reproduce_anderson_fouad_within_1e_3(wscc9):
    _, pf = wscc9
    red = REF["reduced_Y_internal_nodes"]
    seq = fault_sequence(pf, fault_bus=7, trip_line="5-7")
    assert np.max(np.abs(seq.prefault - _Y(red["prefault"]["AF_table_2_7"]))) < 1e-3
    assert np.max(np.abs(seq.fault - _Y(red["fault_bus7"]["AF_table_2_7"]))) < 1e-3
    # A&F's printed post-fault table keeps line 5-7's charging ('AF'); a breaker removes all of it ('full')
    af = reduced_admittance(pf, trip="5-7", trip_mode="AF")
    assert np.max(np.abs(af - _Y(red["postfault_line57_removed"]["AF_table_2_7"]))) < 1e-3
    full = _Y(red["postfault_line57_removed"]["own_computed_full_removal"])
    assert np.max(np.abs(seq.postfault - full)) < 6e-5  # MODELS.md's 4-decimal values
    assert np.max(np.abs(seq.postfault - af)) > 0.05  # the two conventions really differ
    for Y in (seq.prefault, seq.fault, seq.postfault, af):
        np.testing.assert_allclose(Y, Y.T, atol=1e-13)
    # a bolted fault at G2's terminal-side bus 7 decouples G2 completely (its row is only 1/(jX'_d) in series
    # with T2 to ground)
    np.testing.assert_allclose(seq.fault[1, [0, 2]], 0.0, atol=1e-14)
    assert abs(seq.fault[1, 1] - 1.0 / (1j * (0.1198 + 0.0625))) < 1e-12


def _own_augmented(case, pf):
    """An independent construction of the 12-node network from the raw branch list (no PYPOWER)."""
    nb, ng = case.n_bus, case.n_machines
    Y = np.zeros((nb + ng, nb + ng), dtype=complex)
    for f, t, r, x, b, *_ in case.branch:
        i, j = int(f) - 1, int(t) - 1
        ys = 1.0 / (r + 1j * x)
        Y[i, i] += ys + 0.5j * b
        Y[j, j] += ys + 0.5j * b
        Y[i, j] -= ys
        Y[j, i] -= ys
    V = pf.V
    for k in range(nb):
        Y[k, k] += (case.bus[k, 2] - 1j * case.bus[k, 3]) / 100.0 / abs(V[k]) ** 2
    for g in range(ng):
        y = 1.0 / (1j * case.machines.X_dp[g])
        a, b = nb + g, int(case.gen[g, 0]) - 1
        Y[a, a] += y
        Y[b, b] += y
        Y[a, b] -= y
        Y[b, a] -= y
    return Y


def test_kron_reduction_agrees_with_solving_the_whole_network(wscc9):
    case, pf = wscc9
    Y = _own_augmented(case, pf)
    nb = case.n_bus
    Yred = reduced_admittance(pf)
    # the same currents drawn from the internal EMFs: solve the 12-node network with the EMFs imposed
    E = internal_emfs(pf)
    Vb = np.linalg.solve(Y[:nb, :nb], -Y[:nb, nb:] @ E)
    I_full = Y[nb:, :nb] @ Vb + Y[nb:, nb:] @ E
    np.testing.assert_allclose(Yred @ E, I_full, atol=1e-12)
    np.testing.assert_allclose(Vb, pf.V, atol=1e-10)  # and the bus voltages are the power flow's
    # P_e at the power-flow EMFs is the generators' P (the loads' admittances reproduce the flow exactly)
    np.testing.assert_allclose(electrical_power(Yred, np.angle(E), np.abs(E)), pf.S_gen.real, atol=1e-12)


def test_impedance_fault_interpolates_between_bolted_and_no_fault(wscc9):
    _, pf = wscc9
    bolted = reduced_admittance(pf, fault_bus=7)
    pre = reduced_admittance(pf)
    near = reduced_admittance(pf, fault_bus=7, fault_impedance=1e-9j)
    far = reduced_admittance(pf, fault_bus=7, fault_impedance=1e9)
    assert np.max(np.abs(near - bolted)) < 1e-6 and np.max(np.abs(far - pre)) < 1e-6
    mid = reduced_admittance(pf, fault_bus=7, fault_impedance=0.05 + 0.02j)
    assert np.max(np.abs(mid - bolted)) > 0.1 and np.max(np.abs(mid - pre)) > 0.1


def test_faults_anywhere_and_trips_of_any_line(wscc9):
    case, pf = wscc9
    pre = reduced_admittance(pf)
    for bus in case.bus[:, 0]:
        Yf = reduced_admittance(pf, fault_bus=int(bus))
        assert np.all(np.isfinite(Yf)) and np.max(np.abs(Yf - pre)) > 0.05
    for f, t in case.branch[3:, :2]:  # the six lines (tripping a generator transformer islands its machine)
        Yt = reduced_admittance(pf, trip=(int(f), int(t)))
        assert np.all(np.isfinite(Yt)) and np.max(np.abs(Yt - pre)) > 1e-3
    with pytest.raises(ValueError, match=r"no bus 10; buses are \[1, 2"):
        reduced_admittance(pf, fault_bus=10)
    with pytest.raises(ValueError, match=r"no in-service branch 5-9"):
        reduced_admittance(pf, trip="5-9")
    with pytest.raises(ValueError, match=r"trip_mode='half' must be one of \['full', 'AF'\]"):
        reduced_admittance(pf, trip="5-7", trip_mode="half")
    with pytest.raises(ValueError, match=r"fault_impedance=\(-1\+0j\) \[pu\] must be finite with a real part >= 0"):
        reduced_admittance(pf, fault_bus=7, fault_impedance=-1 + 0j)
    # tripping G1's step-up transformer islands G1: its row of the reduced network vanishes
    np.testing.assert_allclose(reduced_admittance(pf, trip="1-4")[0], 0.0, atol=1e-12)
    floating = np.array([[-2j, 2j, 0], [2j, -2j, 0], [0, 0, 0]])  # node 2 is connected to nothing
    with pytest.raises(ValueError, match=r"kron_reduce: the eliminated nodes form a singular"):
        kron_reduce(floating, [0])


@pytest.mark.parametrize("name", ["case14", "case39"])
def test_other_networks_reduce_and_their_equilibrium_balances(name):
    case = load_case(name)
    pf = power_flow(case)
    delta, E, Pm = classical_equilibrium(pf)
    assert delta.shape == (case.n_machines,) and np.all(E > 0.5)
    np.testing.assert_allclose(Pm, pf.S_gen.real, atol=1e-9)
    Y = reduced_admittance(pf)
    np.testing.assert_allclose(Y, Y.T, atol=1e-10)
    eq = one_axis_equilibrium(Y, delta, E, case.machines.X_d, case.machines.X_dp)
    np.testing.assert_allclose(eq["P_m"], Pm, atol=1e-12)
    assert np.all(eq["E_fd"] > 0)


def test_smib_stages_by_nodal_reduction():
    # MODELS.md §3.3: (1, 0, 0, 0.65), (0, 0, 0, 0.47), (1, 0, 0, 0.92)
    for stage, (v, x) in {"prefault": (1.0, 0.65), "fault": (0.0, 0.47), "postfault": (1.0, 0.92)}.items():
        th = smib_thevenin(stage)
        assert abs(th.V_th - v) < 1e-12 and abs(th.X_th - x) < 1e-12 and th.R_th == 0 and th.theta_th == 0
    # fault in the middle of line 2: the HV bus sees 0.15 to ground and 0.45 to the infinite bus
    th = smib_thevenin("fault", fault_at=0.5)
    assert abs(th.V_th - 0.15 / 0.60) < 1e-12 and abs(th.X_th - (0.47 + 0.15 * 0.45 / 0.60)) < 1e-12
    # a resistive fault at the HV bus leaves a voltage and a resistive part
    th = smib_thevenin("fault", fault_impedance=0.1)
    v, z = 0.1 / (0.1 + 0.18j), 0.47j + 0.1 * 0.18j / (0.1 + 0.18j)  # divider and 0.1 || j0.18, by hand
    assert abs(th.V_th * np.exp(1j * th.theta_th) - v) < 1e-12 and abs(th.R_th + 1j * th.X_th - z) < 1e-12
    assert abs(smib_thevenin("postfault", trip="line1").X_th - 0.77) < 1e-12
    with pytest.raises(ValueError, match=r"fault_at=1.0 must be in \[0, 1\)"):
        smib_thevenin("fault", fault_at=1.0)


def test_case_and_machine_table_validation():
    case = load_case("wscc9")
    assert case.machines.names[0] == "G1 (hydro)" and abs(case.omega_s - 376.99111843077515) < 1e-12
    with pytest.raises(ValueError, match=r"MachineTable.H\[1\]=-1.0 \[s\] must be > 0"):
        MachineTable(H=[1.0, -1.0], D=[0, 0], X_d=[1, 1], X_dp=[0.2, 0.2], X_q=[1, 1], X_qp=[0.5, 0.5],
                     T_do=[5, 5], T_qo=[0, 0], X_ls=[0, 0])
    with pytest.raises(ValueError, match=r"MachineTable.X_d: 1 entries; every field needs one per machine \(2"):
        MachineTable(H=[1.0, 1.0], D=[0, 0], X_d=[1], X_dp=[0.2, 0.2], X_q=[1, 1], X_qp=[0.5, 0.5],
                     T_do=[5, 5], T_qo=[0, 0], X_ls=[0, 0])
    with pytest.raises(ValueError, match=r"machine table has 2 rows, the case 3 in-service generators"):
        case.with_machines(MachineTable.typical([100.0, 100.0]))
    with pytest.raises(ValueError, match=r"gen refers to unknown bus 12"):
        PowerCase("bad", 100.0, 60.0, case.bus, case.branch, np.vstack([case.gen[:2], [12] + [0] * 9]),
                  case.machines)
    with pytest.raises(ValueError, match=r"load_case: unknown case 'case99'"):
        load_case("case99")


def test_case_files_follow_the_machine_schema():
    """Both shipped files read through one loader and one field list; bad tables are refused by name."""
    import json
    from importlib import resources

    from slidingmode.power import MACHINE_FIELDS, SHIPPED_CASES, case_from_json

    assert SHIPPED_CASES == ("wscc9", "ieee39")
    for name in SHIPPED_CASES:
        case = load_case(name)
        assert [f.name for f in MACHINE_FIELDS] == list(case.machines.to_dict())[:-1]
    for f in MACHINE_FIELDS:  # the docs are written from the same list
        assert f"{f.name} : ndarray" in MachineTable.__doc__ and f"[{f.unit}]" in MachineTable.__doc__
    d = json.loads(resources.files("slidingmode").joinpath("data/wscc9.json").read_text())

    def edited(**machines):
        e = json.loads(json.dumps(d))
        e["machines"].update(machines)
        for k, v in machines.items():
            if v is None:
                del e["machines"][k]
        return json.dumps(e)

    with pytest.raises(ValueError, match=r"machines lacks the fields \['T_do'\]"):
        case_from_json(edited(T_do=None))
    with pytest.raises(ValueError, match=r"unknown machine fields \['Xdp'\]; known: \['H', 'D'"):
        case_from_json(edited(Xdp=[0.1, 0.1, 0.1]))
    with pytest.raises(ValueError, match=r"machines.base='machine'; the machine table must be on the system base"):
        case_from_json(edited(base="machine"))
    with pytest.raises(ValueError, match=r"MachineTable.X_dp\[2\]=-0.1 \[pu\] must be > 0"):
        case_from_json(edited(X_dp=[0.06, 0.12, -0.1]))
    with pytest.raises(ValueError, match=r"the machine table has 2 rows, the case 3 in-service generators"):
        case_from_json(edited(**{**{f.name: [1.0, 1.0] for f in MACHINE_FIELDS}, "X_dp": [0.2, 0.2]},
                              names=["a", "b"]))


def test_relative_angles_remove_what_all_machines_share():
    from slidingmode.power import angle_references, relative_angles

    rng = np.random.default_rng(5)
    H = np.array([23.64, 6.4, 3.01, 10.0])
    d = rng.uniform(-1, 1, (50, 4))
    shift = np.linspace(0, 20, 50)[:, None]  # a common rotation (a frequency change of the whole system)
    for ref in angle_references(4)[1:]:
        a, b = relative_angles(d, ref, H=H), relative_angles(d + shift, ref, H=H)
        np.testing.assert_allclose(a, b, atol=1e-12)
        np.testing.assert_allclose(a[:, 0] - a[:, 2], d[:, 0] - d[:, 2], atol=1e-12)  # differences kept
    np.testing.assert_allclose(relative_angles(d, "coi", H=H) @ H, 0.0, atol=1e-12)  # Σ H_i (δ_i − δ_COI) = 0
    np.testing.assert_array_equal(relative_angles(d, "G3")[:, 2], 0.0)
    np.testing.assert_array_equal(relative_angles(d, "absolute"), d)
    with pytest.raises(ValueError, match=r"reference='coi' needs the inertia constants H \[s\]"):
        relative_angles(d, "coi")
    with pytest.raises(ValueError, match=r"H=\[1.0, 2.0\] \[s\] must hold 4 finite values > 0"):
        relative_angles(d, "coi", H=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"reference='G0' must be one of \['absolute', 'coi', 'G1'"):
        relative_angles(d, "G0")
