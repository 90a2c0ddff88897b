"""The optimal reference trajectory (:mod:`core.reference.optimal`, CasADi/Ipopt, not numba) and
the open-loop re-flight of a steering history with the simulator's own integrator
(:mod:`core.reference.replay`)."""
