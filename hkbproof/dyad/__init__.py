"""Two people: the HKB transition and the locked states of any dyad."""
