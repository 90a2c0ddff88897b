"""The free optimum's reach over a grid campaign: the vehicle's performance limit, as a dataset.

``python -m mc reach CAMPAIGN.toml --out DIR [--jobs N] [--resume] [--intervals N]``
(:mod:`mc.cli.reach`, :func:`run_reach`).

For every grid point of a grid campaign (``sampling = "grid"``, the same file
format and the same grid as a guidance law's envelope campaign) it solves the
minimum-propellant ascent (:func:`mc.studies.optimal_reference.solve_optimal_reference`, thesis
Section 4.1.3: direct multiple shooting, CasADi + Ipopt; the guidance law of
the campaign plays no part but the initial guess) and writes a dataset in the
campaign layout (``manifest.json``, ``samples.parquet``, ``runs/part-*.parquet``
with :data:`core.params.OUTPUTS` columns), so ``mc report`` maps it like any
grid campaign and ``mc report LAW --compare DIR`` draws a law's envelope beside
the limit.

The optimum is not a numba kernel: each point takes seconds to a minute of
Ipopt.  The points are solved in parallel with joblib (``--jobs``), each
written as its own part (one run per part) as soon as it is solved, so an
interrupted study loses nothing and ``--resume`` solves only the missing points.

A point's row:

``status``
    ``ok``: Ipopt converged and the solution fits in the loaded propellant.
    ``propellant_depleted``: out of the vehicle's reach -- a converged
    solution that needs more propellant than the last stage holds, or the
    solver's own statement that the orbit is out of reach.
    ``guidance_not_converged``: Ipopt stopped without a solution (the reason
    gives Ipopt's status): no statement about reach.  ``exception``: the
    solve raised (traceback in the reason).
``propellant_used, time_of_flight, total_impulse, final_mass, t_event``
    Of the optimal ascent (kg, s, N s, kg, s).
``propellant_margin, dv_margin``
    Propellant left in the last stage at cut-off, ``loaded - mdot * T`` (kg,
    mass exactly linear in time, eq 2.29), and its delta-v ``g0 Isp ln(m_f /
    (m_f - margin))`` (m/s) -- the margin outputs of the simulator's runs.
``eps_rl ... eps_vm``
    The NLP's insertion residuals (m, m/s).

``optimal.parquet`` beside the runs adds, per point, Ipopt's status, the
iterations, the build and solve times, and the same-step re-flight's distance
to the NLP's final state (m, m/s).
"""
from __future__ import annotations

import math
import os
import time
import traceback
from pathlib import Path

import numpy as np

from .. import dataset as ds
from ..inputs.campaign import RecordBuilder, load_campaign
from ..errors import InputError

KIND = "optimal-reach"
#: default shooting intervals per point (fewer than mc compare's 105: the reach needs the propellant to ~0.1 kg)
N_INTERVALS = 42
#: Ipopt's iteration limit per point (a converging solve takes 8-40; a point that runs to the limit is
#: recorded as not converged instead of holding a worker for many minutes)
MAX_ITER = 150
#: a solution within this much of the loaded propellant still fits (kg; Ipopt's constraint tolerance)
FIT_TOL_KG = 1e-3


def _output_row(rec, res):
    """One OUT_DTYPE row from an optimal solution (NaN where the optimum has no such output)."""
    from core.params import OUT_DTYPE, STATUS_DEPLETED, STATUS_NOT_CONVERGED, STATUS_OK

    out = ds.failed_rows(1)
    last = int(rec["n_stages"]) - 1
    loaded = float(rec["st_prop"][last])
    mdot = float(rec["st_mdot"][last])
    margin = loaded - mdot * float(res.last_burn)
    m_f = float(res.final_mass)
    vex = float(rec["g0"]) * float(rec["st_isp"][last])
    out_of_reach = getattr(res, "out_of_reach", None)  # the solver's own statement, where it makes one
    if out_of_reach:
        code = STATUS_DEPLETED
        reason = out_of_reach if isinstance(out_of_reach, str) else (  # the verdict says "out of the vehicle's reach: ..."
            f"out of the vehicle's reach (more than the {loaded:g} kg loaded in stage {last + 1})")
    elif not res.converged:
        # a failed solve says nothing about reach (not even with the last burn at its bound)
        code = STATUS_NOT_CONVERGED
        reason = f"the optimum did not converge (Ipopt: {res.status}, {res.iterations} iterations)"
    elif margin < -FIT_TOL_KG:
        code = STATUS_DEPLETED
        reason = f"the optimum needs {-margin:.1f} kg more than the {loaded:g} kg loaded in stage {last + 1}"
    else:
        code, reason = STATUS_OK, ""
    out["status"] = code
    vals = {"t_event": res.time_of_flight, "time_of_flight": res.time_of_flight if code == STATUS_OK else np.nan,
            "propellant_used": res.propellant_used, "total_impulse": res.total_impulse, "final_mass": m_f}
    vals.update({k: v for k, v in (res.residuals or {}).items()})
    if code == STATUS_OK or np.isfinite(margin):
        vals["propellant_margin"] = margin
        vals["dv_margin"] = (vex * math.log(m_f / (m_f - margin)) if m_f > margin and m_f > 0 else np.nan)
    for k, v in vals.items():
        if k in OUT_DTYPE.names:
            out[k] = v
    return out, reason


def solve_point(rec, n_intervals=N_INTERVALS, max_iter=MAX_ITER):
    """Solve the optimum of one run record; ``(OUT_DTYPE row, reason, solver info dict)``."""
    from .optimal_reference import solve_optimal_reference

    t0 = time.perf_counter()
    try:
        res = solve_optimal_reference(rec.reshape(1), n_intervals=n_intervals, max_iter=max_iter)
    except Exception:  # a failed point is a row of its own, not a dead study
        return ds.failed_rows(1), traceback.format_exc(limit=6).strip(), {"ipopt_status": "exception",
                                                            "wall_s": time.perf_counter() - t0}
    out, reason = _output_row(rec, res)
    rp = getattr(res, "replay", None)
    info = {"ipopt_status": str(res.status), "converged": bool(res.converged), "iterations": int(res.iterations),
            "build_s": float(res.build_time), "solve_s": float(res.solve_time), "wall_s": time.perf_counter() - t0,
            "last_burn_s": float(res.last_burn), "n_intervals": int(res.n_intervals),
            "replay_position_diff_m": float(getattr(rp, "position_diff", np.nan)) if rp is not None else np.nan,
            "replay_velocity_diff_m_s": float(getattr(rp, "velocity_diff", np.nan)) if rp is not None else np.nan}
    return out, reason, info


def _task(k, build, x, seed, n_intervals, max_iter, parent=None):
    if parent is not None and parent != os.getpid():  # a worker: it ends with the process that sent it
        from ..engine.worker import die_with_parent

        die_with_parent(parent)
    rec = build(x.reshape(1, -1), np.array([seed]))
    out, reason, info = solve_point(rec[0], n_intervals, max_iter)
    return k, out, reason, info


def _check_out(out, camp, resume):
    out = Path(out)
    ds.check_names(out, "--out")
    if out.exists() and out.is_dir() and any(out.iterdir()):
        if not (out / ds.MANIFEST).is_file():
            raise InputError("command line", "--out", f"{str(out)!r} is not empty and holds no reach dataset; "
                                                      "choose a new or empty directory")
        man = ds.check_manifest(out, ds.read_manifest(out), ("n_runs",))
        if man.get("kind") != KIND or man.get("campaign_sha256") != camp.sha256:
            raise InputError("command line", "--out", f"{str(out)!r} holds another dataset ("
                                                      f"{man.get('kind', 'a campaign')} of "
                                                      f"{man.get('campaign_name')!r}); choose another directory")
        if not resume:
            raise InputError("command line", "--out", f"{str(out)!r} already holds this reach study; "
                                                      + ("choose another directory" if man.get("complete")
                                                         else "pass --resume to finish it"))
        return "resume"
    if out.exists() and not out.is_dir():
        raise InputError("command line", "--out", f"{str(out)!r} exists and is not a directory")
    if not out.exists():
        ds.check_creatable(out, "--out")  # below a file, under /proc, a name too long: refused before any solve
    elif not os.access(out, os.W_OK | os.X_OK):
        raise InputError("command line", "--out", f"directory {str(out)!r} is not writable")
    return "new"


def run_reach(campaign, out, jobs=1, resume=False, n_intervals=N_INTERVALS, max_iter=MAX_ITER, progress=None):
    """Solve the optimum at every grid point of a grid campaign; write the reach dataset in ``out``.

    Parameters
    ----------
    campaign : path or mc.inputs.campaign.Campaign
        A campaign with ``sampling = "grid"``.
    out : path
        The dataset directory (new, empty, or this study's with ``resume``).
    jobs : int
        Points solved at once (joblib worker processes; 1: in this process).
    n_intervals : int
        Multiple-shooting intervals per solve (:func:`mc.studies.optimal_reference.solve_optimal_reference`).
    max_iter : int
        Ipopt's iteration limit per point.
    progress : callable, optional
        Called with ``(done, total)`` after each point.

    Returns
    -------
    dict : ``{status: points}`` of the whole dataset.
    """
    from ..engine.worker import versions

    camp = campaign if hasattr(campaign, "sample") else load_campaign(campaign)
    if camp.sampling != "grid":
        raise InputError(camp.file, "sampling", f"mc reach needs a grid campaign (sampling = \"grid\"), got "
                                                f"{camp.sampling!r}")
    if not isinstance(jobs, int) or jobs < 1:
        raise InputError("command line", "--jobs", f"must be a positive integer, got {jobs!r}")
    if not isinstance(n_intervals, int) or n_intervals < 4:
        raise InputError("command line", "--intervals", f"must be an integer >= 4, got {n_intervals!r}")
    if not isinstance(max_iter, int) or max_iter < 1:
        raise InputError("command line", "--max-iter", f"must be a positive integer, got {max_iter!r}")
    out = Path(out)
    mode = _check_out(out, camp, resume)
    values, seeds = camp.sample()
    inputs = camp.inputs()
    X = np.column_stack([values[i["column"]] for i in inputs]) if inputs else np.zeros((camp.runs, 0))
    (out / ds.RUNS).mkdir(parents=True, exist_ok=True)
    if mode == "resume":
        man = ds.read_manifest(out)
        man.setdefault("resumed", []).append(ds.now())
        man["complete"], man["finished"] = False, None
        ds.remove_temporaries(out)
        import warnings

        for k, why in ds.damaged_parts(out, camp.runs, lambda k: 1, ds.runs_schema(inputs).names).items():
            warnings.warn(ds.DamagedPartWarning(f"{str(ds.part_path(out, k))!r} {why}: the point is solved again"),
                          stacklevel=2)
            ds.part_path(out, k).unlink(missing_ok=True)
    else:
        man = {"dataset_version": ds.DATASET_VERSION, **camp.manifest_fields(), "kind": KIND,
               "guidance_law": "optimum", "chunk_size": 1,
               "optimal": {"n_intervals": n_intervals, "max_iter": max_iter, "insertion": "orbit",
                           "solver": "CasADi + Ipopt"},
               **ds.manifest_outputs(),
               "nominal": {}, "versions": versions(), "started": ds.now(), "finished": None, "resumed": [],
               "status_counts": {}, "complete": False}
        ds.write_manifest(out, man)
        ds.write_table(ds.samples_table(inputs, values, seeds), out / ds.SAMPLES)
    info_dir = out / "optimal"
    info_dir.mkdir(exist_ok=True)
    todo = [k for k in range(camp.runs) if k not in ds.done_chunks(out)]
    build = RecordBuilder(camp.scenario, inputs)

    def write(k, row, reason, info):
        import pandas as pd

        ids = np.array([k], dtype=np.int64)
        # the solver's record first: a part on disk always has its info beside it
        pd.DataFrame([{"run_id": k, **info}]).to_parquet(info_dir / f".{k:05d}.tmp", index=False)
        os.replace(info_dir / f".{k:05d}.tmp", info_dir / f"point-{k:05d}.parquet")
        table = ds.runs_table(inputs, ids, {c: values[c][ids] for c in values}, seeds[ids], row, [reason])
        ds.write_table(table, ds.part_path(out, k))

    done = camp.runs - len(todo)
    if jobs == 1 or len(todo) <= 1:
        for k in todo:
            _, row, reason, info = _task(k, build, X[k], seeds[k], n_intervals, max_iter)
            write(k, row, reason, info)
            done += 1
            if progress:
                progress(done, camp.runs)
    else:
        from joblib import Parallel, delayed

        par = Parallel(n_jobs=jobs, return_as="generator_unordered", batch_size=1, pre_dispatch="n_jobs")
        me = os.getpid()
        for k, row, reason, info in par(delayed(_task)(k, build, X[k], seeds[k], n_intervals, max_iter, me)
                                        for k in todo):
            write(k, row, reason, info)
            done += 1
            if progress:
                progress(done, camp.runs)
    man["status_counts"] = ds.status_totals({k: ds.part_status_counts(out, k) for k in range(camp.runs)})
    man["complete"], man["finished"] = True, ds.now()
    ds.write_manifest(out, man)
    _combine_info(out)
    return man["status_counts"]


def _combine_info(out):
    import pandas as pd

    files = sorted((Path(out) / "optimal").glob("point-*.parquet"))
    if files:
        df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
        ds.atomic_write(Path(out) / "optimal.parquet", lambda p: df.to_parquet(p, index=False))  # whole or not at all
