"""One run: the kernels' two entry points, and a scenario's nominal flown.

:func:`simulate_batch` (many records, outputs only) and :func:`simulate_one` (one record, with its
time history) are :mod:`core.flight`'s: the engine and the studies fly through these names, so they
import the flight core here only (the one other flight is the record builder's own: E guidance's
IGM reference, :func:`mc.inputs.scenario.igm_reference`, below the engine).
"""
from __future__ import annotations

from core.flight import simulate_batch, simulate_one  # noqa: F401  (the kernels' entry points)


def simulate_scenario(scenario, trajectory=False):
    """Fly a scenario's nominal; return its output row and (optionally) its time history."""
    out, traj = simulate_one(scenario.records(1), trajectory=trajectory)
    return out[0], traj


def kernels_loaded():
    """True once this process has loaded (or compiled) the batch kernel for a record type."""
    from core import flight

    return bool(getattr(getattr(flight, "_batch", None), "signatures", None))
