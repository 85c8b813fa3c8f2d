"""Power-system plants (MODELS.md §3.1, §3.4, §3.5): equilibria, modes, energy, network algebra, excitation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

from slidingmode import Diagram, Event, Grid, SimConfig, simulate
from slidingmode.blocks import Constant, ConstantParams
from slidingmode.plants import (
    AVRPSS,
    CHAPTER_STATE,
    SMIB6,
    WSCC9_EP1,
    AVRPSSParams,
    Classical,
    ExciterLag,
    ExciterLagParams,
    FieldCeiling,
    FieldCeilingParams,
    MultiMachine,
    MultiMachineParams,
    SMIB3Params,
    SMIB6Params,
    classical_model,
    one_axis_model,
    smib3_equilibrium,
    smib6_equilibrium,
)
from slidingmode.power import (
    MACHINE_FIELDS,
    fault_sequence,
    load_case,
    machine_currents,
    power_flow,
    reduced_admittance,
)

W60 = 2 * np.pi * 60


def jacobian(f, x, h=1e-6):
    """Central differences of f at x (columns per state)."""
    x = np.asarray(x, dtype=float)
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h * max(1.0, abs(x[k]))
        cols.append((f(x + e) - f(x - e)) / (2 * e[k]))
    return np.array(cols).T


def deriv_of(block, u, params=None):
    p = block.kernel_params(params)
    u = np.atleast_1d(np.asarray(u, dtype=float))

    def f(x):
        dx = np.zeros(len(block.states))
        block.deriv(0.0, x, u, p, dx)
        return dx

    return f


def held(plant, value, name="efd"):
    """The plant with a constant input (open loop)."""
    if not plant.inputs:
        return Diagram([plant], connect={})
    (port, _), = plant.inputs.items()
    return Diagram([plant, Constant(name, ConstantParams(value=np.atleast_1d(value)))],
                   connect={f"{plant.name}.{port}": f"{name}.y"})


# -- SMIB 6th order ------------------------------------------------------------------------------------------------

def test_smib6_equilibrium_is_the_printed_state_solved_exactly():
    x, efd = smib6_equilibrium(SMIB6Params(), delta=0.744)
    # MODELS.md §3.1 [ref]: E'_q = 1.3339, E'_d = 0.1650, psi_1d = 1.0976, psi_2q = -0.4802, E_fd* = 2.0758
    np.testing.assert_allclose(x[2:], [1.3339, 0.1650, 1.0976, -0.4802], atol=6e-5)
    assert abs(efd - 2.0758) < 6e-5
    plant = SMIB6("g")
    dx = deriv_of(plant, efd)(x)
    assert np.max(np.abs(dx)) < 1e-12
    y = np.zeros(4)
    plant.output(0.0, x, np.array([efd]), plant.kernel_params(), y)
    assert abs(y[2] - 0.6) < 1e-12 and abs(y[3] - 1.198) < 6e-4  # T_e = T_M, V_t
    # the chapter's rounded state is no equilibrium: dω/dt = -0.34 rad/s² there
    assert abs(deriv_of(plant, efd)(np.array(CHAPTER_STATE))[1] + 0.34) < 5e-3
    # and the one-axis design model has the same steady state at X_ep = 0.65 (MODELS.md §3.2)
    x3, efd3 = smib3_equilibrium(SMIB3Params(), delta=0.744)
    assert abs(x3[2] - x[2]) < 1e-3 and abs(efd3 - efd) < 1e-3


def test_smib6_currents_solve_the_stator_equations_also_without_a_source():
    from slidingmode.plants._smib6 import _smib6_currents

    rng = np.random.default_rng(3)
    for V, R in ((1.0, 0.0), (0.0, 0.0), (0.8, 0.05)):
        P = SMIB6Params(V_th=V, R_th=R, X_th=0.47, theta_th=0.1)
        p, x = SMIB6("g", P).kernel_params(), rng.uniform(-1, 1, 6)
        i_d, i_q = _smib6_currents(x[0], x[2], x[3], x[4], x[5], p)
        kq1 = kd1 = 0.25 / 1.04
        kd1, kd2, kq1, kq2 = 0.25 / 0.4245, 1 - 0.25 / 0.4245, 0.25 / 1.04, 1 - 0.25 / 1.04
        r, X, s, c = R, 0.47, V * np.sin(x[0] - 0.1), V * np.cos(x[0] - 0.1)
        e1 = r * i_d - (0.25 + X) * i_q - kq1 * x[3] + kq2 * x[5] + s
        e2 = r * i_q + (0.25 + X) * i_d - kd1 * x[2] - kd2 * x[4] + c
        assert abs(e1) < 1e-12 and abs(e2) < 1e-12


def test_smib6_params_declare_the_one_axis_fields_as_smib3_params_does():
    """SMIB6Params repeats every field of SMIB3Params (machine and infinite bus, in the same relative order; its
    docs name the bus symbols V_s, θ_vs, R_e): the same defaults, units and bounds, which smib6_equilibrium relies
    on when it starts from the one-axis model. A shared base class would move the bus fields first."""
    from slidingmode.params import fields_of

    six = {f.name: f for f in fields_of(SMIB6Params)}
    three = fields_of(SMIB3Params)
    assert [n for n in six if n in {f.name for f in three}] == [f.name for f in three]
    for f in three:
        g = six[f.name]
        assert (g.default, g.metadata["unit"], g.metadata["bounds"]) == \
            (f.default, f.metadata["unit"], f.metadata["bounds"]), f.name


def test_smib6_parameter_chain_is_checked():
    with pytest.raises(ValueError, match=r"SMIB6Params.X_dpp=0.5 \[pu\] must be <= X_dp=0.4245"):
        SMIB6Params(X_dpp=0.5)
    with pytest.raises(ValueError, match=r"X_ls=0.3 \[pu\] must be < X_dpp=0.25"):
        SMIB6Params(X_ls=0.3)


# -- equilibria stay put -------------------------------------------------------------------------------------------

def _drift(diagram, x0, key, T=20.0, dt=1e-3):
    res = simulate(diagram, x0, grid=Grid(dt=dt, T=T), config=SimConfig(record=[key], decimation=100))
    assert res.ok
    d = np.atleast_2d(res[key].T).T if res[key].ndim == 1 else res[key]
    return float(np.max(np.abs(d - d[0])))


def test_equilibria_stay_put_for_20_s():
    x, efd = smib6_equilibrium(SMIB6Params(), delta=0.744)
    assert _drift(held(SMIB6("plant"), efd), {"plant": x}, "plant.delta") < 1e-8
    case = load_case("wscc9")
    plant, x, efd = one_axis_model(case)
    assert _drift(held(plant, efd), {"plant": x}, "plant.delta") < 1e-8
    # the chapter's rounded EP1 with P_m := P_e(EP1) is exact too (MODELS.md §3.5: no drift)
    plant, x, efd = one_axis_model(case, delta=WSCC9_EP1["delta"], Eq=WSCC9_EP1["Eq"])
    np.testing.assert_allclose(plant.params.P_m, [0.71590, 1.62987, 0.85055], atol=6e-6)
    np.testing.assert_allclose(efd, [1.0811, 1.3236, 1.0374], atol=6e-5)
    assert _drift(held(plant, efd), {"plant": x}, "plant.delta") < 1e-8
    plant, x = classical_model(case)
    assert _drift(held(plant, None), {"plant": x}, "plant.delta") < 1e-8


@pytest.mark.parametrize("name", ["case39"])
def test_an_other_size_network_classical_equilibrium_stays_put(name):
    case = load_case(name)
    plant, x = classical_model(case)
    assert plant.n == case.n_machines == 10 and plant.outputs["delta"] == 10
    assert _drift(held(plant, None), {"plant": x}, "plant.delta") < 1e-8
    plant, x, efd = one_axis_model(case)
    assert _drift(held(plant, efd), {"plant": x}, "plant.delta", T=5.0) < 1e-8


def _other_3_machine_case():
    """The 9-bus network with another operating point: heavier load at bus 5, G2 and G3 redispatched."""
    import dataclasses

    case = load_case("wscc9")
    bus, gen = np.array(case.bus), np.array(case.gen)
    bus[case.bus_position(5), 2:4] = [160.0, 60.0]  # P_D, Q_D [MW, Mvar] (was 125 + j50)
    gen[1, 1], gen[2, 1] = 120.0, 130.0  # P_G of G2, G3 [MW] (was 163, 85)
    return dataclasses.replace(case, name="wscc9-redispatched", bus=bus, gen=gen)


def test_a_3_machine_network_other_than_the_9_bus_starts_from_its_own_equilibrium():
    other, nine = _other_3_machine_case(), load_case("wscc9")
    plant, x, efd = one_axis_model(other)
    _, x9, _ = one_axis_model(nine)
    assert np.max(np.abs(x[:3] - x9[:3])) > 0.05  # really another equilibrium (not the 9-bus one)
    np.testing.assert_allclose(plant.params.P_m, power_flow(other).S_gen.real, atol=1e-12)
    assert np.max(np.abs(deriv_of(plant, efd)(x))) < 1e-12  # at rest at t = 0
    assert _drift(held(plant, efd), {"plant": x}, "plant.delta") < 1e-8  # and for 20 s
    cl, xc = classical_model(other)
    assert np.max(np.abs(deriv_of(cl, [])(xc))) < 1e-12
    assert _drift(held(cl, None), {"plant": xc}, "plant.delta") < 1e-8
    # what used to happen silently: any 3-machine network started from the 9-bus EP1, any other from δ = 0
    with pytest.raises(ValueError, match=r"MultiMachine 'p': no equilibrium for these parameters: pass x_eq= "
                                         r"\(the state at rest, delta1..3 \[rad\], omega1..3 \[rad/s\], "
                                         r"Eq1..3 \[pu\]\) or build the plant from its network with "
                                         r"one_axis_model\(case\)"):
        MultiMachine("p", plant.params)
    with pytest.raises(ValueError, match=r"Classical 'p': no equilibrium .* classical_model\(case\)"):
        Classical("p", cl.params)
    ep1 = np.concatenate([WSCC9_EP1["delta"], np.full(3, W60), WSCC9_EP1["Eq"]])
    with pytest.raises(ValueError, match=r"MultiMachine 'p': x_eq is no equilibrium of the parameters: "
                                         r"\|P_m - P_e\| = .* \[pu\] at machine"):
        MultiMachine("p", plant.params, x_eq=ep1)
    with pytest.raises(ValueError, match=r"x_eq is no equilibrium: omega2=377.0 \[rad/s\] must equal omega_s"):
        Classical("p", cl.params, x_eq=np.r_[xc[:3], W60, 377.0, W60])
    with pytest.raises(ValueError, match=r"one_axis_model: pf is the power flow of PowerCase\('wscc9', .*not of "
                                         r"case PowerCase\('wscc9-redispatched'"):
        one_axis_model(other, pf=power_flow(nine))
    with pytest.raises(TypeError, match=r"classical_model: case must be a PowerCase"):
        classical_model("wscc9")
    # the 9-bus system is unchanged: its builders and the class defaults keep their equilibria
    np.testing.assert_allclose(x9[:3], [0.039648, 0.344381, 0.229797], atol=1e-6)
    np.testing.assert_array_equal(MultiMachine("mm").initial_state(MultiMachineParams()), ep1)
    np.testing.assert_array_equal(Classical("c").initial_state(None), ep1[:6])


def test_machine_parameters_follow_the_one_schema():
    from slidingmode.params import field_info
    from slidingmode.plants import ClassicalParams

    schema = {f.name: f for f in MACHINE_FIELDS}
    for P in (MultiMachineParams, ClassicalParams):
        rows = [r for r in field_info(P) if r["name"] in schema]
        assert {r["name"] for r in rows} >= {"H", "D"}
        for r in rows:
            f = schema[r["name"]]
            assert r["unit"] == f.unit and r["doc"].startswith(f.doc), (P.__name__, r)
            assert r["range"] == (">" if f.strict else ">=") + f" {f.lower:g}", (P.__name__, r)
    assert {r["name"] for r in field_info(MultiMachineParams)} >= {"H", "D", "T_do", "X_d", "X_dp"}
    # and the builders read the case's table field by field, whatever its size
    case = load_case("ieee39")
    plant, _, _ = one_axis_model(case)
    for name in ("H", "D", "T_do", "X_d", "X_dp"):
        np.testing.assert_array_equal(getattr(plant.params, name), getattr(case.machines, name))


# -- the network algebra: kernels against the complex-matrix form --------------------------------------------------

def test_one_axis_kernels_agree_with_the_complex_network_form():
    case = load_case("wscc9")
    seq = fault_sequence(case, fault_bus=7, trip_line="5-7")
    rng = np.random.default_rng(11)
    for Y in (seq.prefault, seq.fault, seq.postfault):
        plant, _, _ = one_axis_model(case, Y)
        p = plant.kernel_params()
        for _ in range(5):
            x = np.concatenate([rng.uniform(-3, 3, 3), W60 + rng.uniform(-5, 5, 3), rng.uniform(0.5, 1.5, 3)])
            y = np.zeros(18)
            plant.output(0.0, x, np.ones(3), p, y)
            i_d, i_q = machine_currents(Y, x[:3], x[6:])
            np.testing.assert_allclose(y[9:12], i_d, atol=1e-12)
            np.testing.assert_allclose(y[12:15], i_q, atol=1e-12)
            np.testing.assert_allclose(y[6:9], x[6:] * i_q, atol=1e-12)
            Vt = np.abs(x[6:] * np.exp(1j * x[:3]) - 1j * case.machines.X_dp * (Y @ (x[6:] * np.exp(1j * x[:3]))))
            np.testing.assert_allclose(y[15:], Vt, atol=1e-12)
    # the classical P_e is the same network algebra with constant EMFs
    cl, xc = classical_model(case)
    y = np.zeros(9)
    x = np.concatenate([rng.uniform(-3, 3, 3), np.full(3, W60)])
    cl.output(0.0, x, np.zeros(0), cl.kernel_params(), y)
    np.testing.assert_allclose(y[6:], cl.params.E * machine_currents(seq.prefault, x[:3], cl.params.E)[1], atol=1e-12)


def test_state_space_coefficients_of_the_chapter():
    """e_i = (1 − (X_d − X'_d) B_ii)/T'_do (the corrected sign) and ∂σ⃛_i/∂E_fd,i at EP1 (MODELS.md §3.4)."""
    case = load_case("wscc9")
    Y = reduced_admittance(power_flow(case))
    plant, x, efd = one_axis_model(case, Y, delta=WSCC9_EP1["delta"], Eq=WSCC9_EP1["Eq"])
    m = case.machines
    e = (1 - (m.X_d - m.X_dp) * Y.imag.diagonal()) / m.T_do
    np.testing.assert_allclose(e, [0.140, 0.519, 0.625], atol=1e-3)
    J = jacobian(deriv_of(plant, efd), x)
    # -∂(dE'_q,i/dt)/∂E'_q,i = e_i (the self term of f_i2)
    np.testing.assert_allclose(-np.diag(J[6:, 6:]), e, rtol=1e-6)
    # ∂σ⃛_i/∂E_fd,i = ∂(dω_i/dt)/∂E'_q,i / T'_do,i: −1.40, −9.78, −11.9 per pu (direction −1)
    np.testing.assert_allclose(np.diag(J[3:6, 6:]), [-1.40 * 8.96, -9.78 * 6.00, -11.9 * 5.89], rtol=5e-3)


# -- modes ---------------------------------------------------------------------------------------------------------

def test_classical_9_bus_electromechanical_modes():
    plant, x = classical_model(load_case("wscc9"))
    lam = np.linalg.eigvals(jacobian(deriv_of(plant, []), x))
    osc = np.sort(np.abs(lam.imag[lam.imag > 1]))
    np.testing.assert_allclose(osc, [8.6898, 13.3602], atol=2e-3)  # MODELS.md §3.5 [verified]
    assert np.max(np.abs(lam.real)) < 1e-6  # undamped, and the angle-reference pair at 0
    assert np.sum(np.abs(lam) < 1e-4) == 2


def test_one_axis_9_bus_modes_with_constant_field_voltage():
    plant, x, efd = one_axis_model(load_case("wscc9"))
    lam = np.linalg.eigvals(jacobian(deriv_of(plant, efd), x))
    osc = sorted(lam[lam.imag > 1], key=lambda z: z.imag)
    np.testing.assert_allclose([z.imag for z in osc], [8.688, 13.359], atol=2e-3)
    np.testing.assert_allclose([z.real for z in osc], [-0.0486, -0.0232], atol=5e-4)
    real = np.sort(lam[(np.abs(lam.imag) < 1e-9) & (np.abs(lam) > 1e-3)].real)
    np.testing.assert_allclose(real, [-0.70, -0.33, -0.11], atol=6e-3)


# -- energy --------------------------------------------------------------------------------------------------------

def _energy(res, P, lossless):
    """Kinetic + potential energy; with transfer conductances plus their (path-dependent) work."""
    d, w = res["plant.x.delta"], res["plant.x.omega"]  # (n, t)
    M = 2 * P.H / P.omega_s
    n = len(P.H)
    V = 0.5 * np.sum(M[:, None] * (w - P.omega_s) ** 2, axis=0)
    V -= np.sum((P.P_m - P.E ** 2 * np.diag(P.G))[:, None] * d, axis=0)
    work = np.zeros_like(V)
    for i in range(n):
        for j in range(i + 1, n):
            dij = d[i] - d[j]
            V -= P.E[i] * P.E[j] * P.B[i, j] * np.cos(dij)
            if not lossless:
                f = P.E[i] * P.E[j] * P.G[i, j] * np.cos(dij) * (w[i] + w[j] - 2 * P.omega_s)
                work += cumulative_simpson(f, x=res.time, initial=0.0)
    return V + work


@pytest.mark.parametrize("lossless", [True, False])
def test_undamped_classical_model_conserves_energy_between_events(lossless):
    case = load_case("wscc9")
    seq = fault_sequence(case, fault_bus=7, trip_line="5-7")
    Ys = {k: getattr(seq, k) for k in ("prefault", "fault", "postfault")}
    if lossless:
        Ys = {k: 1j * Y.imag for k, Y in Ys.items()}
    plant, x = classical_model(case, Ys["prefault"])
    t_f, t_c = 0.2, 0.35
    events = [Event("fault", at=t_f, set={"plant.G": Ys["fault"].real, "plant.B": Ys["fault"].imag}),
              Event("clear", at=t_c, set={"plant.G": Ys["postfault"].real, "plant.B": Ys["postfault"].imag})]
    d = Diagram([plant], connect={}, events=events)
    res = simulate(d, {"plant": x}, grid=Grid(dt=1e-3, T=3.0),
                   config=SimConfig(record=["plant.x.delta1", "plant.x.delta2", "plant.x.delta3",
                                            "plant.x.omega1", "plant.x.omega2", "plant.x.omega3"]))
    res.signals["plant.x.delta"] = np.array([res[f"plant.x.delta{i}"] for i in (1, 2, 3)])
    res.signals["plant.x.omega"] = np.array([res[f"plant.x.omega{i}"] for i in (1, 2, 3)])
    swing = np.ptp(res["plant.x.delta"][1] - res["plant.x.delta"][0])
    assert swing > 0.5  # a real disturbance
    tol = 1e-9 if lossless else 1e-8  # RK4 at 1 ms; the work integral by Simpson's rule (O(dt^4))
    for (a, b), stage in (((t_f, t_c), "fault"), ((t_c, 3.0), "postfault")):
        P = plant.params.__class__(**{**{f: getattr(plant.params, f) for f in ("omega_s", "H", "D", "P_m", "E")},
                                      "G": Ys[stage].real, "B": Ys[stage].imag})
        k = (res.time >= a - 1e-12) & (res.time <= b - 1e-3 + 1e-12)
        sub = type("R", (), {"time": res.time[k], "__getitem__": lambda s, key, k=k: res[key][..., k]})()
        E = _energy(sub, P, lossless)
        assert np.ptp(E) < tol, (stage, np.ptp(E))


# -- excitation blocks ---------------------------------------------------------------------------------------------

def test_field_ceiling_exciter_lag_and_avr_pss():
    ceil = FieldCeiling("c", FieldCeilingParams(E_min=[-1.0, 0.0], E_max=[1.0, 2.0]))
    y = np.zeros(2)
    ceil.output(0.0, np.array([3.0, 1.5]), ceil.kernel_params(), y)
    assert y.tolist() == [1.0, 1.5]
    with pytest.raises(ValueError, match=r"E_min\[0\]=1.0 \[pu\] must be < E_max\[0\]=1.0"):
        FieldCeilingParams(E_min=[1.0], E_max=[1.0])
    # the lag is first order: a step from 0 to 1 reaches 1 - e^-1 at t = T_E
    lag = ExciterLag("lag", ExciterLagParams(T_E=[0.05]))
    res = simulate(held(lag, [1.0], "cmd"), {"lag": [0.0]}, grid=Grid(dt=1e-4, T=0.05))
    assert abs(res["lag.Efd"][-1] - (1 - np.exp(-1))) < 1e-10
    # the stabilizer's transfer function from (ω − ω_s)/ω_s to V_s, from the block's own linearization
    P = AVRPSSParams(omega_s=W60, K_s=[12.0], T_w=[1.4], T_1=[0.2], T_2=[0.04], T_3=[0.1], T_4=[0.03],
                     V_ref=[1.0], E_fd0=[1.2])
    avr = AVRPSS("avr", P)
    x0, u0 = avr.initial_state(P), np.array([1.0, W60])
    p = avr.kernel_params()

    def f(x, u):
        dx = np.zeros(4)
        avr.deriv(0.0, x, u, p, dx)
        return dx

    def g(x, u):
        y = np.zeros(2)
        avr.output(0.0, x, u, p, y)
        return y

    assert np.max(np.abs(f(x0, u0))) == 0 and abs(g(x0, u0)[0] - 1.2) < 1e-15
    A = jacobian(lambda x: f(x, u0), x0)
    Bw = jacobian(lambda w: f(x0, np.array([1.0, w[0]])), [W60])[:, 0] * W60  # per pu of speed
    C = jacobian(lambda x: g(x, u0)[1:], x0)[0]
    Dw = jacobian(lambda w: g(x0, np.array([1.0, w[0]]))[1:], [W60])[0, 0] * W60
    for om in (0.5, 3.0, 9.0, 30.0):
        s = 1j * om
        H = C @ np.linalg.solve(s * np.eye(4) - A, Bw) + Dw
        want = 12.0 * s * 1.4 / (1 + s * 1.4) * (1 + 0.2 * s) / (1 + 0.04 * s) * (1 + 0.1 * s) / (1 + 0.03 * s)
        assert abs(H - want) < 1e-5 * abs(want)


def test_block_structure_errors():
    with pytest.raises(ValueError, match=r"MultiMachineParams.G: shape \(2, 2\) does not match \('n', 'n'\)"):
        MultiMachineParams(G=np.eye(2))
    plant = MultiMachine("mm")
    with pytest.raises(ValueError, match=r"parameters for 2 machines; the block was built for 3"):
        plant.check_params(MultiMachineParams(H=[1.0, 2.0], D=[0, 0], P_m=[0, 0], T_do=[5, 5], X_d=[1, 1],
                                              X_dp=[0.2, 0.2], G=np.eye(2), B=-np.eye(2)))
    with pytest.raises(ValueError, match=r"Classical 'c': x_eq has shape \(2,\); the block has 6 states"):
        Classical("c", x_eq=[0.0, 1.0])
