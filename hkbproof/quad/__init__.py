"""The QUAD theorem (Theorem qvflcthm) and its corollary: the records (`records`), the theorem
and its one entry point `certify_quad` (`theorem`), the convex programs (`programs`), the
threshold search (`search`), the interval re-check (`recheck`), the splits f_i = h + g_i
(`quad.splits`), the paper's own formulas (`paper_formulas`) and the study that validates a
certificate by simulation (`study`)."""
