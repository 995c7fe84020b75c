"""The rigorous arithmetic every proof shares: arb balls and interval checks (`verified.intervals`) and
exact sum-of-squares certificates (`verified.sos`)."""
