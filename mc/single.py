"""One run: the scenario's nominal flown, the kernels' two entry points."""
from __future__ import annotations

from core.sim import simulate_one


def simulate_scenario(scenario, trajectory=False):
    """Fly a scenario's nominal; return its output row and (optionally) time history."""
    out, traj = simulate_one(scenario.records(1), trajectory=trajectory)
    return out[0], traj
