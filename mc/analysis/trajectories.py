"""Ascent geometry and trajectory bundles: what the report's trajectory figures and ``mc compare``'s draw.

Everything is computed from the recorded states (``core.params.TRAJ_COLUMNS``, SI units) in the
xyz frame of the flight model (inertial, origin at the Earth's centre, y up through the ignition
point, x downrange, z = x cross y; ``docs/model.md``):

* **downrange** ``R_e (theta - theta_0)``, with ``theta = atan2(x, y)`` the angle travelled in the
  xy plane from the first recorded point (the release) and ``R_e = |r| - altitude`` the Earth's
  radius (the model's Earth is a sphere);
* **crossrange** ``R_e asin(z / |r|)``, out of the xy plane;
* **speed** ``|v|`` (inertial) and **flight-path angle**, the velocity's angle above the local
  horizontal counted from downrange (over 90 deg: moving back uprange);
* **thrust pitch** above the local horizontal, counted from downrange the same way
  (``atan2(u . r / |r|, u . e_theta)``), and the thrust's angle out of the xy plane,
  ``asin(u_z)``, for a thrust direction ``u`` given by its pitch and yaw in xyz
  (``gp = atan2(u_y, u_x)``, ``gy = asin(u_z)``: :func:`mc.studies.optimal_reference.steering_angles_xyz`).

A **bundle** (:func:`bundle`) is the set of a dataset's stored time histories summarised for a
reviewer: over the successful runs, the percentile bands (median, 2.5-97.5 %, 0.135-99.865 %) of
altitude, speed and dynamic pressure against time and of altitude against downrange, on common
grids; the failed runs kept whole, by status, to be drawn one by one.

The grids (the choice is the report's, stated on its page):

* **time**: from the latest first sample among the runs (the release; ignition where the
  scenario has no drop), in steps of :data:`TIME_STEP_S`, each run interpolated linearly
  between its recorded samples;
* **downrange**: :data:`DOWNRANGE_POINTS` equally spaced points from the release.

At each grid point the percentiles are over the successful runs **still flying** there (a run
leaves the sample at its last sample, its cut-off): up to the earliest end of a successful run
that is all of them; later, the runs that burn longer.  The bands stop where fewer than
:data:`MIN_RUNS_FOR_BANDS` are left; each successful run's end point (its cut-off) shows the
spread of the ends.  ``Bundle.flying`` counts the sample at every grid point.

Fewer than :data:`MIN_RUNS_FOR_BANDS` successful runs give no bands (their 0.135 % and 99.865 %
would be the extremes of a handful of runs): each run is kept as a curve instead.  At most
:data:`MAX_OK_RUNS` successful and :data:`MAX_FAILED_RUNS` failed runs are read (equally spaced
in run id), so that a 100,000-run dataset's bundle costs what a few thousand runs' does.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dataset import read_trajectory_columns, trajectory_ids

#: percentiles of the bands, %
BAND_PERCENTILES = (0.135, 2.5, 50.0, 97.5, 99.865)
#: step of the common time grid, s
TIME_STEP_S = 1.0
#: points of the common downrange grid
DOWNRANGE_POINTS = 301
#: fewest successful runs for percentile bands (fewer: each run drawn as a curve)
MIN_RUNS_FOR_BANDS = 20
#: most successful / failed runs read into a bundle (equally spaced in run id)
MAX_OK_RUNS = 2000
MAX_FAILED_RUNS = 500
#: the recorded columns a bundle reads
COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "altitude", "q")
#: the quantities of a bundle against time: name -> (column of :func:`ascent_table`, SI unit)
TIME_QUANTITIES = {"altitude": "m", "speed": "m/s", "q": "Pa"}


def _frame(x, y, z):
    """``r``, the unit radial vector and the unit downrange horizontal ``e_theta = (y, -x, 0) / hypot(x, y)``
    (the direction of growing ``theta = atan2(x, y)``) at each point."""
    r = np.sqrt(x * x + y * y + z * z)
    rho = np.hypot(x, y)
    with np.errstate(invalid="ignore", divide="ignore"):
        return r, (x / r, y / r, z / r), (y / rho, -x / rho)


def ascent_geometry(x, y, z, vx, vy, vz, altitude):
    """Downrange, crossrange, speed and flight-path angle of a recorded ascent.

    Parameters
    ----------
    x, y, z : array_like
        Position in the xyz frame, m (origin at the Earth's centre); the first element is the
        reference point of the downrange (the release).
    vx, vy, vz : array_like
        Velocity, m/s.
    altitude : array_like
        Altitude above the spherical Earth, m (``|r| - R_e``).

    Returns
    -------
    dict of ndarray
        ``downrange`` (m, along the surface in the xy plane from the first point), ``crossrange``
        (m, out of the xy plane), ``speed`` (m/s) and ``flight_path_angle`` (rad):
        ``atan2(v_r, s |v_h|)`` with ``v_r`` the radial velocity, ``v_h`` the horizontal one and
        ``s`` the sign of its downrange component -- above 90 deg the vehicle moves back uprange.
    """
    x, y, z, vx, vy, vz, h = (np.asarray(a, dtype=float) for a in (x, y, z, vx, vy, vz, altitude))
    if x.size == 0:
        e = np.zeros(0)
        return {"downrange": e, "crossrange": e, "speed": e, "flight_path_angle": e}
    r, (ux, uy, uz), (ex, ey) = _frame(x, y, z)
    re = float(r[0] - h[0])
    theta = np.unwrap(np.arctan2(x, y))
    v = np.sqrt(vx * vx + vy * vy + vz * vz)
    vr = vx * ux + vy * uy + vz * uz
    vd = vx * ex + vy * ey
    vh = np.sqrt(np.maximum(v * v - vr * vr, 0.0))
    return {"downrange": re * (theta - theta[0]), "crossrange": re * np.arcsin(np.clip(uz, -1.0, 1.0)),
            "speed": v, "flight_path_angle": np.arctan2(vr, np.where(vd < 0, -vh, vh))}


def thrust_angles(pitch_xyz, yaw_xyz, x, y, z):
    """The thrust direction against the local horizontal and against the xy plane.

    Parameters
    ----------
    pitch_xyz, yaw_xyz : array_like
        The thrust direction ``u`` in xyz, rad: ``pitch = atan2(u_y, u_x)``, ``yaw = asin(u_z)``
        (NaN where no engine burns).
    x, y, z : array_like
        Position, m (origin at the Earth's centre).

    Returns
    -------
    pitch, out_of_plane : ndarray
        The thrust's pitch above the local horizontal, rad: ``atan2(u . r / |r|, u . e_theta)``
        with ``e_theta`` the downrange horizontal (over 90 deg: tilted back uprange); its angle
        out of the xy plane, ``asin(u_z)``, rad (NaN where the pitch or yaw is).
    """
    p, w, x, y, z = (np.asarray(a, dtype=float) for a in (pitch_xyz, yaw_xyz, x, y, z))
    u = (np.cos(w) * np.cos(p), np.cos(w) * np.sin(p), np.sin(w))
    _, (rx, ry, rz), (ex, ey) = _frame(x, y, z)
    up = u[0] * rx + u[1] * ry + u[2] * rz
    down = u[0] * ex + u[1] * ey
    return np.arctan2(up, down), np.arcsin(np.clip(u[2], -1.0, 1.0))


def ascent_table(a):
    """:func:`ascent_geometry` of one time history given as an array of :data:`COLUMNS`.

    Returns
    -------
    dict of ndarray
        ``t`` (s), ``downrange`` (m), ``altitude`` (m), ``speed`` (m/s), ``q`` (Pa).
    """
    t, x, y, z, vx, vy, vz, h, q = (a[:, j] for j in range(9))
    g = ascent_geometry(x, y, z, vx, vy, vz, h)
    return {"t": t, "downrange": g["downrange"], "altitude": h, "speed": g["speed"], "q": q}


@dataclass
class Bundle:
    """A dataset's stored time histories, summarised (see the module docstring).

    Attributes
    ----------
    n_runs, n_stored : int
        Runs in the dataset; runs with a stored time history.
    ok_ids : ndarray of int
        The successful runs read (their time histories make the bands).
    n_ok_stored : int
        Successful runs with a stored time history (``len(ok_ids)`` unless capped).
    time : ndarray
        The common time grid, s from ignition (empty without bands).
    downrange : ndarray
        The common downrange grid, m.
    bands : dict
        ``{quantity: (len(BAND_PERCENTILES), len(grid)) array}`` for ``altitude``, ``speed``,
        ``q`` against ``time`` (SI: m, m/s, Pa) and ``altitude_downrange`` (m) against
        ``downrange``; empty with fewer than :data:`MIN_RUNS_FOR_BANDS` successful runs.
    ok_curves : list of dict
        Each successful run's :func:`ascent_table` when there are no bands (else empty).
    ok_ends : dict
        ``{quantity: array}`` of each successful run's last sample (``t``, ``downrange``,
        ``altitude``, ``speed``, ``q``).
    failed : dict
        ``{status: [ascent_table of each failed run read, ...]}``.
    failed_stored : dict
        ``{status: runs of that status with a stored time history}`` (before the cap).
    flying : dict
        ``{"time": array, "downrange": array}``: the successful runs still flying at each grid point
        (the sample of the bands there).
    """

    n_runs: int = 0
    n_stored: int = 0
    ok_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    n_ok_stored: int = 0
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    downrange: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bands: dict = field(default_factory=dict)
    ok_curves: list = field(default_factory=list)
    ok_ends: dict = field(default_factory=dict)
    failed: dict = field(default_factory=dict)
    failed_stored: dict = field(default_factory=dict)
    flying: dict = field(default_factory=dict)
    percentiles: tuple = BAND_PERCENTILES

    @property
    def has_bands(self):
        return bool(self.bands)


def _spaced(ids, k):
    """At most ``k`` of ``ids``, equally spaced (all of them if there are no more)."""
    ids = np.asarray(ids, dtype=np.int64)
    if len(ids) <= k:
        return ids
    return ids[np.unique(np.linspace(0, len(ids) - 1, k).round().astype(np.int64))]


def _grid_values(curves, key, xkey, grid):
    """Each curve's ``key`` interpolated linearly at ``grid`` of its ``xkey``, NaN outside the curve's own
    range (before its first or after its last sample): (runs, len(grid))."""
    out = np.full((len(curves), len(grid)), np.nan)
    for i, c in enumerate(curves):
        xs = c[xkey]
        if xkey != "t":  # downrange grows along an ascent; a flat stretch (none flown) must not reverse it
            xs = np.maximum.accumulate(xs)
        inside = (grid >= xs[0]) & (grid <= xs[-1])
        out[i, inside] = np.interp(grid[inside], xs, c[key])
    return out


def _percentiles(values, percentiles, min_runs):
    """Percentiles over the runs with a value at each grid point (NaN where fewer than ``min_runs``).

    ``numpy.percentile``'s default (linear interpolation between order statistics, at rank
    ``p (n - 1)``), column by column over each column's finite values, vectorised (``nanpercentile``
    along an axis loops in Python over the columns).
    """
    n = np.count_nonzero(np.isfinite(values), axis=0)
    s = np.sort(values, axis=0)  # NaN last
    keep = n >= max(min_runs, 1)
    out = np.full((len(percentiles), values.shape[1]), np.nan)
    if keep.any():
        s, m = s[:, keep], n[keep]
        pos = np.asarray(percentiles, dtype=float)[:, None] / 100.0 * (m[None, :] - 1)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, m[None, :] - 1)
        f = pos - lo
        cols = np.arange(s.shape[1])[None, :]
        a, b = s[lo, cols], s[hi, cols]
        out[:, keep] = np.where(f >= 0.5, b - (b - a) * (1 - f), a + (b - a) * f)
    return out, n


def bands(curves, percentiles=BAND_PERCENTILES, time_step=TIME_STEP_S, downrange_points=DOWNRANGE_POINTS,
          min_runs=MIN_RUNS_FOR_BANDS):
    """Percentile bands of ascent curves on the common grids (module docstring).

    Parameters
    ----------
    curves : list of dict
        :func:`ascent_table` of each run (successful runs).
    percentiles : sequence of float
        %, each row of a band.
    time_step : float
        s, the time grid's step.
    downrange_points : int
        Points of the downrange grid.
    min_runs : int
        Fewest runs still flying for a band (beyond: NaN, and the grids end there).

    Returns
    -------
    time, downrange, bands, flying
        The grids (s, m), ``{quantity: (len(percentiles), len(grid))}`` (SI units) and ``{"time": n,
        "downrange": n}``, the runs still flying at each grid point.
    """
    if not curves:
        return np.zeros(0), np.zeros(0), {}, {}
    t0 = max(float(c["t"][0]) for c in curves)
    ends = np.sort([float(c["t"][-1]) for c in curves])
    t1 = ends[max(0, len(ends) - min_runs)]  # the last time at least min_runs are still flying
    time = np.arange(t0, t1, time_step)
    time = np.append(time, t1) if not len(time) or time[-1] < t1 else time
    d_end = np.sort([float(np.max(c["downrange"])) for c in curves])
    dr = np.linspace(0.0, d_end[max(0, len(d_end) - min_runs)], downrange_points)
    out, flying = {}, {}
    for k in TIME_QUANTITIES:
        out[k], flying["time"] = _percentiles(_grid_values(curves, k, "t", time), percentiles, min_runs)
    out["altitude_downrange"], flying["downrange"] = _percentiles(
        _grid_values(curves, "altitude", "downrange", dr), percentiles, min_runs)
    return time, dr, out, flying


def bundle(d, runs, max_ok=MAX_OK_RUNS, max_failed=MAX_FAILED_RUNS, min_runs=MIN_RUNS_FOR_BANDS):
    """The trajectory bundle of dataset ``d`` (see the module docstring).

    Parameters
    ----------
    d : path of the dataset directory
    runs : pandas.DataFrame
        Its runs table (``run_id``, ``status``).
    max_ok, max_failed : int
        Most successful and failed runs read (equally spaced in run id).
    min_runs : int
        Fewest successful runs for percentile bands.

    Returns
    -------
    Bundle
    """
    stored = trajectory_ids(d)
    status = dict(zip(runs["run_id"].astype(np.int64).tolist(), runs["status"].astype(str).tolist()))
    have = [i for i in stored.tolist() if i in status]
    ok = np.array([i for i in have if status[i] == "ok"], dtype=np.int64)
    bad = [i for i in have if status[i] != "ok"]
    failed_stored = {}
    for i in bad:
        failed_stored[status[i]] = failed_stored.get(status[i], 0) + 1
    ok_read = _spaced(ok, max_ok)
    bad_read = _spaced(np.array(bad, dtype=np.int64), max_failed)
    arrays = read_trajectory_columns(d, np.concatenate([ok_read, bad_read]).tolist(), COLUMNS)
    b = Bundle(n_runs=len(runs), n_stored=len(have), ok_ids=ok_read, n_ok_stored=len(ok),
               failed_stored=failed_stored)
    curves = [ascent_table(arrays[i]) for i in ok_read.tolist() if i in arrays and len(arrays[i])]
    if curves:
        b.ok_ends = {k: np.array([c[k][-1] for c in curves]) for k in ("t", "downrange", "altitude", "speed", "q")}
    if len(curves) >= min_runs:
        b.time, b.downrange, b.bands, b.flying = bands(curves, min_runs=min_runs)
    else:
        b.ok_curves = curves
    for i in bad_read.tolist():
        if i in arrays and len(arrays[i]):
            b.failed.setdefault(status[i], []).append(ascent_table(arrays[i]))
    return b
