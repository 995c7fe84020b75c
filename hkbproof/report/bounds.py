"""The report of `hkbproof bounds`: the status, the proven set node by node, the argument that
makes it forward invariant, what was checked and how, the tightness against a simulation,
and a figure per node."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from hkbproof.bounds.common import METHOD as COMMON
from hkbproof.bounds.common import THEOREM_COMMON
from hkbproof.bounds.energy_set import THEOREM_ENERGY, EnergyCertificate, EnergySet
from hkbproof.bounds.parallelogram import METHOD as PARALLELOGRAM
from hkbproof.bounds.parallelogram import THEOREM_PARALLELOGRAM, Parallelogram
from hkbproof.bounds.prove import ENERGY, NETWORK, THEOREM_NETWORK, THEOREM_NODEWISE, ProvenBounds
from hkbproof.bounds.sets import NetworkCertificate, NetworkQuadratic
from hkbproof.bounds.strip import THEOREM_STRIP
from hkbproof.bounds.study import BoundsStudy
from hkbproof.report.document import Block, Bullets, Document, Figure, Heading, Paragraph, Table, fmt
from hkbproof.simulation.integrate import Trajectory
from hkbproof.status import describe

MODEL = ("Node dynamics eq. hkbInternalDynamics with the entrainment of eq. hkbExtSig as a bounded input "
         "$|\\zeta(t)| \\le A_\\zeta$; couplings eq. gsldc (FSC), eq. gsipvc (PSC), eq. gshkbc (HKB), each normalised "
         "by $N_i$, the number of neighbours (an unweighted count, also in weighted graphs).")


def _pair(v: tuple[float, float] | None, digits: int = 4) -> str:
    return "–" if v is None else f"{fmt(v[0], digits)}, {fmt(v[1], digits)}"


def _form(q11: float, q12: float, q22: float) -> str:
    """$q11 x_1^2 + 2 q12 x_1 x_2 + q22 x_2^2$ with the sign of the cross term written once."""
    sign = "-" if q12 < 0 else "+"
    return f"${q11:.4g} x_1^2 {sign} {abs(2 * q12):.4g} x_1 x_2 + {q22:.4g} x_2^2$"


def _summary(study: BoundsStudy) -> list[Block]:
    b, net = study.bounds, study.network
    ent = net.entrainment
    rows = [("status", f"**{study.status}**"),
            ("method", b.method),
            ("coupling", f"{net.coupling.label} ({net.coupling.describe()}), eq. {net.coupling.equation}"),
            ("entrainment", "none" if ent is None
             else f"$|\\zeta| \\le {ent.amplitude:g}$ (any signal, not only the sine)"),
            ("proven box $p_M$, $v_M$", _pair(None if b.box is None else b.box.pair)),
            (f"simulated sup from $x_0$ over [0, {study.T:g}] s", _pair(study.simulated) if study.diverged is None
             else f"– ({study.diverged})"),
            ("tightness (proven / simulated)", _pair(study.tightness, 3)),
            ("proven velocity bound (velocity strip)", "–" if b.strip is None else
             f"$|x_{{i2}}(t)| \\le$ {fmt(b.strip.bound, 5)} for all t, any positions"
             + ("" if study.velocity_tightness is None else f" ({fmt(study.velocity_tightness, 3)} x the run's)")),
            ("$x_0$ inside the proven set", "yes" if b.contains_x0 else "no" if b.proven else "–"),
            ("time of the proof", f"{study.seconds:.1f} s")]
    blocks: list[Block] = [Paragraph(f"Status: **{describe(study.status)}**."),
                           Table(("quantity", "value"), tuple(rows), caption="Result")]
    if b.reason:
        blocks.append(Paragraph(f"**Not proven.** {b.reason}."))
        if b.strip is not None:
            blocks.append(Paragraph(
                f"**Proven nonetheless: the velocities.** Every trajectory that starts with $|x_{{i2}}| \\le$ "
                f"{fmt(b.strip.bound, 5)} at every node keeps it for all $t \\ge 0$, whatever the positions (the "
                "velocity strip, below). The positions are not bounded by it, so no certificate can use it alone."))
    if study.tightness is not None and max(study.tightness) > 2:
        blocks.append(Paragraph(_why_loose(study)))
    return blocks


def _why_loose(study: BoundsStudy) -> str:
    if study.bounds.method == ENERGY:
        return ("The proven box is more than twice the simulated sup. The level $R$ must exceed every state where "
                "the energy can still grow, states far from the run (one node far out, the others near rest), and "
                "the level set reaches far in one node's position: its quartic weight $\\lambda \\alpha_i / 4$ is "
                "small, and the energy has one free parameter ($\\lambda$; the cancellation of the coupling's work "
                "fixes the rest).")
    if study.bounds.method == PARALLELOGRAM:
        return ("The proven box is more than twice the simulated sup. One parallelogram serves every node at every "
                "strength, so it is sized by the node that needs the largest one (the weakest damping beside the "
                r"strongest pumping $\gamma_i$), and its velocity extent $(Z + c_1 X)/c_2$ is reached only at its "
                "corners, where no orbit goes; the price of holding along the whole ray.")
    if study.bounds.method == NETWORK:
        return ("The proven box is more than twice the simulated sup. A sum-type set $V \\le R$ contains states in "
                "which one node carries the whole level; the node sets inside it remove most of that, but their "
                "budget argument is a worst case over the neighbours' states.")
    return ("The proven box is more than twice the simulated sup: the worst case over all admissible inputs is far "
            "from what the neighbours do along the run.")


TABLE_NODES = 45  # rows of the per-node tables (every node is in the JSON)
FIGURE_NODES = 12  # nodes drawn, one figure each


def _first(n: int) -> str:
    """The caption's note when a table shows only the first TABLE_NODES of n nodes."""
    return f"; the first {TABLE_NODES} of {n} nodes (every node in the JSON)" if n > TABLE_NODES else ""


def _nodes(study: BoundsStudy) -> list[Block]:
    b = study.bounds
    if not b.proven:
        return []
    sims = study.node_simulated()
    if b.method in (ENERGY, PARALLELOGRAM):
        table = Table(("node", "box $p_i$, $v_i$", "simulated sup"), tuple(
            (str(nb.id), _pair(None if nb.box is None else nb.box.pair), "–" if sims is None else _pair(sims[k]))
            for k, nb in enumerate(b.nodes[:TABLE_NODES])), caption=(
                "Each node's box on the network set: $|p_i|$ by a quartic bound from $V \\le R$ in arb (the largest "
                "tightened by a second SOS program), $|v_i|$ by the velocity strip" if b.method == ENERGY else
                "Each node's box: the bounding box of the parallelogram, rounded up" + _first(len(b.nodes))))
        return [Heading("The proven set, node by node"), table, *_energy_paragraph(b), *_parallelogram_paragraph(b)]
    rows = []
    for k, nb in enumerate(b.nodes[:TABLE_NODES]):
        s = nb.set
        rows.append((str(nb.id),
                     "–" if s is None else _form(s.q11, s.q12, s.q22),
                     "–" if s is None else fmt(s.level, 5), _pair(None if nb.box is None else nb.box.pair),
                     "–" if sims is None else _pair(sims[k]), _pair(nb.input_bound, 3),
                     "–" if nb.check is None else f"{nb.check.cells} cells"))
    blocks: list[Block] = [Heading("The proven set, node by node"), Table(
        ("node", "$W_i(x_1, x_2)$", "level $r_i$", "box $p_i$, $v_i$", "simulated sup", "input bound $|w_1|, |w_2|$",
         "arb check"), tuple(rows), caption="Node sets $\\{W_i \\le r_i\\}$ (floats printed to 4 digits; the JSON has "
                                            "them exactly). Input bound: the neighbours' part of the coupling "
                                            "(plus $A_\\zeta$) over their sets" + _first(len(b.nodes)))]
    if isinstance(b.network_set, NetworkQuadratic) and isinstance(b.certificate, NetworkCertificate):
        ns, cert = b.network_set, b.certificate
        p = ns.node_set
        blocks.append(Paragraph(
            f"Network set: $V(x) = \\sum_i N_i x_i^T P x_i \\le R$ with $P = [[{p.q11:.4g}, {p.q12:.4g}], "
            f"[{p.q12:.4g}, {p.q22:.4g}]]$, $R$ = {fmt(ns.level, 6)}; the proven set is its intersection with the "
            f"node sets $x_i^T P x_i \\le r_i$. Coupling: $\\lambda_2(L_N) \\ge$ {cert.lambda2:.6g}; "
            f"{len(cert.multipliers)} multipliers cover the means."))
    return blocks


def _parallelogram_paragraph(b: ProvenBounds) -> list[Block]:
    pi = b.network_set
    if not isinstance(pi, Parallelogram):
        return []
    return [Paragraph(
        rf"Network set: every node in $\Pi = \{{|x_1| \le X, |c_1 x_1 + c_2 x_2| \le Z\}}$ with $X$ = {fmt(pi.X, 6)}, "
        f"$Z$ = {fmt(pi.Z, 6)}, $(c_1, c_2)$ = ({fmt(pi.c1, 6)}, {fmt(pi.c2, 6)}); the same set scaled by $s$ "
        rf"($Z \to s Z$ with $(c_1, c_2) \to s (c_1, c_2)$) is proven at every strength on the ray: here "
        f"$Z / c_2$ = {fmt(pi.Z / pi.c2, 6)}. The JSON has the floats exactly.")]


def _energy_paragraph(b: ProvenBounds) -> list[Block]:
    if not isinstance(b.certificate, EnergyCertificate):
        return []
    ec = b.certificate
    sizes = ", ".join(str(k) for k in sorted({len(blk.basis) for blk in ec.problem.blocks}, reverse=True))
    return [Paragraph(
        f"Network set: the energy $V(x) \\le R$ of the next section with $\\lambda$ = {float(ec.set.lam):g}, "
        f"$R$ = {fmt(ec.set.level, 6)} ({fmt(ec.set.level / ec.estimated_level, 3)} x the level estimated "
        f"as critical by a local search, {fmt(ec.estimated_level, 5)}), intersected with the velocity strip. "
        f"Certificate: Gram matrices of sizes {sizes} in variables scaled by {ec.scale[0]:g} (positions) and "
        f"{ec.scale[1]:g} (velocities), smallest eigenvalue margin {ec.solution.margin:.3g} from Clarabel "
        f"({ec.solution.seconds:.0f} s), then checked exactly. The JSON has $V$ exactly.")]


def _argument(study: BoundsStudy) -> list[Block]:
    b = study.bounds
    blocks: list[Block] = [Heading("Why the set is forward invariant"), Paragraph(MODEL)]
    if b.method == NETWORK:
        blocks += [Paragraph(THEOREM_NETWORK), Paragraph(
            "Here $V = S \\bar x^T P \\bar x + \\sum_i N_i e_i^T P e_i$ ($\\bar x$ the $N_i$-weighted mean, "
            "$e_i = x_i - \\bar x$): the mean and the disagreement in one function, closing the loop between them. "
            "A product of node sets (the node-wise small gain) cannot close under this coupling: each node follows "
            "its neighbours' average, the loop gain is 1.")]
    elif b.method == ENERGY:
        blocks += [Paragraph(THEOREM_ENERGY), Paragraph(
            "Here $V = \\sum_i N_i W_i(x_i) + (\\lambda/2) \\sum_{ij} a_{ij} K(x_{i1} - x_{j1})$ with "
            "$W_i = v^2/2 + \\lambda p v + \\omega_i^2 p^2/2 + \\lambda \\alpha_i p^4/4 - \\lambda \\gamma_i p^2/2$ "
            "and "
            "$K(d) = \\int_0^d s \\kappa(s) ds$, $\\kappa(d) = -c (a + b d^2) \\ge 0$: along the field "
            "(derived by sympy, exact) $\\dot V = \\sum_i N_i h_i(x_i) - \\frac12 \\sum_{ij} a_{ij} \\kappa_{ij} "
            "(v_i - v_j)^2$, the coupling only dissipates. A product of node sets cannot work under this coupling "
            "(see below): the energy bounds the network as a whole.")]
    elif b.method == COMMON:
        blocks.append(Paragraph(THEOREM_COMMON))
    elif b.method == PARALLELOGRAM:
        blocks.append(Paragraph(THEOREM_PARALLELOGRAM))
    elif b.proven:
        blocks.append(Paragraph(THEOREM_NODEWISE))
        blocks.append(Paragraph(
            "Each node's coupling is split into its own part ($-d_i \\Gamma x_i$, $d_i = \\sum_j a_{ij}/N_i$: it "
            "stiffens and damps the node) and the neighbours' part (the input, bounded exactly by the support "
            "functions of their ellipses); the HKB coupling is bounded edge by edge over the node's own cell and the "
            "neighbour's box by interval arithmetic."))
    if b.strip is not None:
        blocks += [Paragraph("The velocity strip" + (" (intersected with the set above: it caps $v_M$)" if b.proven
                                                     else "") + f". {THEOREM_STRIP}"),
                   Table(("node", "smallest admissible $B$"), tuple(
                       (str(i), fmt(t, 5)) for i, t in zip(study.network.node_ids[:TABLE_NODES],
                                                           b.strip.thresholds[:TABLE_NODES], strict=True)),
                         caption="The velocity strip's threshold per node" + _first(len(b.nodes)))]
    return blocks


def _checks(study: BoundsStudy) -> list[Block]:
    b = study.bounds
    blocks: list[Block] = [Heading("What was checked, and how")]
    checks = b.checks or (() if b.strip is None else b.strip.checks)  # a proven set's checks include the strip's
    if checks:
        blocks.append(Table(("claim", "passed", "detail"),
                            tuple((c, "yes" if ok else "**NO**", d) for c, ok, d in checks),
                            caption="Re-checked in interval (python-flint arb) or exact arithmetic, independent of "
                                    "the search"))
    if b.method == ENERGY:
        bullets = ("Rigorous: the identity of the certificate, with its residual computed in exact rationals (the "
                   "model's floats and the solver's floats taken as the rationals they are) and absorbed into the Gram "
                   "matrices, whose positive definiteness is proven by a float Cholesky with its rounding bounded in "
                   "arb; the strip's margins and the position bounds in arb.",
                   "Not part of the proof: the local search that proposed the level, the solver's status and margin, "
                   "and the simulation, which only measures the tightness.")
    elif b.method == PARALLELOGRAM:
        bullets = (r"Rigorous: $c_1 X > Z$, and the rate $\dot z$ on the face $z = Z$ over a cover of "
                   r"$x_1 \in [-X, X]$ whose cells carry the face's $x_2$ range, every operation rounded outward "
                   "(numpy with one `nextafter` step per operation), for every node and the forcing bound.",
                   "Not part of the proof: the sampled search for $Z$, and the simulation, which only measures the "
                   "tightness.")
    else:
        bullets = (
            "Rigorous: every boundary inequality, over the whole level curve (a cover of the angle by intervals; cos, "
            "sin, sqrt in arb) and over every admissible input; the model's numbers enter as balls containing the "
            "exact values.",
            "Not part of the proof: the search that proposed the sets (floats, Nelder-Mead, sampled curves) and the "
            "simulation, which only measures the tightness.")
    blocks.append(Bullets(bullets))
    if b.attempts:
        blocks.append(Table(("method tried", "why it did not prove the bounds"), tuple(b.attempts)))
    blocks += _obstruction(study)
    if b.history:
        blocks.append(Paragraph("Node-wise iteration, $(p_M, v_M)$ per step: "
                                + "; ".join(_pair(h, 3) for h in b.history[:30])
                                + (" …" if len(b.history) > 30 else "") + "."))
    inside = study.stayed_inside()
    if inside is not None:
        blocks.append(Paragraph(f"The run from $x_0$ stayed inside the proven set: {'yes' if inside else '**NO**'}."))
    return blocks


def _obstruction(study: BoundsStudy) -> list[Block]:
    rows = study.product_obstruction()
    if not rows:
        return []
    blocked = [r for r in rows if r["min_gap"] > 0]
    text = ("Why no product of node sets can work here (an estimate: it trusts the simulated orbits). A "
            "forward-invariant product set containing $x_0$ contains the whole run, so node i's set reaches the "
            r"positive $x_1$-axis at some $x_1^* \ge X_i$ (the rightmost crossing of its orbit). There "
            r"$\dot x_{i2} = -\omega_i^2 x_1^* + \zeta + u_{i2}$, and the HKB coupling (eq. gshkbc) from neighbours "
            r"anywhere on their orbits pushes $u_{i2}$ up to $\sum_j (c a_{ij}/N_i) \max (-(a + b(x_1^* - y_{j1})^2) "
            r"y_{j2})$, growing like $(x_1^*)^2$. Where that exceeds $\omega_i^2 x_1^* + A_\zeta$ for every "
            r"$x_1^* \ge X_i$ (gap > 0), $\dot x_{i2}$ takes both signs at the set's boundary and the flow leaves it, "
            f"whatever the set's shape (Nagumo). This holds for {len(blocked)} of {len(rows)} nodes.")
    return [Paragraph(text), Table(("node", "$X_i$", r"min gap over $x_1^* \ge X_i$", "at $x_1^*$"),
                                   tuple((str(r["node"]), fmt(r["X"], 3), fmt(r["min_gap"], 3), fmt(r["at"], 3))
                                         for r in rows))]


def bounds_document(study: BoundsStudy, figs: Mapping[str, str]) -> Document:
    blocks = [*_summary(study), *_nodes(study), *_argument(study), *_checks(study)]
    names = [k for k in figs if k.startswith("bounds_node_")]
    if names or "bounds_velocity_strip" in figs:
        blocks.append(Heading("Figures"))
    if "bounds_velocity_strip" in figs:
        blocks.append(Figure(figs["bounds_velocity_strip"], "The largest velocity over the nodes along the run from "
                                                            "$x_0$, below the proven velocity strip."))
    for name in names:
        node = name.removeprefix("bounds_node_")
        blocks.append(Figure(figs[name], f"Node {node}: the proven set (solid), the last third of the run from "
                                         "$x_0$ (its limit set) and runs started on the boundary of the proven set "
                                         "(they stay inside)."))
    net = study.network
    return Document(title=f"hkbproof bounds: {net.name or 'network'}, {net.coupling.describe()}", blocks=tuple(blocks))


def _strip_figure(study: BoundsStudy) -> dict[str, Callable[[Path], None]]:
    strip, traj = study.bounds.strip, study.trajectory
    if strip is None or traj is None:
        return {}
    from hkbproof.report import figures

    def plot(stem: Path) -> None:
        fig, ax = figures.new_figure(6.0, 3.4)
        ax.plot(traj.t, np.abs(traj.x[:, :, 1]).max(axis=1), "-", color="C3", lw=1.0,
                label=r"run from $x_0$: $\max_i |x_{i2}(t)|$")
        ax.axhline(strip.bound, color="k", lw=1.6, label="proven velocity strip $B$")
        ax.set_xlabel("time $t$")
        ax.set_ylabel("velocity")
        ax.set_ylim(0, 1.15 * strip.bound)
        ax.legend(fontsize=8, loc="lower right", frameon=False)
        figures.save(fig, stem)

    return {"bounds_velocity_strip": plot}


def bounds_figures(study: BoundsStudy) -> dict[str, Callable[[Path], None]]:
    if not study.bounds.proven:
        return _strip_figure(study)
    from hkbproof.bounds.study import boundary_runs
    from hkbproof.report import figures

    cache: dict[str, list[Trajectory]] = {}

    def runs() -> list[Trajectory]:
        if "runs" not in cache:
            cache["runs"] = boundary_runs(study.network, study.bounds)
        return cache["runs"]

    def draw(k: int) -> Callable[[Path], None]:
        nb = study.bounds.nodes[k]

        def plot(stem: Path) -> None:
            fig, ax = figures.new_figure(6.0, 4.4)
            theta = np.linspace(0, 2 * np.pi, 400)
            if nb.set is not None:
                c = nb.set.boundary(theta)
                ax.plot(c[:, 0], c[:, 1], "-", color="k", lw=1.8, label="proven set")
            ns = study.bounds.network_set
            if isinstance(ns, Parallelogram):
                c = ns.vertices()[[0, 1, 2, 3, 0]]
                ax.plot(c[:, 0], c[:, 1], "-", color="k", lw=1.8, label="proven set (parallelogram)")
            elif isinstance(ns, EnergySet):
                if nb.box is not None:
                    pm, vm = nb.box.pair
                    ax.plot([-pm, pm, pm, -pm, -pm], [-vm, -vm, vm, vm, -vm], "-", color="k", lw=1.4,
                            label="proven box (energy set)")
            elif ns is not None:
                c = ns.node_set.with_level(ns.level / ns.counts[k]).boundary(theta)
                ax.plot(c[:, 0], c[:, 1], ":", color="0.5", lw=1.2, label="network set alone")
            if study.bounds.strip is not None:
                for sign in (1, -1):
                    ax.axhline(sign * study.bounds.strip.bound, color="0.3", lw=0.9, ls="--",
                               label="velocity strip" if sign > 0 else None)
            if study.trajectory is not None:
                x = study.trajectory.x[2 * study.trajectory.x.shape[0] // 3:, k]
                ax.plot(x[:, 0], x[:, 1], "-", color="C3", lw=1.4, label="run from $x_0$ (last third)")
            # `boundary_states` scales each start into the network set and the strip, which can pull it inside
            scaled = [w for w, present in (("network set", ns is not None), ("strip", study.bounds.strip is not None))
                      if present]
            start_label = "runs from the boundary" + (f",\nscaled into the {' and '.join(scaled)}" if scaled else "")
            for j, run in enumerate(runs()):
                ax.plot(run.x[:, k, 0], run.x[:, k, 1], "-", color="C0", lw=0.8, alpha=0.7,
                        label=start_label if j == 0 else None)
            ax.set_xlabel("position $x_{i,1}$")
            ax.set_ylabel("velocity $x_{i,2}$")
            ax.set_title(f"node {nb.id}", fontsize=11)
            ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
            figures.save(fig, stem)

        return plot

    shown = enumerate(study.bounds.nodes[:FIGURE_NODES])
    return {**{f"bounds_node_{nb.id}": draw(k) for k, nb in shown}, **_strip_figure(study)}



