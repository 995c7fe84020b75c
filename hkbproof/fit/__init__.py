"""Fitting a network to a recording: the estimation (`estimate.fit_recording`), the coupling
protocols it scores (`protocols`), and synthetic recordings with a known answer (`fit.synthetic`)."""
