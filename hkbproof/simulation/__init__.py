"""Simulating a network (`integrate`: DOP853 to a `Trajectory`), the paper's synchronization
metrics (`metrics`), and a simulation with its metrics as one experiment (`simulation.experiment`)."""
