"""The soundness campaign: every proof run against simulations from its own sets (`soundness.campaign`)."""
