"""Recordings of people moving: reading them (`data.recordings`) and preparing them for the
metrics (`data.preprocess`)."""
