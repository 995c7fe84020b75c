"""The threshold ladder (`hkbproof.ladder`): limit cycles, Floquet exponents and the phase response
curve against closed forms; the MSF and the phase reduction against what theory fixes; the
observed thresholds against the issue's independent measurements; the command end to end."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import assert_one_line_error
from hkbproof.io import load_network
from hkbproof.ladder import observed, phase
from hkbproof.ladder.cycles import Node, floquet_exponents, limit_cycle
from hkbproof.ladder.msf import master_stability
from hkbproof.ladder.rung import Rung
from hkbproof.ladder.study import Ladder, cycle_box
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState

WEAK = Node(alpha=0.02, beta=0.02, gamma=0.01, omega=1.0)  # nearly harmonic: closed forms hold to O(gamma)
PAPER_NODE = Node(alpha=0.46, beta=1.16, gamma=0.58, omega=0.31)  # node 1 of paper-6


def test_weakly_nonlinear_cycle_matches_averaging() -> None:
    c = limit_cycle(WEAK)
    r = 2 * np.sqrt(WEAK.gamma / (WEAK.alpha + 3 * WEAK.beta * WEAK.omega**2))  # averaging's amplitude
    assert c.period == pytest.approx(2 * np.pi / WEAK.omega, rel=1e-3)
    assert c.amplitude[0] == pytest.approx(r, rel=2e-2)
    assert c.orbit[0, 1] == pytest.approx(0.0, abs=1e-9) and c.orbit[0, 0] > 0  # phase 0 at the largest x1
    # near-harmonic PRC: Z ~ (-sin theta, -cos theta) / r (the isochrons are rays)
    theta = 2 * np.pi * np.arange(c.orbit.shape[0]) / c.orbit.shape[0]
    assert np.abs(c.prc[:, 0] + np.sin(theta) / r).max() < 0.05 / r
    assert c.check < 1e-6


@pytest.mark.parametrize("node", [WEAK, PAPER_NODE])
def test_floquet_exponents_meet_liouville_and_the_neutral_phase(node: Node) -> None:
    c = limit_cycle(node)
    free = floquet_exponents(c, np.zeros((2, 2)))
    assert abs(free[0]) < 1e-7  # the phase direction is neutral
    trace = np.mean(node.gamma - node.alpha * c.orbit[:, 0] ** 2 - 3 * node.beta * c.orbit[:, 1] ** 2)
    assert free.sum() == pytest.approx(trace, rel=1e-4)
    for k in (0.1, 5.0, 60.0):  # fsc shifts both exponents by -K exactly, however strong (no underflow)
        assert floquet_exponents(c, k * np.eye(2)) == pytest.approx(free - k, abs=1e-6 * max(1.0, k))


def test_no_limit_cycle_is_an_input_error() -> None:
    from hkbproof.errors import InputError

    with pytest.raises(InputError, match="no attracting limit cycle"):
        limit_cycle(Node(alpha=1.0, beta=1.0, gamma=-0.1, omega=1.0))


def test_msf_fsc_every_scale_and_repulsive_hkb_never() -> None:
    net = load_network("paper-6")
    fsc = master_stability(net, FullState(c=1.0))
    assert fsc.every_scale and fsc.Lambda == pytest.approx(-fsc.K, rel=1e-5)
    repulsive = master_stability(net, HKBCoupling(a=1.0, b=-1.0, c=1.0))  # -c a < 0: velocity anti-damping
    assert repulsive.scale is None and repulsive.unstable


def test_two_node_phase_model_locks_exactly_at_the_detuning() -> None:
    # psi' = dw - 2 s h1 sin(psi) locks iff s >= dw / (2 h1): the continuation must find it
    two = phase.PhaseModel(frequency=np.array([1.0, 1.3]), source=np.array([0, 1]), target=np.array([1, 0]),
                           weight=np.ones(2), modes=np.array([0, -0.5j * 0.8, 0]), cycle=limit_cycle(WEAK))
    assert two.h1 == pytest.approx(0.8)
    lock = phase.locking_threshold(two)
    assert lock.scale == pytest.approx(0.3 / (2 * 0.8), rel=1e-5)
    check = phase.kuramoto_bounds(two)
    assert check.necessary == pytest.approx(check.sufficient) == pytest.approx(lock.scale, rel=1e-5)


@pytest.mark.parametrize("coupling", [FullState(c=1.0), PartialState(c1=1.0, c2=1.0),
                                      HKBCoupling(a=-1.0, b=-1.0, c=1.0)], ids=lambda c: c.kind)
def test_phase_rung_meets_the_simulation_where_its_assumptions_hold(coupling) -> None:  # type: ignore[no-untyped-def]
    """Two identical nodes but for a 5 % detuning of omega: weak coupling, near-identical
    cycles, so the reduced model's locking threshold is the simulated one up to O(s) corrections
    (measured: fsc 0.0228 against 0.0211, psc 0.0496 against 0.0446, hkb 0.0118 against 0.0123)."""
    net = load_network("paper-6")
    a, b, g, w = (float(np.mean(v)) for v in (net.alpha, net.beta, net.gamma, net.omega))
    two = net.replace(adjacency=np.array([[0.0, 1.0], [1.0, 0.0]]), alpha=np.full(2, a), beta=np.full(2, b),
                      gamma=np.full(2, g), omega=np.array([0.95 * w, 1.05 * w]), x0=net.x0[:2], node_ids=("p", "q"))
    predicted = phase.locking_threshold(phase.phase_model(two, coupling)).scale
    seen = observed.observed_thresholds(two, coupling, cycle_box(two), members=4, T=600.0,
                                        grid=np.geomspace(1e-3, 3.0, 31)).thresholds["lock"]
    assert seen is not None and predicted == pytest.approx(seen, rel=0.15)


@pytest.mark.parametrize("coupling", [FullState(c=1.0), PartialState(c1=1.0, c2=1.0),
                                      HKBCoupling(a=-1.0, b=-1.0, c=1.0)], ids=lambda c: c.kind)
def test_paper6_phase_rung_within_dorfler_bullo(coupling) -> None:  # type: ignore[no-untyped-def]
    model = phase.phase_model(load_network("paper-6"), coupling)
    assert model.h(np.zeros(1))[0] == pytest.approx(0.0, abs=1e-10)  # H(0) = 0: in-phase feels no coupling
    assert model.h1 > 0 and model.sine_share > 0.9
    check = phase.kuramoto_bounds(model)
    assert check.consistent, check
    lock = phase.locking_threshold(model)
    assert lock.scale is not None and lock.scale > 0
    # a tampered model: frequencies spread twice as far need a larger scale
    mean = model.frequency.mean()
    wider = dataclasses.replace(model, frequency=mean + 2 * (model.frequency - mean))
    assert phase.locking_threshold(wider).scale > lock.scale  # type: ignore[operator]


def test_phase_arc_tells_locked_from_slipping() -> None:
    t = np.arange(6000) * 0.05
    locked = np.stack([np.sin(0.5 * t), np.sin(0.5 * t + 0.4 + 0.2 * np.sin(0.01 * t))])
    slipping = np.stack([np.sin(0.5 * t), np.sin(0.52 * t)])  # drifts 0.02 rad/s: 2.7 rad over the 135 s tail
    fast = np.stack([np.sin(0.5 * t), np.sin(0.6 * t)])
    arcs = observed._phase_arc(np.stack([locked, slipping, fast]))
    assert arcs[0] < 0.5 and arcs[2] > 2 * np.pi
    assert arcs[1] == pytest.approx(0.02 * 0.45 * t[-1], rel=0.05)  # the drift over the tail window


@pytest.mark.parametrize(("name", "coupling", "criterion", "value"), [
    ("paper-6", FullState(c=1.0), "lock", 0.19), ("paper-6", PartialState(c1=1.0, c2=1.0), "lock", 0.41),
    ("paper-5", FullState(c=1.0), "lock", 0.15), ("paper-5", PartialState(c1=1.0, c2=1.0), "first", 0.058)])
def test_observed_locking_from_x0_matches_the_independent_measurement(name, coupling, criterion, value) -> None:  # type: ignore[no-untyped-def]
    """The issue's numbers (another simulator, T = 600, from the preset x0): paper-6 locks from fsc
    0.19 and psc 0.41, paper-5 from fsc 0.15 and psc 0.058 (first locking: it unlocks again at 0.1)."""
    net = load_network(name)
    obs = observed.observed_thresholds(net, coupling, cycle_box(net), members=1, T=600.0)
    found = obs.thresholds["lock"] if criterion == "lock" else obs.first["lock"]
    assert found == pytest.approx(value, rel=0.06)
    if criterion == "first":
        assert obs.relapses["lock"]


def test_conservativeness_compares_like_with_like() -> None:
    def rung(method: str, status: str, scale: float | None) -> Rung:
        return Rung(method=method, status=status, scale=scale, strengths=None, notion="", box=None, detail="")  # type: ignore[arg-type]

    rungs = (rung("observed: eta", "estimate", 2.0), rung("observed: lock", "estimate", 0.2),
             rung("QUAD", "conditional", 1.0), rung("QUAD: ε ≤ 5% of the box", "conditional", 30.0),
             rung("contraction", "none", 0.5), rung("linear (MSF)", "estimate", 0.01))
    lad = Ladder(network=load_network("paper-6"), direction=FullState(c=1.0), rungs=rungs, observed=None,  # type: ignore[arg-type]
                 linear=None, phase=None, kuramoto=None)  # type: ignore[arg-type]
    assert lad.conservativeness == pytest.approx(15.0)  # 30 / 2: eps at the eta level over observed eta
    assert lad.reach == pytest.approx(5.0)  # 1.0 / 0.2: an uncertified contraction does not count


def test_rung_strengths_are_the_numbers_along_the_ray() -> None:
    from hkbproof.ladder.rung import strengths_at as _strengths
    assert _strengths(FullState(c=1.0), 2.0) == {"c": 2.0}  # fsc's Gamma (a list) is not a strength
    assert _strengths(PartialState(c1=1.0, c2=0.5), 2.0) == {"c1": 2.0, "c2": 1.0}
    assert _strengths(FullState(c=1.0), None) is None


@pytest.mark.slow
def test_thresholds_command_end_to_end(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    res = run_cli("thresholds", "paper-6", "--coupling", "psc", "--members", "2", "--T", "200", "--quiet",
                  "--format", "json", "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    data = res.json()
    methods = [r["method"] for r in data["rungs"]]
    assert methods[:5] == ["observed: eta", "observed: rho", "observed: lock", "linear (MSF)", "phase reduction"]
    assert "QUAD" in methods and "contraction" not in methods  # contraction: fsc on complete graphs only
    rung = {r["method"]: r for r in data["rungs"]}
    # the box proven at QUAD's first certified scale (node-wise sets there): proven, no box assumed
    assert rung["QUAD, proven box"]["status"] == "proven"
    assert rung["QUAD, proven box"]["scale"] == pytest.approx(rung["QUAD"]["scale"])
    assert data["proven_reach"] == pytest.approx(data["reach"])
    for r in data["rungs"]:
        assert set(r) == {"method", "status", "scale", "strengths", "notion", "box", "detail"}
        assert r["status"] in ("proven", "conditional", "estimate", "none")
        assert r["method"].startswith(("QUAD", "contraction")) or r["status"] in ("estimate", "none")
    assert json.loads((tmp_path / "thresholds.json").read_text())["coupling"] == "psc"
    assert (tmp_path / "ladder.png").stat().st_size > 10_000
    assert "## The ladder" in (tmp_path / "thresholds.md").read_text()


@pytest.mark.parametrize(("args", "fragment"), [(("--members", "0"), "--members"), (("--box", "1,-2"), "--box"),
                                                (("--coupling", "nc"), "no ray"),
                                                (("--c", "0"), "no direction"),
                                                (("--entrain-amplitude", "1", "--entrain-frequency", "2"),
                                                 "entrained by a common drive")])
def test_thresholds_bad_input_is_one_line(run_cli, args, fragment) -> None:  # type: ignore[no-untyped-def]
    res = run_cli("thresholds", "paper-6", *args)
    assert_one_line_error(res, fragment)


def test_floquet_exponents_of_many_gains_at_once_match_one_at_a_time() -> None:
    """The stacked integration (one copy of the orbit, every gain's fundamental matrix beside it)
    gives each gain's exponents as its own integration does."""
    c = limit_cycle(PAPER_NODE)
    gains = np.array([k * g for k in (0.0, 0.3, 4.0) for g in (np.eye(2), np.array([[0.0, 0.0], [1.0, 0.5]]))])
    together = floquet_exponents(c, gains)
    assert together.shape == (len(gains), 2)
    for g, row in zip(gains, together, strict=True):
        assert floquet_exponents(c, g) == pytest.approx(row, abs=1e-8)
