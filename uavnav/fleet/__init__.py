"""The fleet coordinator's building blocks, each pure and separately tested: the 3D search's layers and
shared coverage map, the partition of the search among vehicles and their sweeps, the assignment of
targets to vehicles, deconfliction (space-time checks, altitude layers, the run-time brake predicate,
staggered take-off, RTL and landing) and the referee's closest pair. Reference: docs/fleet.md."""
