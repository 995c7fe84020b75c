"""The cutting-plane LP of the network search's multipliers (`bounds.network._Problem.best`)."""

from __future__ import annotations

import numpy as np


class CutLP:
    """min sum_i t_i over (mult, t) subject to the cuts const + coef . mult <= t_i of each node,
    |mult| <= limit: one HiGHS model, the cuts added as rows (the dual simplex restarts from the
    last basis)."""

    def __init__(self, n_nodes: int, limit: float) -> None:
        import highspy

        self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.n, self._optimal = n_nodes, highspy.HighsModelStatus.kOptimal
        self._inf = highspy.kHighsInf
        self.h.addVars(3 + n_nodes, np.r_[[-limit] * 3, [-self._inf] * n_nodes],
                       np.r_[[limit] * 3, [self._inf] * n_nodes])
        self.h.changeColsCost(3 + n_nodes, np.arange(3 + n_nodes, dtype=np.int32), np.r_[np.zeros(3), np.ones(n_nodes)])

    def add(self, const: np.ndarray, coef: np.ndarray) -> None:
        """Cuts const (N, K) + coef (N, K, 3) . mult <= t_i: rows [coef, -e_i] <= -const."""
        k = const.shape[1]
        vals = np.concatenate([coef.reshape(-1, 3), -np.ones((self.n * k, 1))], axis=1).ravel()
        cols = np.concatenate([np.broadcast_to(np.arange(3), (self.n * k, 3)),
                               3 + np.repeat(np.arange(self.n), k)[:, None]], axis=1).ravel().astype(np.int32)
        rows = self.n * k
        self.h.addRows(rows, np.full(rows, -self._inf), -const.ravel(), len(vals),
                       np.arange(0, 4 * rows, 4, dtype=np.int32), cols, vals)

    def solve(self) -> tuple[float, np.ndarray] | None:
        """(the LP's optimum, a lower bound of the bound's minimum; its multiplier), None unless optimal."""
        self.h.run()
        if self.h.getModelStatus() != self._optimal:
            return None
        return float(self.h.getInfo().objective_function_value), np.asarray(self.h.getSolution().col_value[:3])
