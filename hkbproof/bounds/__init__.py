"""Trajectory bounds proven: forward-invariant sets and their boxes.  `prove.prove_bounds` is
the entry point (node-wise small gain on `node` and `sets`, the network function in `network`,
each re-checked in `check` and `network_check`); `strip` and `energy` prove velocity and
position bounds on their own; `bounds.boxes.choose_box` picks the box a certificate uses; `study`
compares a proof with a run."""
