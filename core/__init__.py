"""Flight physics and guidance kernels (numba, SI units, no I/O).

Public entry points:

* :func:`core.sim.simulate_batch` -- one compiled call over many run records;
* :func:`core.sim.simulate_one` -- one run, optionally with its time history;
* the model modules :mod:`core.atmosphere`, :mod:`core.gravity`,
  :mod:`core.aero`, :mod:`core.propulsion`, :mod:`core.frames`;
* the flight machinery every run loop shares, :mod:`core.flight`;
* the guidance laws, one module each (:mod:`core.igm`, :mod:`core.eguidance`),
  and their registry :mod:`core.guidance` (see docs/adding-a-guidance-law.md).
"""
from .params import RUN_DTYPE, OUT_DTYPE, OUTPUTS, STATUS, TRAJ_COLUMNS, MAX_STAGES, MAX_CD  # noqa: F401
