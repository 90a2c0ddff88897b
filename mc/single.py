"""Single runs: outputs as dicts, reasons in words, time histories to Parquet."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from core.params import OUTPUTS, STATUS, TRAJ_COLUMNS
from core.flight import simulate_one


_REASON_FMT = {
    1: "guidance did not converge at t = {t:.2f} s after {it} iterations",
    2: "last stage ran out of propellant at t = {t:.2f} s before cut-off",
    3: "vehicle fell below the ground at t = {t:.2f} s",
    4: "state became non-finite at t = {t:.2f} s",
    5: "time limit reached at t = {t:.2f} s without cut-off",
    7: ("cut off at t = {t:.2f} s on an orbit whose perigee is {p:.1f} km"
        " (below the scenario's floor): orbit not reached"),
    8: ("E guidance: its matrix F (eqs 3.27-3.30) was singular or non-finite at t = {t:.2f} s"
        " (y1 changes sign, or no burn time is left before the final time)"),
}


def reason(row):
    """A sentence saying why a run ended (from its output record)."""
    code = int(row["status"])
    if code == 0:
        return ""
    fmt = _REASON_FMT.get(code)
    if fmt is None:
        return STATUS.get(code, "unknown")
    return fmt.format(t=float(row["t_event"]), it=int(row["iter_last"]) if code == 1 else 0,
                      p=float(row["perigee_alt"]) / 1e3)


def reasons(out):
    """:func:`reason` of every row of an output array (the same strings; columns read once)."""
    codes = out["status"].tolist()
    if not any(codes):
        return [""] * len(codes)
    t = out["t_event"].tolist()
    it = out["iter_last"].tolist()
    per = (out["perigee_alt"] / 1e3).tolist()
    res = []
    for c, ti, ii, pi in zip(codes, t, it, per):
        if c == 0:
            res.append("")
        elif c in _REASON_FMT:
            res.append(_REASON_FMT[c].format(t=ti, it=int(ii), p=pi))
        else:
            res.append(STATUS.get(c, "unknown"))
    return res


def outputs_dict(row):
    """The per-run outputs as a plain dict: stable keys, SI units (see :data:`core.params.OUTPUTS`)."""
    d = {}
    for name, _, _ in OUTPUTS:
        v = row[name]
        if name == "status":
            d["status"] = STATUS[int(v)]
            d["status_code"] = int(v)
            d["reason"] = reason(row)
        else:
            v = float(v)
            d[name] = v if math.isfinite(v) else None
    for k in ("n_updates", "iter_max", "iter_last", "cutoff_iter", "n_steps"):
        if d[k] is not None:
            d[k] = int(d[k])
    return d


def simulate_scenario(scenario, trajectory=False):
    """Fly a scenario's nominal; return its output record and (optionally) time history."""
    out, traj = simulate_one(scenario.records(1), trajectory=trajectory)
    return out[0], traj


def trajectory_table(traj, run_id=0):
    """A pyarrow table of a time history, with a ``run_id`` column and units in the metadata."""
    import pyarrow as pa

    cols = {"run_id": pa.array(np.full(traj.shape[0], run_id, dtype=np.int64))}
    for j, (name, _) in enumerate(TRAJ_COLUMNS):
        cols[name] = pa.array(traj[:, j])
    meta = {f"unit.{n}": u for n, u in TRAJ_COLUMNS}
    return pa.table(cols).replace_schema_metadata(meta)


def write_trajectory(traj, path, run_id=0):
    """Write a time history to Parquet atomically (temporary file, then rename)."""
    import pyarrow.parquet as pq

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        pq.write_table(trajectory_table(traj, run_id), tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
