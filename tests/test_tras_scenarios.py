"""The twin-rotor scenarios (MODELS.md §4): the bands of tras-seed, tras-inteco and tras-inteco-r3, the variants
MODELS.md names, what the RK4 plant does outside its stability region, and the CLI."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

from slidingmode import Grid, SimConfig, simulate
from slidingmode.cli import main
from slidingmode.plants import TRASSemiImplicit, tras_params, tras_rk4_stability_limit
from slidingmode.scenarios import build_tras, get_scenario, run_scenario, tras_metrics

NAMES = ("tras-seed", "tras-inteco", "tras-inteco-r3")


@functools.cache
def _full(name: str):
    return run_scenario(name)


def _failed(sr) -> dict:
    return {c: [f"{n}: {ch.value:.4g} not in {ch.band}" for n, ch in checks.items() if not ch]
            for c, checks in sr.checks.items()}


_PID = {"PID: pitch RMS error (t >= 10 s)", "PID: azimuth RMS error, settled windows",
        "PID: azimuth settling, slowest edge"}
_SEED = {"pitch RMS error (t >= 10 s)", "pitch max error (t >= 10 s)", "pitch chatter half peak-to-peak",
         "azimuth RMS error, settled windows", "azimuth settling, fastest edge", "azimuth settling, slowest edge",
         "pitch chatter frequency", "saturated share of u_v and u_h (least)"}
_R3 = {"pitch RMS error (t >= 10 s)", "pitch max error (t >= 10 s)", "azimuth RMS error, settled windows",
       "azimuth settling, fastest edge", "azimuth settling, slowest edge", "saturated share, u_v",
       "saturated share, u_h"}
#: per scenario and case, the reference bands that must be present (not only the laws' claims)
REQUIRED = {
    "tras-seed": {"hosm": _SEED, "hosm-10ms": _SEED, "pid": _PID},
    "tras-inteco": {"hosm": {"pitch limit-cycle frequency", "pitch limit-cycle half amplitude",
                             "pitch RMS error (t >= 10 s)", "azimuth RMS error, settled windows",
                             "azimuth edges settled within 0.04 rad", "saturated share of u_v and u_h (least)"},
                    "no-lag": {"no rotor lag: pitch RMS error (t >= 10 s)",
                               "no rotor lag: azimuth settling, fastest edge",
                               "no rotor lag: azimuth settling, slowest edge"},
                    "pid": _PID},
    "tras-inteco-r3": {"hosm": _R3, "hosm-10ms": _R3, "pid": _PID},
}


@pytest.mark.full  # the registered full grid: `pytest -m 'not full'` leaves it out
@pytest.mark.parametrize("name", NAMES)
def test_full_scenario_passes_its_models_bands(name):
    sr = _full(name)
    assert sr.ok and sr.passed, _failed(sr)
    assert set(REQUIRED[name]) == set(sr.checks)  # every case is held to its bands, not only the general laws
    for case, names in REQUIRED[name].items():
        assert names <= set(sr.checks[case]), (case, sorted(names - set(sr.checks[case])))


def test_tras_seed_tracks_only_with_bang_bang():
    sr = _full("tras-seed")
    m = {c: tras_metrics(sr[c]) for c in sr.cases}
    assert m["hosm"]["pitch_rms"] < 1.3e-3 and m["hosm"]["azimuth_rms"] < 1.6e-3
    assert min(m["hosm"]["sat_uv"], m["hosm"]["sat_uh"]) > 0.9 and m["hosm-10ms"]["sat_uh"] == 1.0
    # Ts 1 ms -> 10 ms multiplies the pitch error by about 10, and the chatter has a fixed period in samples
    assert 6.0 < m["hosm-10ms"]["pitch_rms"] / m["hosm"]["pitch_rms"] < 12.0
    assert m["hosm"]["pitch_chatter_hz"] == pytest.approx(1e3 / 12, rel=1e-3)
    assert m["hosm-10ms"]["pitch_chatter_hz"] == pytest.approx(1e2 / 8, rel=1e-3)
    # the PID, tuned on the identified plant, also tracks this over-damped one (seed pairing), with |u| < 1
    # most of the time on the pitch channel
    assert m["pid"]["pitch_rms"] < 6e-3 and m["pid"]["sat_uh"] < 0.01


def test_tras_inteco_limit_cycle_is_the_rotor_lag():
    """The chapter's r = 2 law on the identified plant limit-cycles; without the rotor lag it tracks (the
    relative-degree mismatch is the whole story)."""
    sr = _full("tras-inteco")
    lag, nolag = tras_metrics(sr["hosm"]), tras_metrics(sr["no-lag"])
    assert 0.45 < lag["pitch_cycle_hz"] < 0.56 and lag["pitch_cycle_amp"] > 0.3
    assert lag["edges_settled"] == 0 and nolag["edges_settled"] == nolag["edges"] == 4
    assert nolag["pitch_rms"] < lag["pitch_rms"] / 100


def test_r3_tracks_the_identified_plant_and_beats_the_pid_on_accuracy():
    sr = _full("tras-inteco-r3")
    m = {c: tras_metrics(sr[c]) for c in sr.cases}
    r2 = tras_metrics(_full("tras-inteco")["hosm"])
    assert m["hosm"]["pitch_rms"] < 1e-3 * r2["pitch_rms"]
    # same plant, same references: the sliding law is >= 10x more accurate in pitch at 1 ms and still better at
    # the rig's 10 ms; the PID settles the azimuth faster and saturates less (what the sliding modes cost)
    assert m["hosm"]["pitch_rms"] < 0.1 * m["pid"]["pitch_rms"]
    assert m["hosm"]["azimuth_rms"] < 0.2 * m["pid"]["azimuth_rms"]
    assert m["hosm-10ms"]["pitch_rms"] < 0.5 * m["pid"]["pitch_rms"]
    assert m["pid"]["settle_max"] < m["hosm"]["settle_min"]
    assert m["pid"]["sat_uh"] < 0.25 * m["hosm"]["sat_uh"]


def test_semi_implicit_plant_gives_the_same_tras_seed():
    """MODELS.md integrated the seed plant semi-implicitly; inside RK4's stability region both plants give the
    same metrics (the bands pass for both, and the numbers agree to a few per cent)."""
    sr = run_scenario("tras-seed", {"plant_model": "semi_implicit"}, cases=["hosm"])
    assert sr.passed, _failed(sr)
    a, b = tras_metrics(_full("tras-seed")["hosm"]), tras_metrics(sr["hosm"])
    for k in ("pitch_rms", "pitch_max", "azimuth_rms", "settle_min", "settle_max"):
        assert b[k] == pytest.approx(a[k], rel=0.05), k


def test_the_earlier_spelling_semi_hyphen_implicit_builds_the_same_plant():
    """``plant_model="semi-implicit"`` (the spelling before the plants' own ``"semi_implicit"``) is still read."""
    old, new = build_tras(plant_model="semi-implicit")[0], build_tras(plant_model="semi_implicit")[0]
    assert type(old.blocks["plant"]) is type(new.blocks["plant"]) is TRASSemiImplicit
    assert old.blocks["plant"].params == new.blocks["plant"].params
    with pytest.raises(ValueError, match=r"build_tras: plant_model='semi implicit' must be one of"):
        build_tras(plant_model="semi implicit")


def test_rk4_outside_its_stability_region_stalls_the_beam():
    """Seed set with physical pairing: the beam winds up (MODELS.md: pitch error ≈ 17 rad RMS). RK4 at 1e-4 s
    cannot follow it past |θ| = 1.165 rad, where h(f_h + a2|ω_h|)/J_h(θ) reaches 2.785: it does not blow up but
    holds θ at that boundary, a silent wrong answer that the scenario's stability check flags. The
    semi-implicit plant, and RK4 at 2.5e-5 s (stable for every θ), wind up."""
    p = tras_params("seed")
    w = abs(np.polyval(p.H_h, 1.0))
    lim = tras_rk4_stability_limit(p, h=1e-4, omega_h=w)
    assert tras_rk4_stability_limit(p, h=2.5e-5, omega_h=w) == math.pi / 2
    thetas = {}
    for model, dt in (("continuous", 1e-4), ("semi_implicit", 1e-4), ("continuous", 2.5e-5)):
        d, x0 = build_tras(pairing="physical", plant_model=model, h=dt)
        res = simulate(d, x0, grid=Grid(dt=dt, T=20.0), config=SimConfig(record=["plant.theta"], decimation=10))
        assert res.ok
        thetas[(model, dt)] = res["plant.theta"][res.time >= 10.0]
    stalled = thetas[("continuous", 1e-4)]
    assert np.all(np.abs(stalled - lim) < 0.02), (stalled.min(), stalled.max(), lim)
    assert thetas[("semi_implicit", 1e-4)][-1] > math.pi / 2 and thetas[("continuous", 2.5e-5)][-1] > math.pi / 2
    sr = run_scenario("tras-seed", {"pairing": "physical"}, cases=["hosm"], grid=Grid(dt=1e-4, T=20.0))
    assert not sr.checks["hosm"]["max |θ| inside RK4's stability region"]


def test_models_variants_of_the_wrong_pairings():
    """MODELS.md §4: seed pairing on the identified plant spins the beam (azimuth error > 600 rad); physical
    pairing on the seed set winds it up (pitch error ≈ 17 rad RMS, semi-implicit plant)."""
    d, x0 = build_tras(parameters="inteco", pairing="seed")
    res = simulate(d, x0, grid=Grid(dt=1e-4, T=140.0), config=SimConfig(decimation=10))
    t = res.time
    ref = np.where(np.sin(2 * np.pi * 0.015 * t) >= 0, 0.4, -0.4)
    assert np.max(np.abs(res["plant.psi"] - ref)) > 600.0
    d, x0 = build_tras(pairing="physical", plant_model="semi_implicit")
    m = tras_metrics(simulate(d, x0, grid=Grid(dt=1e-4, T=140.0), config=SimConfig(decimation=10)))
    assert 12.0 < m["pitch_rms"] < 22.0


def test_nested_law_behaves_like_the_qc_law_once_saturated():
    """MODELS.md §3.6/§4: ``nested`` (−α sign(z_1 + ⌈z_0⌋^(1/2))) limit-cycles the same on the identified plant."""
    sr = run_scenario("tras-inteco", {"controller": "nested"}, cases=["hosm"])
    a, b = tras_metrics(_full("tras-inteco")["hosm"]), tras_metrics(sr["hosm"])
    assert b["pitch_cycle_hz"] == pytest.approx(a["pitch_cycle_hz"], rel=0.15)
    assert b["pitch_rms"] == pytest.approx(a["pitch_rms"], rel=0.15) and b["edges_settled"] == 0


def test_bands_apply_only_to_the_parameters_they_were_produced_with():
    sr = run_scenario("tras-inteco-r3", {"alpha_pitch": 2.0}, cases=["hosm"], grid=Grid(dt=1e-4, T=40.0))
    names = set(sr.checks["hosm"])
    assert "pitch RMS error (t >= 10 s)" not in names  # MODELS.md's row is for alpha = 1
    assert sr.checks["hosm"]["pitch: |u − u_ff| <= alpha"].hi == pytest.approx(2.0)


def test_cli_runs_a_tras_scenario(tmp_path, capsys):
    assert main(["run", "tras-inteco-r3", "--quick", "--out", str(tmp_path)]) == 0
    files = sorted(p.name for p in tmp_path.rglob("*") if p.is_file())
    assert any(f.endswith(".png") for f in files) and any(f.endswith(".json") for f in files), files
    summary = json.loads(next(p for p in tmp_path.rglob("*.json")).read_text())
    assert summary["scenario"] == "tras-inteco-r3@v1" and summary["passed"]
    capsys.readouterr()
    assert get_scenario("tras-seed").figure == "18.7, 18.8"


@pytest.mark.parametrize("alpha", [0.3, 0.5])
def test_r3_with_a_hover_bias_and_smaller_gains_also_tracks(alpha):
    """MODELS.md §3.6: α = 0.3–0.5, L = 5 with a 0.29 bias on u_v also works; the PWM then never saturates."""
    d, x0 = build_tras(parameters="inteco", pairing="physical", controller="qc3", alpha_pitch=alpha,
                       alpha_azimuth=alpha, L=5.0, hover_bias=0.29)
    assert d.params["pitch.ctrl.u_ff"] == 0.29 and d.params["azimuth.ctrl.u_ff"] == 0.0  # the main rotor's channel
    m = tras_metrics(simulate(d, x0, grid=Grid(dt=1e-4, T=140.0), config=SimConfig(decimation=10)))
    assert m["pitch_rms"] < 2e-3 and m["azimuth_rms"] < 5e-3 and m["edges_settled"] == m["edges"] >= 3
    assert m["sat_uv"] == 0.0 and m["sat_uh"] == 0.0
