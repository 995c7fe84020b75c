"""The rigorous arithmetic every proof shares: arb balls and interval checks (`intervals`) and
exact sum-of-squares certificates (`sos`)."""
