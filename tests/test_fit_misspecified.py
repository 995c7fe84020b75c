"""`fit` on couplings the model does not have (issue 28, item 6): a saturating coupling is
named in the verdict (RESET), and a short delay is absorbed into the strengths, as
`fit.diagnostics` documents.  The recordings come from a fixed-step RK4 integration of the
true coupling (the library's simulators know only the model's couplings)."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np
import pytest

from hkbproof.data.recordings import Recording, from_samples
from hkbproof.fit.estimate import FitSettings, fit_recording
from hkbproof.io import load_network
from hkbproof.model.network import Network, node_field

Term = Callable[[np.ndarray], np.ndarray]


def _record(net: Network, term: Term, *, T: float = 60.0, delay: float = 0.0, dt: float = 0.01, sub: int = 5,
            noise: float = 0.02, seed: int = 0) -> Recording:
    """Positions every dt of x'' = f_i(x_i) + term(x(t - delay)), the term frozen over each RK4
    step of dt / sub, plus white noise of `noise` times each person's amplitude."""
    h = dt / sub
    lag = round(delay / h)
    x = np.array(net.x0, dtype=float)
    past = deque([x.copy()] * (lag + 1), maxlen=lag + 1)
    out = []
    for step in range(round(T / dt) * sub):
        if step % sub == 0:
            out.append(x[:, 0].copy())
        u = term(past[0])
        t = step * h

        def f(s: float, y: np.ndarray, u: np.ndarray = u) -> np.ndarray:
            d = node_field(net, s, y)
            d[:, 1] += u
            return d

        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(t + h, x + h * k3))
        past.append(x.copy())
    p = np.array(out)
    p += noise * np.sqrt(2) * p.std(axis=0) * np.random.default_rng(seed).standard_normal(p.shape)
    return from_samples(np.arange(p.shape[0]) * dt, p, tuple(f"p{i}" for i in net.node_ids), source="misspecified")


def _mismatch(net: Network, response: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> Term:
    """u_i = -(1/N_i) sum_j a_ij response(D1_ij, D2_ij), D = x_i - x_j."""
    a = net.adjacency
    inv_n = 1.0 / (a > 0).sum(axis=1)

    def term(x: np.ndarray) -> np.ndarray:
        d1 = x[:, 0][:, None] - x[:, 0][None, :]
        d2 = x[:, 1][:, None] - x[:, 1][None, :]
        return -inv_n * (a * response(d1, d2)).sum(axis=1)

    return term


@pytest.fixture(scope="module")
def net():
    return load_network("paper-6")


def test_a_saturating_coupling_is_named_in_the_verdict(net):
    """u = -(1/N_i) sum_j a_ij 0.5 tanh(D2_ij / 0.5): fitted with the model's couplings, the
    cube of the fitted term lowers the held-out error by about 10 %: "does not explain"."""
    res = fit_recording(_record(net, _mismatch(net, lambda d1, d2: 0.5 * np.tanh(d2 / 0.5))),
                        settings=FitSettings(simulate=False))
    lin = res.diagnostics.linearity
    assert lin is not None and lin.rejects and lin.improvement > 0.05
    assert not res.diagnostics.explains and any("RESET" in r for r in res.diagnostics.reasons)
    assert res.diagnostics.to_dict()["linearity"]["rejects"] is True


def test_the_model_s_own_coupling_passes_reset_and_a_short_delay_moves_the_strengths(net):
    """PSC c1 = c2 = 1 passes RESET; with a 0.1 s delay it fits as an instantaneous PSC with
    c1 raised and c2 lowered (u(t - tau) ~ u(t) - tau u'(t)), as the diagnostics document."""
    psc = _mismatch(net, lambda d1, d2: d1 + d2)
    plain = fit_recording(_record(net, psc), settings=FitSettings(simulate=False))
    late = fit_recording(_record(net, psc, delay=0.1), settings=FitSettings(simulate=False))
    for res in (plain, late):
        assert res.chosen == "psc" and res.diagnostics.linearity is not None
        assert not res.diagnostics.linearity.rejects
    s0, s1 = plain.result.strengths, late.result.strengths
    assert s1["c1"].value > s0["c1"].value + 0.03 and s1["c2"].value < s0["c2"].value - 0.01
