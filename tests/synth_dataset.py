"""Write small synthetic datasets in the campaign dataset layout (manifest.json + runs/part-NNNNN.parquet).

The layout is the dataset contract of the campaign engine; these builders let
the statistics and report tests run without flying anything.  The outputs are
constructed from the inputs with known relations, so the correlations and
statistics have known answers.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from core.params import OUTPUTS, STATUS

INPUTS = [
    ("vehicle.liftoff_mass_kg", "truth", "kg"),
    ("vehicle.stage[1].isp_s", "truth", "s"),
    ("vehicle.stage[1].mass_flow_kg_s", "truth", "kg/s"),
    ("release.x_m", "truth", "m"),
    ("release.altitude_m", "truth", "m"),
    ("release.z_m", "truth", "m"),
    ("release.velocity_m_s.x", "truth", "m/s"),
    ("release.velocity_m_s.y", "truth", "m/s"),
    ("release.velocity_m_s.z", "truth", "m/s"),
]
NOMINAL_IN = [6500.0, 400.0, 30.0, 0.0, 10000.0, 0.0, 300.0, -50.0, 0.0]
SIGMA_IN = [65.0, 4.0, 0.3, 100.0, 100.0, 100.0, 3.0, 3.0, 3.0]
CODES = {v: k for k, v in STATUS.items()}


def make_runs(n=200, seed=1, fail_every=0, fail_status="propellant_depleted"):
    """A runs table with the contract's columns.

    Outputs (for successful runs): ``time_of_flight = 201 + z_m0 - 0.8 z_vx``
    (standardised inputs z), ``eps_vk = 10 z_m0 + 2 noise``, ``eps_rl =
    eps_vk ** 3 / 100`` (monotone: Spearman 1 with eps_vk), ``eps_rm = 0.1
    noise``, ``eps_vl = -5 z_isp``, ``eps_vm = 0.05 noise``, perigee from
    220 km.  Every ``fail_every``-th run (if > 0) fails with ``fail_status``.
    """
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, len(INPUTS)))
    df = pd.DataFrame({"run_id": np.arange(n, dtype=np.int64)})
    status = np.array(["ok"] * n, dtype=object)
    if fail_every:
        status[fail_every - 1::fail_every] = fail_status
    df["status"] = pd.Series(status, dtype=str)
    df["reason"] = ["" if s == "ok" else f"{s} at t = 150.00 s" for s in status]
    df["status_code"] = np.array([CODES[s] for s in status], dtype=np.int32)
    for j, (col, _, _) in enumerate(INPUTS):
        df[col] = NOMINAL_IN[j] + SIGMA_IN[j] * z[:, j]
    df["seed"] = np.arange(n, dtype=np.int64) + 1000
    noise = rng.standard_normal((n, 3))
    out = {name: np.zeros(n) for name, _, _ in OUTPUTS if name != "status"}
    out["t_event"] = out["time_of_flight"] = 201.0 + z[:, 0] - 0.8 * z[:, 6]
    out["eps_vk"] = 10.0 * z[:, 0] + 2.0 * noise[:, 0]
    out["eps_rl"] = out["eps_vk"] ** 3 / 100.0
    out["eps_rm"] = 0.1 * noise[:, 1]
    out["eps_vl"] = -5.0 * z[:, 1]
    out["eps_vm"] = 0.05 * noise[:, 2]
    out["perigee_alt"] = 220e3 + 1e3 * z[:, 0]
    out["apogee_alt"] = 221e3 + 1e3 * z[:, 0]
    bad = status != "ok"
    for k in ("time_of_flight", "eps_vk", "eps_rl", "eps_vl"):
        out[k][bad] = -5000.0  # the state at the failure: not an insertion
    out["perigee_alt"][bad] = -6e6
    for name, _, _ in OUTPUTS:
        if name != "status":
            df[name] = out[name].astype(np.float64)
    return df


def manifest_for(df, name="synthetic", requirements=None, nominal=None, guidance_law="igm-thesis"):
    counts = df["status"].value_counts().to_dict() if len(df) else {}
    return {
        "dataset_version": 1,
        "campaign_name": name,
        "campaign_file": f"{name}.toml",
        "campaign_text": "# synthetic\n",
        "campaign_sha256": "0" * 64,
        "scenario_file": "campaigns/thesis-mc-nominal.toml",
        "scenario_text": "",
        "seed": 1,
        "sampling": "random",
        "n_runs": int(len(df)),
        "chunk_size": 64,
        "guidance_law": guidance_law,
        "inputs": [{"column": c, "path": c, "applies_to": a, "distribution": {"kind": "normal"}, "unit": u}
                   for c, a, u in INPUTS if c in df.columns],
        "outputs": [{"name": n, "unit": u, "description": d} for n, u, d in OUTPUTS],
        "requirements": requirements if requirements is not None else [],
        "nominal": nominal if nominal is not None else {"time_of_flight": 201.0, "eps_rl": 0.0, "eps_rm": 0.0,
                                                        "eps_vk": 0.0, "eps_vl": 0.0, "eps_vm": 0.0,
                                                        "perigee_alt": 220e3},
        "versions": {"python": "3.11"},
        "started": "2024-01-01T00:00:00Z",
        "finished": "2024-01-01T00:01:00Z",
        "status_counts": {str(k): int(v) for k, v in counts.items()},
        "complete": True,
    }


def write_dataset(path, df, chunk=64, **manifest_kw):
    """Write ``df`` as a dataset directory (parts of ``chunk`` runs); return the path."""
    path = Path(path)
    (path / "runs").mkdir(parents=True, exist_ok=True)
    for i, start in enumerate(range(0, max(len(df), 1), chunk)):
        part = df.iloc[start:start + chunk]
        if len(part) == 0 and len(df) > 0:
            break
        if len(df) == 0:
            break
        part.to_parquet(path / "runs" / f"part-{i:05d}.parquet", index=False)
    man = manifest_for(df, **manifest_kw)
    (path / "manifest.json").write_text(json.dumps(man, indent=1))
    return path


REQUIREMENTS = [
    {"name": "downrange velocity", "output": "eps_vk", "abs": True, "max": 30.0, "coverage": 0.9, "confidence": 0.9},
    {"name": "perigee", "output": "perigee_alt", "abs": False, "min": 200e3, "coverage": 0.9973, "confidence": 0.95},
    {"name": "out-of-plane position", "output": "eps_rm", "abs": False, "min": -0.5, "max": 0.5,
     "coverage": 0.9, "confidence": 0.95},
]
