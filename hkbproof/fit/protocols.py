"""The regressions behind `fit`: one coupling protocol fitted to smoothed positions,
velocities and accelerations, with standard errors and blocked cross-validation.

Given the position p, velocity x2 and acceleration of every node, eq. networkeq's second row

    x2' = -(alpha_i p^2 + beta_i x2^2 - gamma_i) x2 - omega_i^2 p + u_i2

is linear in (alpha_i, beta_i, gamma_i, omega_i^2) and, for a coupling acting on the
acceleration only (NC, PSC eq. gsipvc, HKB eq. gshkbc), in the coupling's coefficients
(`regression_basis`): one least-squares problem, each node's four parameters its own, the
coupling's shared.  It is solved by weighted least squares with each node's weight the
inverse of its residual variance from a first unweighted pass (the nodes' noise levels
differ), through the Schur complement of the node blocks (memory O(M N), not O(M N^2)).

FSC (eq. gsldc) also moves the position, x1' = x2 - c (L_N x1): the velocity state is
x2 = x1' + c (L_N x1), not the derivative of the position.  For a given c the problem is
linear again, so c is found by profiling: the Gaussian profile likelihood
sum_i log RSS_i(c) is minimised over c (a grid, then bounded Brent).

ENTRAINED ("entrained, uncoupled") is no coupling plus a drive a sin(w t) + b cos(w t) shared
by every person (`fit.drive`): linear in (a, b) for a given w, and w profiled the same way,
from the periodogram peak of the NC residual.  It is a candidate so that a common rhythm (a
metronome) is explained by a drive, not mistaken for coupling.

Standard errors: the residuals of smoothed derivatives are correlated in time, so the
covariance is the cluster-robust sandwich H^-1 (sum_b s_b s_b^T) H^-1 with time blocks b of
one derivative window as clusters (for FSC with the profile's c column added by a numerical
derivative).  Cross-validation holds out contiguous blocks of time (`folds` of them), with
a margin of half a derivative window on each side left out of the training rows, and scores
each protocol by the mean squared acceleration error on the held-out rows over each node's
acceleration variance (the fraction of variance not predicted).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import minimize_scalar

from hkbproof.fit import drive
from hkbproof.model import graphs
from hkbproof.model.couplings import COUPLING_KINDS, COUPLINGS, Coupling, NoCoupling
from hkbproof.model.network import Entrainment

NODE_COEFFICIENTS = ("alpha", "beta", "gamma", "omega^2")
FSC_C_MAX = 10.0  # profile search range [0, FSC_C_MAX] for the FSC strength
ENTRAINED = "entrained"


@dataclasses.dataclass(frozen=True)
class Protocol:
    """What a report says of a candidate: a coupling of `model.couplings`, or ENTRAINED."""

    kind: str
    short: str
    label: str
    coefficients: tuple[str, ...]  # the names of ProtocolFit.theta
    normalisation: str = ""


PROTOCOLS = {**{k: Protocol(k, c.short, c.label, c.coefficients, c.normalisation) for k, c in COUPLINGS.items()},
             ENTRAINED: Protocol(ENTRAINED, "NC + drive", "entrained, uncoupled (a common drive, no coupling)",
                                 drive.COEFFICIENTS)}
PROTOCOL_KINDS = (*COUPLING_KINDS, ENTRAINED)
FIT_KINDS = ("auto", *PROTOCOL_KINDS)  # what `fit --coupling` accepts: auto chooses by cross-validation


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class FitData:
    """The rows the fit uses: their times t (M,) from the record's first sample, smoothed
    positions, velocities, accelerations (M, N), the graph, the time block of every row (M,)
    for the sandwich, and the cross-validation folds (M,)."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    adjacency: np.ndarray
    blocks: np.ndarray
    folds: np.ndarray
    margin: int  # rows left out of training on each side of a held-out fold

    @property
    def scale(self) -> np.ndarray:
        """Each node's acceleration variance (N,): the yardstick of every error."""
        return self.a.var(axis=0)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Design:
    """G (M, N, 4) node features, F (M, N, k) coupling features, target y (M, N)."""

    G: np.ndarray
    F: np.ndarray
    y: np.ndarray
    x2: np.ndarray  # the velocity state (M, N) this design assumes


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class ProtocolFit:
    """One protocol fitted to all rows, and its cross-validation."""

    kind: str
    coupling: Coupling
    theta: np.ndarray  # the protocol's coefficients (k,), named by PROTOCOLS[kind].coefficients
    nodes: np.ndarray  # (N, 4): alpha, beta, gamma, omega^2
    cov: np.ndarray  # (4N + k, 4N + k): node blocks first, then the coupling
    residuals: np.ndarray  # (M, N) acceleration residuals
    x2: np.ndarray  # (M, N) the velocity state
    cv_folds: np.ndarray  # (K,)
    entrainment: Entrainment | None = None  # the drive of ENTRAINED

    @property
    def protocol(self) -> Protocol:
        return PROTOCOLS[self.kind]

    @property
    def cv_error(self) -> float:
        """The held-out score: the median over folds (one fold that holds the start of the
        record, or a transient, must not decide the protocol: its error can be 200x the others')."""
        return float(np.median(self.cv_folds))

    @property
    def cv_spread(self) -> float:
        """The folds' robust spread: 1.4826 x their median absolute deviation."""
        return robust_sigma(self.cv_folds)

    @property
    def n_coefficients(self) -> int:
        return int(self.theta.size)

    def node_stderr(self) -> np.ndarray:
        """(N, 4) standard errors of alpha, beta, gamma, omega^2."""
        n = self.nodes.shape[0]
        return np.sqrt(np.maximum(np.diag(self.cov)[:4 * n], 0)).reshape(n, 4)

    def coupling_cov(self) -> np.ndarray:
        n4 = 4 * self.nodes.shape[0]
        return self.cov[n4:, n4:]


def node_features(p: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """(M, N, 4): the terms of eq. hkbInternalDynamics multiplying alpha, beta, gamma, omega^2."""
    out = np.empty((*p.shape, 4))
    out[..., 2] = x2
    np.multiply(p * p, x2, out=out[..., 0])
    out[..., 0] *= -1
    np.multiply(x2 * x2, x2, out=out[..., 1])
    out[..., 1] *= -1
    np.negative(p, out=out[..., 3])
    return out


def linear_design(cls: type[Coupling], data: FitData) -> Design:
    x = np.stack([data.p, data.v], axis=-1)
    F, _ = cls.regression_basis(data.adjacency, x)
    return Design(G=node_features(data.p, data.v), F=F, y=data.a, x2=data.v)


def position_design(cls: type[Coupling], data: FitData, c: float) -> Design:
    """The design at strength c of a coupling that moves the position (FSC): with
    u = -(L_N x) Gamma^T, x2 = x1' + Gamma_11 L_N x1 and x2' = x1'' + Gamma_11 L_N x1'."""
    gam = cls.from_coefficients([c]).gamma()
    assert gam is not None and gam[0, 1] == 0.0
    ln = graphs.normalised_laplacian(data.adjacency)
    lp, lv = data.p @ ln.T, data.v @ ln.T
    x2 = data.v + gam[0, 0] * lp
    x2dot = data.a + gam[0, 0] * lv
    y = x2dot + gam[1, 0] * lp + gam[1, 1] * (x2 @ ln.T)
    return Design(G=node_features(data.p, x2), F=np.zeros((*x2.shape, 0)), y=y, x2=x2)


# ---------------------------------------------------------------- weighted least squares

def _scales(d: Design) -> tuple[np.ndarray, np.ndarray]:
    """Column scales (N, 4) and (k,) so that the normal equations are well conditioned."""
    sg = np.sqrt((d.G**2).mean(axis=0))
    sf = np.sqrt((d.F**2).mean(axis=(0, 1)))
    return np.where(sg > 0, sg, 1.0), np.where(sf > 0, sf, 1.0)


def solve(d: Design, rows: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(nodes (N, 4), theta (k,)) minimising sum_i w_i sum_rows r_i^2, by eliminating the node
    blocks (Schur complement)."""
    sg, sf = _scales(d)
    G, F, y = d.G[rows] / sg, d.F[rows] / sf, d.y[rows]
    n, k = G.shape[1], F.shape[2]
    s_mat = np.zeros((k, k))
    s_rhs = np.zeros(k)
    blocks = []
    for i in range(n):
        gi, fi, yi, w = G[:, i], F[:, i], y[:, i], weights[i]
        a_ii = w * gi.T @ gi
        b_i = w * gi.T @ fi
        r_i = w * gi.T @ yi
        sol = np.linalg.lstsq(a_ii, np.column_stack([r_i, b_i]), rcond=None)[0]
        blocks.append(sol)
        s_mat += w * fi.T @ fi - b_i.T @ sol[:, 1:]
        s_rhs += w * fi.T @ yi - b_i.T @ sol[:, 0]
    theta = np.linalg.lstsq(s_mat, s_rhs, rcond=None)[0] if k else np.zeros(0)
    nodes = np.array([b[:, 0] - b[:, 1:] @ theta for b in blocks])
    return nodes / sg, theta / sf


def residuals(d: Design, nodes: np.ndarray, theta: np.ndarray) -> np.ndarray:
    return d.y - np.einsum("mnj,nj->mn", d.G, nodes) - d.F @ theta


def fgls(d: Design, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two-step feasible weighted least squares: (nodes, theta, weights)."""
    n = d.y.shape[1]
    nodes, theta = solve(d, rows, np.ones(n))
    var = residuals(d, nodes, theta)[rows].var(axis=0)
    weights = 1.0 / np.maximum(var, 1e-300)
    nodes, theta = solve(d, rows, weights)
    return nodes, theta, weights


def sandwich(d: Design, r: np.ndarray, weights: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """Cluster-robust covariance of (nodes..., theta) with time blocks as clusters."""
    n = d.G.shape[1]
    k = d.F.shape[2]
    dim = 4 * n + k
    bread = np.zeros((dim, dim))
    nb = int(blocks.max()) + 1
    scores = np.zeros((nb, dim))
    for i in range(n):
        jac = np.concatenate([d.G[:, i], d.F[:, i]], axis=1)  # (M, 4 + k)
        idx = np.r_[4 * i:4 * i + 4, 4 * n:dim]
        bread[np.ix_(idx, idx)] += weights[i] * jac.T @ jac
        contrib = weights[i] * jac * r[:, i:i + 1]
        for j, col in enumerate(idx):
            scores[:, col] += np.bincount(blocks, weights=contrib[:, j], minlength=nb)
    inv = np.linalg.pinv(bread)
    meat = scores.T @ scores * nb / max(nb - 1, 1)
    return inv @ meat @ inv


# ---------------------------------------------------------------- one protocol

def _node_rss(d: Design, rows: np.ndarray) -> np.ndarray:
    """Each node's residual sum of squares (N,) of its own least-squares fit (no shared
    coefficients), by batched normal equations on scaled columns."""
    g, y = d.G[rows], d.y[rows]
    sg = np.sqrt((g**2).mean(axis=0))
    g = g / np.where(sg > 0, sg, 1.0)
    gram = np.einsum("mni,mnj->nij", g, g)
    rhs = np.einsum("mni,mn->ni", g, y)
    theta = np.linalg.solve(gram, rhs[..., None])[..., 0]
    r = y - np.einsum("mni,ni->mn", g, theta)
    return (r**2).sum(axis=0)


def _profile(cls: type[Coupling], data: FitData, rows: np.ndarray, near: float | None = None) -> float:
    """The strength c of a position-moving coupling minimising sum_i log RSS_i(c): a grid on
    [0, FSC_C_MAX] then bounded Brent between the grid's neighbours of the best point, or
    Brent alone on [near / 3, 3 near] when a nearby solution is known (cross-validation)."""
    def objective(c: float) -> float:
        return float(np.log(np.maximum(_node_rss(position_design(cls, data, c), rows), 1e-300)).sum())

    if near is not None and near > 1e-3:
        lo, hi, start = near / 3, 3 * near, near
    else:
        grid = np.concatenate([[0.0], np.geomspace(1e-3, FSC_C_MAX, 15)])
        k = int(np.argmin([objective(c) for c in grid]))
        lo, hi, start = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)], grid[k]
    best = minimize_scalar(objective, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6 * max(hi, 1e-3)})
    return float(best.x) if best.fun <= objective(start) else float(start)


def drive_design(data: FitData, w: float) -> Design:
    """NC with the drive a sin(w t) + b cos(w t) as two shared columns."""
    d = linear_design(NoCoupling, data)
    return dataclasses.replace(d, F=drive.features(data.t, w, data.p.shape[1]))


def _profile_drive(data: FitData, rows: np.ndarray, near: float | None = None) -> float:
    """The drive frequency w minimising sum_i log RSS_i(w) (each person's weight fixed by the
    NC fit), by bounded Brent within `drive.search_interval` of `near` or of the periodogram
    peak of the NC residual."""
    nc = linear_design(NoCoupling, data)
    nodes, theta, weights = fgls(nc, rows)
    if near is None:
        near = drive.frequency_guess(data.t[rows], residuals(nc, nodes, theta)[rows])

    def objective(w: float) -> float:
        d = drive_design(data, w)
        r = residuals(d, *solve(d, rows, weights))[rows]
        return float(np.log(np.maximum((r**2).sum(axis=0), 1e-300)).sum())

    lo, hi = drive.search_interval(data.t, near)
    best = minimize_scalar(objective, bounds=(lo, hi), method="bounded", options={"xatol": 1e-9 * hi})
    return float(best.x) if best.fun <= objective(near) else near


def _shared(kind: str, theta: np.ndarray) -> np.ndarray:
    """The coefficients that multiply the design's shared columns F."""
    if kind == ENTRAINED:
        return theta[:2]
    return np.zeros(0) if COUPLINGS[kind].moves_position else theta


def _fit_rows(kind: str, data: FitData, rows: np.ndarray,
              near: float | None = None) -> tuple[Design, np.ndarray, np.ndarray, np.ndarray]:
    """(design, nodes, theta, weights) fitted on `rows` (`near`: a strength or a drive
    frequency to profile around)."""
    if kind == ENTRAINED:
        w = _profile_drive(data, rows, near)
        d = drive_design(data, w)
        nodes, theta, weights = fgls(d, rows)
        return d, nodes, np.append(theta, w), weights
    cls = COUPLINGS[kind]
    if cls.moves_position:
        c = _profile(cls, data, rows, near)
        d = position_design(cls, data, c)
        nodes, _, weights = fgls(d, rows)
        return d, nodes, np.array([c]), weights
    d = linear_design(cls, data)
    nodes, theta, weights = fgls(d, rows)
    return d, nodes, theta, weights


def _position_column(cls: type[Coupling], data: FitData, nodes: np.ndarray, c: float) -> np.ndarray:
    """-d r / d c (M, N, 1) at fixed node parameters: the profile's c as a regressor."""
    h = 1e-5 * max(abs(c), 1e-2)
    r_plus = residuals(position_design(cls, data, c + h), nodes, np.zeros(0))
    r_minus = residuals(position_design(cls, data, max(c - h, 0.0)), nodes, np.zeros(0))
    return -((r_plus - r_minus) / (c + h - max(c - h, 0.0)))[..., None]


def fit_protocol(kind: str, data: FitData) -> ProtocolFit:
    """Protocol `kind` (PROTOCOL_KINDS) fitted to every row, with its standard errors and fold errors."""
    every = np.ones(data.p.shape[0], dtype=bool)
    d, nodes, theta, weights = _fit_rows(kind, data, every)
    r = residuals(d, nodes, _shared(kind, theta))
    cov_design, near, ent = d, None, None
    coupling: Coupling
    if kind == ENTRAINED:
        n = data.p.shape[1]
        cov_design = dataclasses.replace(d, F=np.concatenate(
            [d.F, drive.frequency_derivative(data.t, float(theta[2]), float(theta[0]), float(theta[1]), n)], axis=2))
        near, ent, coupling = float(theta[2]), drive.entrainment(theta), NoCoupling()
    elif COUPLINGS[kind].moves_position:
        cls = COUPLINGS[kind]
        cov_design = dataclasses.replace(d, F=_position_column(cls, data, nodes, float(theta[0])))
        near, coupling = float(theta[0]), cls.from_coefficients(theta)
    else:
        coupling = COUPLINGS[kind].from_coefficients(theta)
    cov = sandwich(cov_design, r, weights, data.blocks)
    return ProtocolFit(kind=kind, coupling=coupling, theta=theta, nodes=nodes, cov=cov, residuals=r, x2=d.x2,
                       cv_folds=cross_validate(kind, data, near), entrainment=ent)


def cross_validate(kind: str, data: FitData, near: float | None = None) -> np.ndarray:
    """Held-out error of each fold (K,): mean over nodes of MSE_i / var(x1''_i)."""
    m = data.p.shape[0]
    idx = np.arange(m)
    out = []
    for f in range(int(data.folds.max()) + 1):
        test = data.folds == f
        lo, hi = idx[test].min(), idx[test].max()
        train = (idx < lo - data.margin) | (idx > hi + data.margin)
        d, nodes, theta, _ = _fit_rows(kind, data, train, near)
        r = residuals(d, nodes, _shared(kind, theta))
        out.append(float(((r[test] ** 2).mean(axis=0) / data.scale).mean()))
    return np.array(out)


def robust_sigma(values: np.ndarray) -> float:
    """1.4826 x the median absolute deviation: the standard deviation for normal values, and
    blind to one wild value."""
    v = np.asarray(values, dtype=float)
    return float(1.4826 * np.median(np.abs(v - np.median(v))))


def linearity_folds(fit: ProtocolFit, data: FitData) -> np.ndarray:
    """Held-out error of each fold (K,) of `fit`'s protocol with one more shared column, the
    cube of its fitted coupling term (F theta)^3 (Ramsey's RESET): a coupling that saturates
    or is otherwise not the model's shows as a lower error.  For a coupling acting on the
    acceleration only."""
    d = linear_design(COUPLINGS[fit.kind], data)
    d = dataclasses.replace(d, F=np.concatenate([d.F, (d.F @ fit.theta)[..., None] ** 3], axis=2))
    idx = np.arange(data.p.shape[0])
    out = []
    for f in range(int(data.folds.max()) + 1):
        test = data.folds == f
        lo, hi = idx[test].min(), idx[test].max()
        nodes, theta, _ = fgls(d, (idx < lo - data.margin) | (idx > hi + data.margin))
        out.append(float(((residuals(d, nodes, theta)[test] ** 2).mean(axis=0) / data.scale).mean()))
    return np.array(out)
