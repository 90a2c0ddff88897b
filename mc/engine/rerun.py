"""``mc rerun``: one stored run flown again from the inputs its dataset stores, checked bit for bit."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from core.params import STATUS_INVALID

from .. import dataset as ds
from ..errors import InputError
from ..inputs.campaign import RecordBuilder, scenario_from_manifest
from .single import simulate_batch, simulate_one


def rerun(dataset, run_id, trajectory=False):
    """Re-simulate one stored run from the inputs stored in its dataset.

    Returns ``(stored_row, out_row, traj, mismatches, reason)``; ``mismatches``
    lists the outputs whose re-simulated value differs from the stored one
    (bitwise; NaN equals NaN); ``reason`` is the broken rule of a run whose
    stored inputs are outside the scenario's domain (``invalid_input``: not
    flown, no time history), else None.
    """
    d = Path(dataset)
    if not (d / ds.MANIFEST).is_file():
        raise InputError("command line", "DATASET", f"{str(d)!r} holds no campaign dataset (no manifest.json)")
    man = ds.check_manifest(d, ds.read_manifest(d), ("n_runs", "chunk_size", "inputs", "campaign_file",
                                                     "campaign_text"))
    n = man["n_runs"]
    if not 0 <= run_id < n:
        raise InputError("command line", "--run", f"run id {run_id} is not in [0, {n})")
    row = ds.read_run(d, run_id, man["chunk_size"])
    if row is None:
        raise InputError("command line", "--run", f"run {run_id} is not in the dataset yet (incomplete: --resume)")
    try:
        sc = scenario_from_manifest(man)
    except InputError:
        raise
    except Exception as e:  # the stored scenario text or its keys damaged
        key = "campaign_text" if man.get("scenario_inline") else "scenario_text"
        raise ds.DatasetError(d / ds.MANIFEST, key, f"cannot be read back as the campaign's scenario "
                              f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); {ds.NO_REPAIR}") from None
    inputs = man["inputs"]
    missing = [i["column"] for i in inputs if i["column"] not in row] + ([] if "seed" in row else ["seed"])
    if missing:
        raise ds.DatasetError(ds.part_path(d, run_id // man["chunk_size"]), "",
                              f"has no column {', '.join(map(repr, missing))} of the manifest's inputs; "
                              f"`{ds.resume_command(d, man)}` flies its runs again once the file is removed")
    X = np.array([[row[i["column"]] for i in inputs]], dtype=np.float64).reshape(1, len(inputs))
    build = RecordBuilder(sc, inputs)
    rec = build(X, np.array([row["seed"]], dtype=np.int64))
    invalid = build.invalid(X)  # the engine's check: an impossible input is not flown
    if invalid:
        out = ds.failed_rows(1, STATUS_INVALID)[0]
        trajectory = False
    else:
        out = simulate_batch(rec)[0]  # the engine's code path: one batch call
    reason = invalid.get(0)
    traj = None
    if trajectory:
        r = rec.copy()
        r["rec_every"] = 1
        o2, traj = simulate_one(r, trajectory=True)
    mism = []
    if int(out["status"]) != int(row["status_code"]):
        mism.append("status")
    for name, _, _ in ds.OUTPUT_COLUMNS:
        a, b = float(out[name]), row[name]
        b = math.nan if b is None else float(b)
        if not (np.float64(a).tobytes() == np.float64(b).tobytes() or (math.isnan(a) and math.isnan(b))):
            mism.append(name)
    if trajectory:
        for name, _, _ in ds.OUTPUT_COLUMNS:
            a, b = float(o2[0][name]), float(out[name])
            if not (a == b or (math.isnan(a) and math.isnan(b))):
                mism.append(f"{name} (trajectory run)")
    if reason is not None and row.get("reason") != reason:
        mism.append("reason")
    return row, out, traj, mism, reason
