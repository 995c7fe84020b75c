"""Contraction analysis (Theorem ctheorythm): the virtual system derived in sympy (`virtual`),
the RdB09 algorithm (`rdb09`), Theorem 1 checked (`theorem1`), weighted norms and thresholds on
a box (`norms`, `thresholds`), the asymptotic error bound (`errorbound`) and what the paper
gets wrong (`findings`).  The entry point is `analysis.analyse_contraction`."""
