"""Flight physics and guidance kernels (numba, SI units, no I/O, no global state).

Subpackages by role, each importing only the ones below it (``tests/test_layers.py``)::

    reference/   the optimal reference trajectory (CasADi/Ipopt) and the open-loop replay
    flight/      the one run loop (loop), its phases, kinks, cut-off, time history, outputs;
                 simulate_batch and simulate_one
    dynamics     equations of motion and the RK4 steps (held and commanded thrust, with an INS)
    guidance/    the guidance seam (__init__) and one module per law: igm, peg, eguidance
    nav/         the INS (ins) and the accelerometer reading (accelerometer)
    models/      atmosphere, aero, gravity, propulsion, frames, rng
    params       record layouts of a run's inputs and outputs; _jit: numba's flags

Entry points: :func:`core.flight.simulate_batch` (one compiled call over many run records) and
:func:`core.flight.simulate_one` (one run, optionally with its time history).  Adding a guidance
law: ``docs/adding-a-guidance-law.md``.
"""
from .params import RUN_DTYPE, OUT_DTYPE, OUTPUTS, STATUS, TRAJ_COLUMNS, MAX_STAGES, MAX_CD  # noqa: F401
