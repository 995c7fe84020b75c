"""Contraction analysis (Theorem ctheorythm): the virtual system derived in sympy
(`contraction.virtual`), the RdB09 algorithm (`contraction.rdb09`), Theorem 1 checked
(`contraction.theorem1`), weighted norms and thresholds on a box (`contraction.norms`,
`contraction.thresholds`), the asymptotic error bound (`contraction.errorbound`) and what the
paper gets wrong (`contraction.findings`).  The entry point is
`contraction.analysis.analyse_contraction`."""
