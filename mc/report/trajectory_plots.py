"""Trajectory figures: a dataset's trajectory bundle (the report) and the methods of ``mc compare``.

Both draw what :mod:`mc.analysis.trajectories` computes from the recorded states: downrange,
altitude, speed, flight-path angle, dynamic pressure and the thrust direction against the local
horizontal, in the units a planner reads (km, km/s, kPa, deg, s from ignition).

* :func:`bundle` -- altitude against downrange, and altitude, speed and dynamic pressure against
  time: the successful runs as percentile bands (median, 2.5-97.5 %, 0.135-99.865 %) on the
  common grids of :func:`mc.analysis.trajectories.bundle`, each successful run's end (its
  cut-off) as a dot, and the failed runs one by one in their status colour.
* :func:`methods_altitude_downrange`, :func:`methods_time_histories`, :func:`methods_thrust`:
  every method of a comparison on one set of axes, its end point marked;
  :func:`methods_xyz` the thesis-style x, y, z figures (Figs 4.9, 4.10), an option.  A panel
  whose quantity is the same constant for every method (z on a planar case) is not drawn.

Every artist drawn from data carries a ``gid`` naming what it shows (``"median:altitude"``,
``"method:PEG:altitude_downrange"``, ...), so that tests read the figure's data back.
"""
from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection

from ..analysis import trajectories as TR
from .plots import BLUE, _message, _title, fit_ticks, header, header_height, panel_figure

#: colour of each run status in the bundle (failed runs); an unknown status gets :data:`OTHER_STATUS`
STATUS_COLORS = {
    "missed_orbit": "#dd8452",
    "propellant_depleted": "crimson",
    "ground_impact": "#8c564b",
    "guidance_not_converged": "#8172b2",
    "guidance_singular": "#e377c2",
    "time_limit": "#7f7f7f",
    "non_finite_state": "#bcbd22",
    "exception": "black",
    "invalid_input": "#17becf",
}
OTHER_STATUS = "#555555"
#: the bundle's band colours: 0.135-99.865 %, 2.5-97.5 %, median
BAND_OUTER, BAND_INNER, BAND_MEDIAN = "#c6d4ea", "#8fa9d4", "#1f3f7a"

#: the bundle's panels: (key of the bands, x key, y key, x scale, y scale, x label, y label, title)
_BUNDLE_PANELS = (
    ("altitude_downrange", "downrange", "altitude", 1e-3, 1e-3, "downrange [km]", "altitude [km]",
     "altitude against downrange"),
    ("altitude", "t", "altitude", 1.0, 1e-3, "time from ignition [s]", "altitude [km]", "altitude"),
    ("speed", "t", "speed", 1.0, 1e-3, "time from ignition [s]", "speed (inertial) [km/s]", "speed"),
    ("q", "t", "q", 1.0, 1e-3, "time from ignition [s]", "dynamic pressure [kPa]", "dynamic pressure"),
)


def status_color(status):
    """The colour a run of ``status`` is drawn in (successful runs: the bands' blue)."""
    return BLUE if status == "ok" else STATUS_COLORS.get(status, OTHER_STATUS)


def bundle_from_dataset(path, runs, name=""):
    """:func:`bundle` of the dataset at ``path`` (read and summarised when the figure is drawn).

    Parameters
    ----------
    path : path of the dataset directory
    runs : pandas.DataFrame
        Its runs table (``run_id``, ``status``).
    name : str
        The dataset's name, for the title.
    """
    return bundle(TR.bundle(path, runs), name)


def bundle(b, name=""):
    """The trajectory bundle figure of a :class:`mc.analysis.trajectories.Bundle`.

    Four panels: altitude against downrange; altitude, speed and dynamic pressure against time
    from ignition.  Successful runs: percentile bands over all of them up to the earliest end of
    one (grids: :mod:`mc.analysis.trajectories`), and each one's end as a dot; with fewer than
    :data:`mc.analysis.trajectories.MIN_RUNS_FOR_BANDS` of them, each run as a line.  Failed
    runs: each as a thin line in its status colour (:data:`STATUS_COLORS`), its end as a cross.
    """
    n_ok = len(b.ok_ids)
    if b.n_stored == 0:
        return _message("the dataset stores no time history ([output] trajectories = \"none\")", w=7)
    pct = b.percentiles
    handles, labels = [], []
    if b.has_bands:
        handles += [plt.Line2D([], [], color=BAND_MEDIAN, lw=1.8), plt.Rectangle((0, 0), 1, 1, color=BAND_INNER),
                    plt.Rectangle((0, 0), 1, 1, color=BAND_OUTER)]
        labels += [f"median of the {n_ok} successful runs", f"{pct[1]:g}-{pct[3]:g} %", f"{pct[0]:g}-{pct[4]:g} %"]
    elif n_ok:
        handles.append(plt.Line2D([], [], color=BLUE, lw=1.0))
        labels.append(f"successful run ({n_ok}: too few for percentile bands)")
    if n_ok:
        handles.append(plt.Line2D([], [], ls="", marker="o", ms=3, color="k", alpha=0.6))
        labels.append("end of a successful run (cut-off)")
    for st, curves in b.failed.items():
        handles.append(plt.Line2D([], [], color=status_color(st), lw=1.2))
        n_all = b.failed_stored.get(st, len(curves))
        labels.append(f"{st} ({n_all} run{'s' if n_all != 1 else ''}"
                      + (f", {len(curves)} drawn" if len(curves) < n_all else "") + "; x: its end)")
    cap = f"{n_ok} of {b.n_ok_stored} successful runs read" if n_ok < b.n_ok_stored else f"{n_ok} successful runs"
    title = f"{name}: trajectory bundle ({cap}, {sum(b.failed_stored.values())} failed runs)"
    fig, groups = panel_figure([1, 1, 1, 1], header_height(11.0, title, handles, labels), ncols=2, w=5.5, h=3.9,
                               left=0.8)
    header(fig, title, handles, labels)
    for (axes, (key, xk, yk, fx, fy, xl, yl, title)) in zip(groups, _BUNDLE_PANELS):
        ax = axes[0]
        _title(ax, title, 10)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.25, lw=0.6)
        for st, curves in b.failed.items():
            segs = [np.column_stack([c[xk] * fx, c[yk] * fy]) for c in curves]
            ax.add_collection(LineCollection(segs, colors=status_color(st), linewidths=0.5, alpha=0.4, zorder=1,
                                             gid=f"failed:{st}:{key}"))
            ends = np.array([[c[xk][-1] * fx, c[yk][-1] * fy] for c in curves])
            ax.plot(ends[:, 0], ends[:, 1], ls="", marker="x", ms=3.5, mew=0.8, color=status_color(st), alpha=0.8,
                    zorder=1.5, gid=f"failed_end:{st}:{key}")
        if b.has_bands:
            g = (b.downrange if xk == "downrange" else b.time) * fx
            q = b.bands[key] * fy
            ax.fill_between(g, q[0], q[4], color=BAND_OUTER, alpha=0.85, lw=0, zorder=2, gid=f"band_outer:{key}")
            ax.fill_between(g, q[1], q[3], color=BAND_INNER, alpha=0.9, lw=0, zorder=3, gid=f"band_inner:{key}")
            ax.plot(g, q[2], color=BAND_MEDIAN, lw=1.8, zorder=4, gid=f"median:{key}")
        elif b.ok_curves:
            segs = [np.column_stack([c[xk] * fx, c[yk] * fy]) for c in b.ok_curves]
            ax.add_collection(LineCollection(segs, colors=BLUE, linewidths=1.0, gid=f"ok_runs:{key}"))
        if n_ok:
            ax.plot(b.ok_ends[xk] * fx, b.ok_ends[yk] * fy, ls="", marker="o", ms=2.2, color="k", alpha=0.55,
                    zorder=5, gid=f"ok_end:{key}")
        ax.autoscale_view()
        if key == "q":
            cut = q_extent(b)
            if cut is not None:
                t0, cut = cut
                ax.set_xlim(t0 - 0.04 * (cut - t0), cut)
                _title(ax, f"dynamic pressure (to {cut:.0f} s; below {Q_SHOWN * 100:g} % of its peak after)", 10)
    fit_ticks(fig)
    return fig


#: the bundle's dynamic-pressure panel ends where q has stayed below this share of its peak (if that is early)
Q_SHOWN = 0.01


def q_extent(b, share=Q_SHOWN, margin=1.15, shorter=0.7):
    """``(first sample, end)`` of the bundle's dynamic-pressure panel, s, or ``None`` (the whole flight).

    The last time any drawn curve (the upper band, each successful run without bands, each failed
    run) has ``q`` above ``share`` of the highest drawn ``q``, times ``margin`` (from the first
    sample), rounded up to 10 s; ``None`` unless that
    is before ``shorter`` of the flight's drawn duration: a launcher's upper stage burns for minutes in
    vacuum (Delta III: q is nil from 200 s of 930), which would leave the panel a line at zero.
    """
    curves = []
    if b.has_bands:
        curves.append((b.time, b.bands["q"][4]))
    curves += [(c["t"], c["q"]) for c in b.ok_curves]
    curves += [(c["t"], c["q"]) for cs in b.failed.values() for c in cs]
    curves = [(np.asarray(t, float), np.asarray(q, float)) for t, q in curves if len(t)]
    if not curves:
        return None
    peak = max(float(np.nanmax(q)) if np.isfinite(q).any() else 0.0 for _, q in curves)
    if not peak > 0:
        return None
    t_end = max(float(np.nanmax(t)) for t, _ in curves)
    if len(b.ok_ends.get("t", [])):
        t_end = max(t_end, float(np.nanmax(b.ok_ends["t"])))
    above = [float(t[np.flatnonzero(q > share * peak)[-1]]) for t, q in curves if np.any(q > share * peak)]
    t0 = min(float(np.nanmin(t)) for t, _ in curves)
    cut = t0 + (max(above) - t0) * margin
    cut = math.ceil(cut / 10.0) * 10.0  # a round end: the axis's last tick at its edge
    return (t0, cut) if cut < t0 + shorter * (t_end - t0) else None


# ----------------------------------------------------------------------------- mc compare

#: line colours, styles and end markers of the methods, in the order they come
METHOD_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
METHOD_STYLES = ("-", "--", "-.", ":", (0, (5, 1.5)), (0, (3, 1, 1, 1, 1, 1)))
METHOD_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
#: a quantity whose peak-to-peak over every method is below this is constant (its panel is not drawn)
FLAT = {"z": 1e-3, "vz": 1e-6, "crossrange": 1e-3, "out_of_plane": 1e-9, "yaw_xyz": 1e-9}


def _methods(tdf):
    return list(dict.fromkeys(tdf["method"]))


def method_curves(tdf):
    """``{method: {quantity: array}}`` of a comparison's time histories (``trajectories.parquet``).

    Quantities (SI): ``t`` (s from ignition), ``downrange``, ``crossrange``, ``altitude`` (m),
    ``speed`` (m/s), ``flight_path_angle``, ``thrust_pitch`` (above the local horizontal, from downrange),
    ``out_of_plane`` (thrust out of the xy plane) (rad), ``thrust`` (N), ``mass`` (kg) and the
    columns ``x``, ``y``, ``z``, ``vx``, ``vy``, ``vz``, ``pitch_xyz``, ``yaw_xyz`` as they are.
    """
    out = {}
    for m in _methods(tdf):
        d = tdf[tdf["method"] == m]
        cols = {c: d[c].to_numpy(float) for c in ("t", "x", "y", "z", "vx", "vy", "vz", "altitude", "thrust", "mass",
                                                  "pitch_xyz", "yaw_xyz") if c in d}
        g = TR.ascent_geometry(cols["x"], cols["y"], cols["z"], cols["vx"], cols["vy"], cols["vz"], cols["altitude"])
        cols.update(g)
        if "pitch_xyz" in cols:
            cols["thrust_pitch"], cols["out_of_plane"] = TR.thrust_angles(cols["pitch_xyz"], cols["yaw_xyz"], cols["x"],
                                                                       cols["y"], cols["z"])
        out[m] = cols
    return out


def carries_information(curves, key, atol=None):
    """Whether quantity ``key`` varies (beyond ``atol``, default :data:`FLAT`'s or 0) in any method's curve."""
    tol = FLAT.get(key, 0.0) if atol is None else atol
    for c in curves.values():
        v = c.get(key)
        if v is None:
            continue
        v = v[np.isfinite(v)]
        if v.size and (float(np.ptp(v)) > tol or float(np.max(np.abs(v))) > tol):
            return True
    return False


def _method_handles(methods):
    hs = [plt.Line2D([], [], color=METHOD_COLORS[k % len(METHOD_COLORS)], ls=METHOD_STYLES[k % len(METHOD_STYLES)],
                     lw=1.6, marker=METHOD_MARKERS[k % len(METHOD_MARKERS)], ms=6, mec="k", mew=0.7)
          for k in range(len(methods))]
    return hs, list(methods)


def _draw_methods(ax, curves, xk, yk, fx, fy, panel):
    for k, (m, c) in enumerate(curves.items()):
        x, y = c[xk] * fx, c[yk] * fy
        col = METHOD_COLORS[k % len(METHOD_COLORS)]
        ax.plot(x, y, color=col, ls=METHOD_STYLES[k % len(METHOD_STYLES)], lw=1.6, gid=f"method:{m}:{panel}")
        ok = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
        if ok.size:
            j = ok[-1]
            ax.plot([x[j]], [y[j]], ls="", marker=METHOD_MARKERS[k % len(METHOD_MARKERS)], ms=7, mfc=col, mec="k",
                    mew=0.7, gid=f"end:{m}:{panel}", zorder=5)
    ax.grid(alpha=0.25, lw=0.6)


def _methods_figure(curves, panels, title, ncols=2, w=5.6, h=3.8, note=""):
    methods = list(curves)
    handles, labels = _method_handles(methods)
    title = title + "; markers: the ends" + (f"; {note}" if note else "")
    top = header_height(w * min(ncols, len(panels)), title, handles, labels, fontsize=8.5)
    fig, groups = panel_figure([1] * len(panels), top, ncols=ncols, w=w, h=h, left=0.85)
    header(fig, title, handles, labels, fontsize=8.5)
    for axes, (key, xk, yk, fx, fy, xl, yl, t) in zip(groups, panels):
        ax = axes[0]
        if len(panels) > 1:  # one panel: the figure's title says it
            _title(ax, t, 10)
        _draw_methods(ax, curves, xk, yk, fx, fy, key)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
    fit_ticks(fig)
    return fig


DEG = 180.0 / math.pi


def methods_altitude_downrange(tdf, name=""):
    """Every method's altitude against downrange on one set of axes, its end (insertion) marked; a crossrange
    panel beside it when a method leaves the xy plane.

    Parameters
    ----------
    tdf : pandas.DataFrame
        ``trajectories.parquet`` of ``mc compare`` (SI units; ``method`` first).
    """
    curves = method_curves(tdf)
    if not curves:
        return _message("no time history to draw")
    panels = [("altitude_downrange", "downrange", "altitude", 1e-3, 1e-3, "downrange [km]", "altitude [km]",
               "altitude against downrange")]
    if carries_information(curves, "crossrange"):
        panels.append(("crossrange_downrange", "downrange", "crossrange", 1e-3, 1e-3, "downrange [km]",
                       "crossrange [km]", "crossrange against downrange"))
    title = (f"{name}: " if name else "") + "altitude against downrange, every method"
    return _methods_figure(curves, panels, title, ncols=len(panels), w=9.0 if len(panels) == 1 else 6.0, h=5.2)


def methods_time_histories(tdf, name=""):
    """Every method's altitude, speed, flight-path angle and thrust elevation above the local horizontal
    against time from ignition (and crossrange and the thrust's angle out of the xy plane when they carry
    information), each method's end marked."""
    curves = method_curves(tdf)
    if not curves:
        return _message("no time history to draw")
    panels = [("altitude", "t", "altitude", 1.0, 1e-3, "time from ignition [s]", "altitude [km]", "altitude"),
              ("speed", "t", "speed", 1.0, 1e-3, "time from ignition [s]", "speed (inertial) [km/s]", "speed"),
              ("flight_path_angle", "t", "flight_path_angle", 1.0, DEG, "time from ignition [s]",
               "flight-path angle [deg]", "flight-path angle (over 90 deg: moving back)"),
              ("thrust_pitch", "t", "thrust_pitch", 1.0, DEG, "time from ignition [s]",
               "thrust pitch above the local horizontal [deg]", "thrust direction (over 90 deg: tilted back)")]
    if not any("thrust_pitch" in c for c in curves.values()):
        panels = panels[:3]
    if carries_information(curves, "crossrange"):
        panels.append(("crossrange", "t", "crossrange", 1.0, 1e-3, "time from ignition [s]", "crossrange [km]",
                       "crossrange"))
    if carries_information(curves, "out_of_plane"):
        panels.append(("out_of_plane", "t", "out_of_plane", 1.0, DEG, "time from ignition [s]",
                       "thrust out of the xy plane [deg]", "thrust direction (out of plane)"))
    return _methods_figure(curves, panels, (f"{name}: " if name else "") + "every method against time")


def methods_thrust(tdf, name=""):
    """Every method's thrust and mass against time (E guidance throttles; the others burn at the rated thrust)."""
    curves = method_curves(tdf)
    if not curves:
        return _message("no time history to draw")
    top = max((float(np.nanmax(c["mass"])) for c in curves.values() if np.isfinite(c["mass"]).any()), default=0.0)
    # six-digit kilograms (a launcher on the pad) as tonnes: their tick labels would run into the axis label
    fm, um = (1e-3, "t") if top >= 1e4 else (1.0, "kg")
    panels = [("thrust", "t", "thrust", 1.0, 1e-3, "time from ignition [s]", "thrust [kN]", "thrust"),
              ("mass", "t", "mass", 1.0, fm, "time from ignition [s]", f"mass [{um}]", "mass")]
    return _methods_figure(curves, panels, (f"{name}: " if name else "") + "thrust and mass, every method")


def methods_xyz(tdf, which="position", name=""):
    """The thesis-style figures (Figs 4.9, 4.10): x, y, z (``position``), vx, vy, vz (``velocity``) or the
    thrust pitch and yaw in xyz (``steering``) against time, every method on each panel; a component that
    is the same constant for every method (z on a planar case) is not drawn."""
    curves = method_curves(tdf)
    if not curves:
        return _message("no time history to draw")
    spec = {"position": ([("x", 1e-3, "x [km]"), ("y", 1e-3, "y [km] (from the Earth's centre)"),
                          ("z", 1e-3, "z [km]")], "position in xyz (thesis Fig 4.9)"),
            "velocity": ([("vx", 1.0, "vx [m/s]"), ("vy", 1.0, "vy [m/s]"), ("vz", 1.0, "vz [m/s]")],
                         "velocity in xyz (thesis Fig 4.10)"),
            "steering": ([("pitch_xyz", DEG, "pitch in xyz [deg] (from x toward y)"),
                          ("yaw_xyz", DEG, "yaw in xyz [deg] (out of the xy plane)")],
                         "thrust direction in xyz")}[which]
    comps = [(k, f, lab) for k, f, lab in spec[0] if carries_information(curves, k)]
    if not comps:
        return _message(f"{which}: every component is constant")
    panels = [(k, "t", k, 1.0, f, "time from ignition [s]", lab, lab.split(" [")[0]) for k, f, lab in comps]
    dropped = [lab.split(" [")[0] for k, _, lab in spec[0] if k not in {c[0] for c in comps}]
    title = (f"{name}: " if name else "") + spec[1]
    note = f"not drawn (constant): {', '.join(dropped)}" if dropped else ""
    return _methods_figure(curves, panels, title, ncols=1, w=8.5, h=2.9, note=note)


#: the figures :func:`compare_figures` writes: file -> (function, what it shows)
COMPARE_FIGURES = {
    "altitude_downrange.png": (methods_altitude_downrange, "altitude against downrange"),
    "time_histories.png": (methods_time_histories, "altitude, speed, flight-path angle, thrust elevation"),
    "thrust.png": (methods_thrust, "thrust and mass"),
}
XYZ_FIGURES = {
    "position.png": (lambda t, name="": methods_xyz(t, "position", name), "x, y, z (thesis Fig 4.9)"),
    "velocity.png": (lambda t, name="": methods_xyz(t, "velocity", name), "vx, vy, vz (thesis Fig 4.10)"),
    "steering.png": (lambda t, name="": methods_xyz(t, "steering", name), "thrust pitch and yaw in xyz"),
}


def compare_figures(tdf, outdir, xyz=False, name=""):
    """Write ``mc compare``'s figures into ``outdir``; return their file names.

    Parameters
    ----------
    tdf : pandas.DataFrame
        ``trajectories.parquet`` (SI units).
    outdir : pathlib.Path
    xyz : bool
        Also the thesis-style ``position.png``, ``velocity.png``, ``steering.png``.
    name : str
        The scenario's name, for the titles.
    """
    from . import render

    figs = dict(COMPARE_FIGURES)
    if xyz:
        figs.update(XYZ_FIGURES)
    names = []
    for fname, (fn, _) in figs.items():
        data, err = render.draw(lambda fn=fn: fn(tdf, name=name))
        if err is not None:
            raise RuntimeError(f"{fname} could not be drawn:\n{err}")
        (outdir / fname).write_bytes(data)
        names.append(fname)
    return names

