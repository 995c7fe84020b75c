"""Two people (issue 31, item 4): the HKB transition by averaging and from the full model's
Floquet multipliers, and the locked states of any dyad."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import assert_one_line_error
from hkbproof.dyad.locking import dyad_states
from hkbproof.dyad.transition import Pair, antiphase, averaged, averaged_critical_frequency, critical_frequency
from hkbproof.errors import InputError
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState

HKB = HKBCoupling(a=-1.0, b=10.0, c=0.001)


@pytest.mark.parametrize("omega", [0.6, 1.0, 1.7])
def test_averaged_equation_is_hkbs(omega: float) -> None:
    pair = Pair(alpha=1.0, beta=1.0, gamma=0.1, omega=omega, coupling=HKB)
    r2 = 0.4 / (1 + 3 * omega**2)
    h = averaged(pair)
    assert h.r**2 == pytest.approx(r2)
    assert h.a == pytest.approx(-0.001 * (-1 + 10 * r2 / 2), rel=1e-12)  # a_H = -c (a + b r^2 / 2)
    assert h.b == pytest.approx(0.001 * 10 * r2 / 8, rel=1e-12)  # b_H = c b r^2 / 8
    assert h.rest < 1e-15 and h.antiphase_stable == (omega < 1.0)


@pytest.mark.parametrize("gamma", [0.1, 0.3])
def test_averaged_critical_frequency_has_the_closed_form(gamma: float) -> None:
    pair = Pair(alpha=1.0, beta=2.0, gamma=gamma, omega=1.0, coupling=HKB)
    assert averaged_critical_frequency(pair) == pytest.approx(math.sqrt((40 * gamma - 1) / 6), rel=1e-9)


def test_a_linear_velocity_coupling_has_no_second_harmonic_and_fsc_is_refused() -> None:
    h = averaged(Pair(alpha=1.0, beta=1.0, gamma=0.1, omega=1.0, coupling=PartialState(c1=0.0, c2=0.01)))
    assert h.a == pytest.approx(0.01) and abs(h.b) < 1e-15  # phi' = -c2 sin phi: in-phase only
    with pytest.raises(InputError, match="acting on the acceleration only"):
        averaged(Pair(alpha=1.0, beta=1.0, gamma=0.1, omega=1.0, coupling=FullState(c=0.1)))


def test_the_full_model_loses_anti_phase_where_averaging_says_within_one_percent() -> None:
    pair = Pair(alpha=1.0, beta=1.0, gamma=0.1, omega=1.0, coupling=HKB)
    below, above = antiphase(pair.at(0.8)), antiphase(pair.at(1.25))
    assert below.stable and not above.stable
    assert below.closure < 1e-8 and np.min(np.abs(below.in_plane - 1)) < 1e-6  # the orbit's own multiplier
    w = critical_frequency(pair, 0.8, 1.25)
    assert w is not None and w == pytest.approx(1.0, rel=0.01)  # measured 1.00182 against the averaged 1
    # at the transition the transverse multiplier is 1: Newton kept in the anti-phase plane still closes the orbit
    at = antiphase(pair.at(w))
    assert at.closure <= 1e-9 and abs(np.max(np.abs(at.transverse)) - 1) < 1e-5


@pytest.mark.slow  # 16 starts of Newton shooting
def test_identical_dyad_is_bistable_below_the_transition_and_not_above() -> None:
    slow = dyad_states(Pair(alpha=1.0, beta=1.0, gamma=0.1, omega=0.8,
                            coupling=HKBCoupling(a=-1.0, b=10.0, c=0.01)).network())
    phases = {round(s.relative_phase_deg): s for s in slow.locked}
    assert set(phases) == {0, 180} and phases[0].stable and phases[180].stable
    assert abs(phases[0].multipliers[0] - 1) < 1e-5  # the trivial multiplier comes first
    fast = dyad_states(Pair(alpha=1.0, beta=1.0, gamma=0.1, omega=1.2,
                            coupling=HKBCoupling(a=-1.0, b=10.0, c=0.01)).network())
    assert [round(s.relative_phase_deg) for s in fast.locked if s.stable] == [0]


def test_a_detuned_dyad_locks_with_the_faster_person_ahead() -> None:
    from hkbproof.io import network_from_dict

    nodes = [{"id": "slow", "alpha": 1, "beta": 1, "gamma": 0.5, "omega": 0.8, "x0": [0.5, 0]},
             {"id": "fast", "alpha": 1, "beta": 1, "gamma": 0.5, "omega": 0.88, "x0": [-0.5, 0]}]
    net = network_from_dict({"adjacency": [[0, 1], [1, 0]], "nodes": nodes,
                             "graph": {"coupling": {"kind": "psc", "c1": 0.0, "c2": 0.3}}})
    (state,) = dyad_states(net).locked
    assert state.stable and -90 < state.relative_phase_deg < -1  # theta_slow - theta_fast < 0: the fast one leads
    assert 0.8 < 2 * np.pi / state.period < 0.88


@pytest.mark.slow  # the command end to end
def test_dyad_command_reports_states_and_refuses_what_it_cannot_do(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    node = {"alpha": 1, "beta": 1, "gamma": 0.1, "omega": 0.8, "x0": [0.3, 0.0]}
    path = tmp_path / "pair.json"
    path.write_text(json.dumps({"adjacency": [[0, 1], [1, 0]], "nodes": [{"id": "anna", **node}, {"id": "ben", **node}],
                                "graph": {"coupling": {"kind": "hkb", "a": -1, "b": 10, "c": 0.01}}}))
    res = run_cli("dyad", str(path), "--format", "json", "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert [round(s["relative_phase_deg"]) for s in d["locked"]] == [0, 180] and d["averaged"]["antiphase_stable"]
    assert all(len(s["multipliers"]) == 4 for s in d["locked"])
    assert (tmp_path / "out" / "dyad_potential.png").stat().st_size > 10_000
    assert_one_line_error(run_cli("dyad", "paper-6"), "the network must have two nodes, it has 6")
    assert_one_line_error(run_cli("dyad", str(path), "--coupling", "nc"), "uncoupled")


def test_nodes_without_a_limit_cycle_have_no_averaged_equation() -> None:
    with pytest.raises(InputError, match="no limit cycle"):
        averaged(Pair(alpha=1.0, beta=1.0, gamma=-0.1, omega=0.8, coupling=HKB))
