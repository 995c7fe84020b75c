"""Thresholds side by side along a coupling's ray: observed (batched simulations), linear
(master stability function), phase (phase reduction), proven (QUAD, contraction)."""
