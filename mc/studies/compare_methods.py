"""Guidance-method comparison on one scenario (thesis Section 4.1): IGM, PEG, E guidance, the optimum.

``python -m mc compare SCENARIO.toml --out DIR`` flies the scenario's nominal

* with the thesis's IGM (``igm-thesis``, angles linear in time, eq 3.52: row ``IGM``)
  and the same IGM with their tangents linear in time (eqs 3.63, 3.64: row
  ``IGM linear-tangent``); the scenario's other guidance settings kept,
* with PEG, the Shuttle's Unified Powered Flight Guidance (``peg``, :mod:`core.peg`: row
  ``PEG``), the scenario's other guidance settings and its ``[guidance.peg]`` kept,
* with varying-thrust E guidance (thesis Section 3.2), its polynomial coefficients
  chosen by Nelder-Mead on eq 3.17 (:func:`mc.studies.eguidance_design.design_e_guidance`),
  to the reference IGM's time of flight and insertion point as the thesis did (the
  reference IGM: ``IGM`` if it reaches the orbit, else ``IGM linear-tangent``),
* and computes the minimum-propellant optimal reference (thesis Section 4.1.3,
  :func:`mc.studies.optimal_reference.solve_optimal_reference`) twice: with the insertion point
  free, warm-started from the IGM row that reaches the orbit with the least
  propellant (or, if none does, from :func:`core.optimal.choose_warm_start`'s own
  guess), and held at the reference IGM's insertion point (the thesis's "same end
  conditions").  The optimum's last burn is not bounded by the last stage's load:
  its row says whether the orbit is within the vehicle's propellant (status
  ``ok``) or how much more it needs (status ``beyond_propellant``),

and writes into ``DIR``:

``comparison.csv`` / ``comparison.parquet``
    The Table 4.5-style table, one row per method, its first column ``method``:
    status, time of flight, propellant, total impulse, the klm insertion errors
    (Table 4.2), the target errors in xyz (Table 4.4, IGM and E guidance), the
    commanded thrust range and whether it left the engine's, the wall time.
``trajectories.parquet``
    Every method's time history (one row per integration step): ``method``, ``t``,
    position, velocity, mass, altitude, Mach, dynamic pressure, thrust, stage, and
    the thrust direction in xyz (``pitch_xyz``, ``yaw_xyz``, from the motion itself
    by :func:`mc.studies.optimal_reference.steering_angles_xyz`, the same estimate for every method).
``position.png``, ``velocity.png``
    The Figs 4.9 / 4.10 overlays of the x, y, z components.
``steering.png``, ``thrust.png``
    Thrust pitch and yaw in xyz, and thrust over time (E guidance throttles).
``comparison.txt``
    The table as printed.

The directory is written whole or not at all: everything goes to a temporary
directory beside it that is renamed into place at the end.
"""
from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError

METHODS = ("igm", "peg", "e-guidance", "optimal")
#: the IGM rows: (method name, steering form); the first that reaches the orbit is the reference
IGM_ROWS = (("IGM", "linear-angle"), ("IGM linear-tangent", "linear-tangent"))
#: table columns after ``method``, with units
COLUMNS = [
    ("status", ""), ("time_of_flight", "s"), ("propellant_used", "kg"), ("total_impulse", "N s"),
    ("final_mass", "kg"),
    ("eps_rl", "m"), ("eps_rm", "m"), ("eps_vk", "m/s"), ("eps_vl", "m/s"), ("eps_vm", "m/s"),
    ("eps_rx", "m"), ("eps_ry", "m"), ("eps_rz", "m"), ("eps_vx", "m/s"), ("eps_vy", "m/s"), ("eps_vz", "m/s"),
    ("thrust_min", "N"), ("thrust_max", "N"), ("throttle_min", "-"), ("throttle_max", "-"),
    ("out_of_engine_range", ""), ("insertion_range_angle", "deg"), ("thrust_dv", "m/s"),
    ("converged", ""), ("iterations", ""), ("wall_time", "s"), ("note", ""),
]
TRAJ_OUT = ["t", "x", "y", "z", "vx", "vy", "vz", "mass", "altitude", "mach", "q", "thrust", "stage"]


@dataclass
class MethodResult:
    """One row of the comparison and its time history."""

    method: str
    row: dict
    traj: np.ndarray | None = field(default=None, repr=False)  # TRAJ_COLUMNS, one row per step
    rec: object = field(default=None, repr=False)  # the run record flown (for the steering estimate)
    out: object = field(default=None, repr=False)  # the kernel's output rows (guidance laws)
    scenario: object = field(default=None, repr=False)  # the scenario flown (guidance laws)


def _rated_thrust(rec):
    """Rated thrust of each stage, N (``mdot g0 Isp``)."""
    n = int(rec["n_stages"])
    return [float(rec["st_mdot"][k] * rec["g0"] * rec["st_isp"][k]) for k in range(n)]


def _from_outputs(method, d, wall, note=""):
    row = {"method": method}
    for c, _ in COLUMNS:
        row[c] = d.get(c)
    row["thrust_min"] = d.get("thrust_cmd_min")
    row["thrust_max"] = d.get("thrust_cmd_max")
    row["throttle_min"] = d.get("throttle_cmd_min")
    row["throttle_max"] = d.get("throttle_cmd_max")
    row["out_of_engine_range"] = d.get("throttle_out_of_range")
    row["insertion_range_angle"] = math.degrees(math.atan2(d["rx"], d["ry"])) if "rx" in d else None
    row["converged"] = d.get("status") == "ok"
    row["iterations"] = d.get("iter_max")
    row["wall_time"] = wall
    row["note"] = note
    return row


def _fly(scenario):
    """Fly a scenario's nominal with a time history at every step; (outputs dict, traj, rec, out)."""
    from ..engine.single import simulate_one

    from ..dataset import outputs_dict

    rec = scenario.records(1)
    rec["rec_every"] = 1
    out, traj = simulate_one(rec, trajectory=True)
    return outputs_dict(out[0]), traj, rec[0], out


def run_igm(scenario, steering="linear-angle", name="IGM"):
    """Fly the scenario with ``igm-thesis`` and the given steering form (its other guidance keys kept)."""
    from ..inputs.scenario import with_guidance

    t0 = time.perf_counter()
    sc = with_guidance(scenario, law="igm-thesis")
    sc.data["guidance"]["steering"] = steering
    d, traj, rec, out = _fly(sc)
    wall = time.perf_counter() - t0
    note = ("thesis IGM (igm-thesis, angles linear in time, eq 3.52)" if steering == "linear-angle"
            else "thesis IGM with tangents linear in time (igm-thesis, linear-tangent, eqs 3.63, 3.64)")
    return MethodResult(name, _from_outputs(name, d, wall, note), traj, rec, out, sc)


def run_peg(scenario):
    """Fly the scenario with PEG (``peg``; its other guidance keys and ``[guidance.peg]`` kept)."""
    from ..inputs.scenario import with_guidance

    t0 = time.perf_counter()
    sc = with_guidance(scenario, law="peg")
    d, traj, rec, out = _fly(sc)
    wall = time.perf_counter() - t0
    peg = sc.data["guidance"]["peg"]
    note = (f"PEG / UPFG (core.peg): vector linear-tangent steering, v_go / r_go predictor-corrector; "
            f"downrange {peg['downrange']}, tau {'sensed' if peg['sensed_tau'] else 'from the mass model'}")
    return MethodResult("PEG", _from_outputs("PEG", d, wall, note), traj, rec, out, sc)


def run_e_guidance(scenario, constrain="loads"):
    from .eguidance_design import design_e_guidance, e_guidance_scenario

    t0 = time.perf_counter()
    design = design_e_guidance(scenario, constrain=constrain)
    t1 = time.perf_counter()
    sc = e_guidance_scenario(scenario, design=design)
    d, traj, rec, _ = _fly(sc)
    wall = time.perf_counter() - t0
    a0, a1, a2 = design.coefficients
    note = (f"Nelder-Mead on eq 3.17 ({constrain}): {design.evaluations} flights, {t1 - t0:.1f} s; "
            f"a0 {a0:.6g}, a1 {a1:.6g}, a2 {a2:.6g}; tf {design.time_of_flight:.3f} s"
            + ("" if design.converged else f"; NOT CONVERGED: {design.message}"))
    row = _from_outputs("E guidance", d, wall, note)
    row["converged"] = bool(design.converged) and d.get("status") == "ok"
    row["iterations"] = design.iterations
    return MethodResult("E guidance", row, traj, rec)


def run_optimal(scenario, insertion, n_intervals=105, igm_warm=None, warm_name=None):
    """The optimal reference; ``igm_warm``: a guidance run (``MethodResult`` of :func:`run_igm`) to start
    from (``None``: :func:`core.optimal.choose_warm_start`)."""
    from .optimal_reference import solve_optimal_reference

    t0 = time.perf_counter()
    warm = None if igm_warm is None else (igm_warm.out, igm_warm.traj)
    res = solve_optimal_reference(scenario, n_intervals=n_intervals, insertion=insertion, warm=warm)
    wall = time.perf_counter() - t0
    s = res.summary()
    rec = scenario.records(1)[0]
    rated = _rated_thrust(rec)
    name = "optimal (insertion free)" if insertion == "orbit" else "optimal (IGM's insertion point)"
    row = {"method": name}
    for c, _ in COLUMNS:
        row[c] = s.get(c)
    if not res.converged:
        row["status"] = f"not converged: {res.status}"
    else:
        row["status"] = "ok" if res.within_propellant else "beyond_propellant"
    row["thrust_min"] = min(rated)
    row["thrust_max"] = max(rated)
    row["throttle_min"] = 1.0
    row["throttle_max"] = 1.0
    row["out_of_engine_range"] = False
    row["insertion_range_angle"] = math.degrees(s["final_range_angle"])
    row["converged"] = bool(res.converged)
    row["iterations"] = res.iterations
    row["wall_time"] = wall
    src = warm_name or res.warm_start.get("source", "")
    note = (f"{res.verdict()}; CasADi/Ipopt, {s['n_intervals']} intervals, RK4 steps <= {s['step']:.4g} s; "
            f"Ipopt {res.solve_time:.1f} s; warm start: {src}")
    if "replay_position_diff" in s:
        note += (f"; re-flown by the simulator's RK4: {s['replay_position_diff'] * 1e3:.2f} mm,"
                 f" {s['replay_velocity_diff'] * 1e3:.4f} mm/s from the NLP's end state")
    row["note"] = note
    return MethodResult(name, row, res.trajectory(), rec)


def run_law(scenario):
    """Fly a scenario of schema version 2 with its own law (PEG after the open-loop phase)."""
    t0 = time.perf_counter()
    d, traj, rec, out = _fly(scenario)
    wall = time.perf_counter() - t0
    g = scenario.data["guidance"]
    hand = next((ev for ev in scenario.data["sequence"] if ev["kind"] == "guidance"), None)
    where = ("" if hand is None else f"; closed loop from the 'guidance' event ({_at_text(hand)})")
    if "launch" in scenario.data:
        la = scenario.data["launch"]
        where = (f"; open loop before: {la['vertical_rise_s']:g} s vertical rise, {la['pitch_over_deg']:g} deg "
                 f"pitch-over in {la['pitch_over_time_s']:g} s, then a gravity turn" + where)
    name = g["law"].upper() if g["law"] == "peg" else g["law"]
    note = f"{g['law']}" + (f", downrange {g['peg']['downrange']}" if g["law"] == "peg" else "") + where
    row = _from_outputs(name, d, wall, note)
    return MethodResult(name, row, traj, rec, out, scenario)


def _at_text(ev):
    """An event's trigger in words."""
    from core.params import TR_AFTER, TR_ALTITUDE, TR_BURNOUT, TR_Q, TR_TIME

    return {TR_TIME: f"at {ev['value']:g} s", TR_AFTER: f"{ev['value']:g} s after {ev['ref']!r}",
            TR_BURNOUT: f"{ev['value']:g} s after {ev['ref']!r} burns out",
            TR_ALTITUDE: f"at {ev['value']:g} m", TR_Q: f"when q falls below {ev['value']:g} Pa"}[ev["trig"]]


def run_ascent_optimum(scenario, n_intervals=60):
    """The minimum-propellant ascent of a scenario of schema version 2 (:func:`core.reference.ascent.solve_ascent`
    on :func:`core.reference.ascent.ascent_problem` of its nominal record)."""
    from core.models.frames import axes_eci
    from core.reference.ascent import ascent_problem, solve_ascent

    t0 = time.perf_counter()
    rec = scenario.records(1)
    res = solve_ascent(**ascent_problem(rec), n_intervals=n_intervals)
    wall = time.perf_counter() - t0
    r0 = rec[0]
    row = {"method": "optimal"}
    for c, _ in COLUMNS:
        row[c] = None
    row["status"] = ("ok" if res.converged else f"not converged: {res.status}")
    row["time_of_flight"] = res.time_of_flight
    row["final_mass"] = res.final_mass
    row["propellant_used"] = float(r0["m0"]) - res.final_mass - float(np.sum(
        [p.mass_drop_kg for p in ascent_problem(rec)["phases"]]))
    burns = [ph.thrust_n for ph in ascent_problem(rec)["phases"] if ph.thrust_n > 0.0]
    row["thrust_min"], row["thrust_max"] = min(burns), max(burns)
    row["throttle_min"] = row["throttle_max"] = 1.0
    row["out_of_engine_range"] = False
    row["converged"] = bool(res.converged)
    row["iterations"] = res.iterations
    row["wall_time"] = wall
    e = res.element_errors
    row["note"] = (f"CasADi/Ipopt, {res.n_intervals} intervals, RK4 steps <= {res.step:g} s; "
                   f"{res.residual_propellant:.1f} kg left in the last stage; element errors a "
                   f"{e.get('a', float('nan')):.3g} m, e {e.get('e', float('nan')):.2g}")
    # the history on the scenario's xyz axes, for the figures
    ax = axes_eci(float(r0["lat"]), float(r0["lon"]), float(r0["azimuth"]))
    pos = res.position @ ax.T
    vel = res.velocity @ ax.T
    from core.params import TRAJ_COLUMNS

    cols = [c for c, _ in TRAJ_COLUMNS]
    traj = np.full((len(res.t), len(cols)), np.nan)
    traj[:, cols.index("t")] = res.t
    for j, c in enumerate(("x", "y", "z")):
        traj[:, cols.index(c)] = pos[:, j]
        traj[:, cols.index("v" + c)] = vel[:, j]
    traj[:, cols.index("mass")] = res.mass
    traj[:, cols.index("altitude")] = np.linalg.norm(pos, axis=1) - float(r0["re"])
    return MethodResult("optimal", row, traj, r0)


def compare_methods(scenario, methods=METHODS, e_constrain="loads", n_intervals=105, progress=None):
    """Run the comparison on a validated scenario; return the list of :class:`MethodResult`.

    A scenario of schema version 2 (a launcher of engine sets and events) is compared with the
    multi-phase optimum: its own law's flight (``peg``) and :func:`run_ascent_optimum`.
    """
    say = progress or (lambda msg: None)
    if scenario.data.get("schema_version") == 2:
        results = []
        if "peg" in methods or "igm" in methods:
            say(f"{scenario.law} ...")
            results.append(run_law(scenario))
        if "optimal" in methods:
            say("the minimum-propellant ascent (CasADi/Ipopt) ...")
            results.append(run_ascent_optimum(scenario, n_intervals=min(n_intervals, 60)))
        return results
    igms = []
    for name, steering in IGM_ROWS:
        say(f"{name} ...")
        igms.append(run_igm(scenario, steering, name))
    reached = [r for r in igms if r.row["status"] == "ok"]
    ref = reached[0] if reached else None  # the thesis's IGM if it reaches, else the tangent form
    best = min(reached, key=lambda r: r.row["propellant_used"]) if reached else None
    results = list(igms) if "igm" in methods else []
    if "peg" in methods:
        say("PEG ...")
        results.append(run_peg(scenario))
    if ref is None:
        say("no IGM row reaches the orbit: E guidance and the IGM-point optimum need such a flight; skipped")
    elif ref is not igms[0]:
        say(f"IGM ends {igms[0].row['status']!r}: E guidance and the IGM-point optimum take {ref.method}'s flight")
    if "e-guidance" in methods and ref is not None:
        say("E guidance: Nelder-Mead design on eq 3.17 ...")
        results.append(run_e_guidance(ref.scenario, constrain=e_constrain))
    if "optimal" in methods:
        say("optimal reference, insertion point free ...")
        results.append(run_optimal(scenario, "orbit", n_intervals, igm_warm=best,
                                   warm_name=None if best is None else f"{best.method} (least propellant of "
                                                                       "the IGM rows reaching the orbit)"))
        if ref is not None:
            say(f"optimal reference, at {ref.method}'s insertion point ...")
            results.append(run_optimal(scenario, "igm", n_intervals, igm_warm=ref,
                                       warm_name=f"{ref.method}, whose insertion point it is held at"))
    return results


def table(results):
    """The comparison as a DataFrame, one row per method (first column ``method``)."""
    rows = [r.row for r in results]
    df = pd.DataFrame(rows, columns=["method"] + [c for c, _ in COLUMNS])
    return df


def trajectories(results):
    """Every method's time history, long format, with the xyz steering estimate."""
    from .optimal_reference import steering_angles_xyz

    frames = []
    for r in results:
        if r.traj is None or len(r.traj) == 0:
            continue
        tr = np.asarray(r.traj)
        df = pd.DataFrame(tr[:, [0, 1, 2, 3, 4, 5, 6, 7, 10, 11, 12, 13, 14]], columns=TRAJ_OUT)
        tm, pitch, yaw, _ = steering_angles_xyz(r.rec, tr)
        # the estimate is at step midpoints: interpolate onto the rows inside the burns
        df["pitch_xyz"] = np.interp(df["t"], tm, pitch, left=np.nan, right=np.nan) if len(tm) else np.nan
        df["yaw_xyz"] = np.interp(df["t"], tm, yaw, left=np.nan, right=np.nan) if len(tm) else np.nan
        df.loc[df["thrust"] <= 0.0, ["pitch_xyz", "yaw_xyz"]] = np.nan
        df.insert(0, "method", r.method)
        frames.append(df)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["method"] + TRAJ_OUT)


def format_table(df, delivered=False):
    """Readable text of the table (the Table 4.5 figures and the errors; ``delivered``: with the
    final mass delivered to orbit, the figure of a launcher's comparison)."""
    lines = []
    if delivered:
        lines.append(f"{'method':34} {'status':>8} {'tof s':>9} {'delivered kg':>12} {'prop kg':>10} {'wall s':>7}")
        for _, r in df.iterrows():
            def g(v, fmt):
                return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)
            lines.append(f"{r['method']:34} {str(r['status'])[:8]:>8} {g(r['time_of_flight'], '9.3f')} "
                         f"{g(r['final_mass'], '12.2f')} {g(r['propellant_used'], '10.2f')} {g(r['wall_time'], '7.2f')}")
        lines += [f"  {r['method']}: {r['note']}" for _, r in df.iterrows() if r["note"]]
        return "\n".join(lines)
    hdr = (f"{'method':34} {'status':>8} {'tof s':>9} {'prop kg':>9} {'impulse MNs':>11} "
           f"{'eps_rl m':>9} {'eps_vk m/s':>10} {'eps_vl m/s':>10} {'eps_vm m/s':>10} "
           f"{'thrust kN':>15} {'wall s':>7}")
    lines.append(hdr)
    for _, r in df.iterrows():
        def f(v, fmt):
            return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)
        thr = f"{f(r['thrust_min'] / 1e3 if r['thrust_min'] is not None else None, '.1f')}-" \
              f"{f(r['thrust_max'] / 1e3 if r['thrust_max'] is not None else None, '.1f')}"
        imp = None if r["total_impulse"] is None else r["total_impulse"] / 1e6
        lines.append(f"{r['method']:34} {str(r['status'])[:8]:>8} {f(r['time_of_flight'], '9.3f')} "
                     f"{f(r['propellant_used'], '9.2f')} {f(imp, '11.4f')} "
                     f"{f(r['eps_rl'], '+9.4f')} {f(r['eps_vk'], '+10.5f')} {f(r['eps_vl'], '+10.5f')} "
                     f"{f(r['eps_vm'], '+10.5f')} {thr:>15} {f(r['wall_time'], '7.2f')}")
    for _, r in df.iterrows():
        if r["note"]:
            lines.append(f"  {r['method']}: {r['note']}")
        if r.get("out_of_engine_range"):
            lines.append(f"  {r['method']}: the commanded thrust LEFT the engine's range")
    return "\n".join(lines)


def plots(tdf, outdir):
    """Figs 4.9 / 4.10-style overlays, steering and thrust; PNG files in ``outdir``."""
    import matplotlib.pyplot as plt

    files = []
    styles = ["-", "--", ":", "-."]
    methods = list(dict.fromkeys(tdf["method"]))

    def overlay(cols, ylabels, title, name, scale=1.0):
        fig, axes = plt.subplots(len(cols), 1, figsize=(8, 2.6 * len(cols)), sharex=True)
        for ax, c, yl in zip(np.atleast_1d(axes), cols, ylabels):
            for k, m in enumerate(methods):
                d = tdf[tdf["method"] == m]
                ax.plot(d["t"], d[c] * scale, styles[k % len(styles)], lw=1.3, label=m)
            ax.set_ylabel(yl)
            ax.grid(alpha=0.3)
        np.atleast_1d(axes)[0].set_title(title)
        np.atleast_1d(axes)[0].legend(fontsize=8)
        np.atleast_1d(axes)[-1].set_xlabel("time from ignition [s]")
        fig.tight_layout()
        p = outdir / name
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)

    overlay(["x", "y", "z"], ["x [km]", "y [km]", "z [km]"], "position (xyz; thesis Fig 4.9)", "position.png", 1e-3)
    overlay(["vx", "vy", "vz"], ["vx [m/s]", "vy [m/s]", "vz [m/s]"], "velocity (xyz; thesis Fig 4.10)",
            "velocity.png")
    overlay(["pitch_xyz", "yaw_xyz"], ["pitch [deg]", "yaw [deg]"],
            "thrust direction in xyz (pitch from x toward y; yaw out of the xy plane)", "steering.png",
            180.0 / math.pi)
    overlay(["thrust", "mass"], ["thrust [kN]", "mass [kg]"], "thrust and mass", "thrust.png")
    return files


def write(results, out, delivered=False):
    """Write the comparison into directory ``out`` atomically (temporary directory, then rename);
    ``delivered``: the table of a launcher's comparison (:func:`format_table`)."""
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out)
    parent = out.parent if str(out.parent) else Path(".")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=parent))
    try:
        df = table(results)
        df.to_csv(tmp / "comparison.csv", index=False)
        df.to_parquet(tmp / "comparison.parquet", index=False)
        tdf = trajectories(results)
        tdf.to_parquet(tmp / "trajectories.parquet", index=False)
        plot_df = tdf.copy()
        plot_df["thrust"] = plot_df["thrust"] / 1e3
        plots(plot_df, tmp)
        text = format_table(df, delivered)
        (tmp / "comparison.txt").write_text(text + "\n")
        if out.exists():
            out.rmdir()  # checked empty before the work started
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return df, text


def check_out(out):
    """The output directory must not exist, or be empty; its parent must exist and be writable."""
    p = Path(out)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("command line", "--out", f"directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError("command line", "--out", f"directory {str(parent)!r} is not writable")
    if p.exists() and (not p.is_dir() or any(p.iterdir())):
        raise InputError("command line", "--out", f"{str(p)!r} exists and is not an empty directory")
