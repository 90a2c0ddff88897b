"""The optimal reference trajectory (:mod:`core.reference.optimal`, CasADi/Ipopt, not numba), the
minimum-propellant ascent over a list of phases to an orbit given by its elements
(:mod:`core.reference.ascent`, CasADi/Ipopt, not numba, decoupled from the run record; checked on
the Delta III benchmark), and the open-loop re-flight of a steering history with the simulator's
own integrator (:mod:`core.reference.replay`)."""
