"""The network model: `Network` and `Box` (`network`), the couplings of the paper and their
registry (`model.couplings`), and the graph matrices and spectra (`model.graphs`)."""
