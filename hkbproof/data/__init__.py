"""Recordings of people moving: reading them (`recordings`) and preparing them for the
metrics (`preprocess`)."""
