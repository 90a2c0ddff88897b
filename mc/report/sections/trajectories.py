"""The report's "Trajectory bundle" section: the dataset's stored time histories as one figure.

It applies when the dataset holds time histories (a campaign's ``[output] trajectories =
"decimated"`` or ``"selected"``).  The figure (:func:`mc.report.trajectory_plots.bundle`) is
started at once in a child process of its own (``r.figure(..., early=True)``): the time histories
are read and summarised there (:func:`mc.analysis.trajectories.bundle`) while this process
computes the other sections, so that reading a few hundred files costs the report no wall time on
two cores.
"""
from __future__ import annotations

import html
from functools import partial
from pathlib import Path

from ...analysis import trajectories as TR
from ...dataset import trajectory_ids
from .. import trajectory_plots


def _ids(ds):
    return trajectory_ids(ds.path) if Path(ds.path).is_dir() else []


def applies(r, ds):
    """Only when the dataset stores time histories."""
    return len(_ids(ds)) > 0


def build(r, ds):
    ids = set(int(i) for i in _ids(ds))
    runs = ds.runs[["run_id", "status"]]
    have = runs[runs["run_id"].isin(ids)]
    n_ok = int((have["status"] == "ok").sum())
    n_fail = len(have) - n_ok
    every = (ds.manifest.get("output") or {}).get("every")
    mode = (ds.manifest.get("output") or {}).get("trajectories")
    rec = f" ({html.escape(str(mode))}" + (f", every {int(every)}th integrator step" if every and mode == "decimated"
                                           else "") + ")" if mode else ""
    pct = TR.BAND_PERCENTILES
    r.p(f"Time histories stored for {len(have):,} of {len(ds.runs):,} runs{rec}: {n_ok:,} successful, "
        f"{n_fail:,} failed.")
    cap_ok = (f" At most {TR.MAX_OK_RUNS:,} successful and {TR.MAX_FAILED_RUNS:,} failed runs are read, equally "
              "spaced in run id." if n_ok > TR.MAX_OK_RUNS or n_fail > TR.MAX_FAILED_RUNS else "")
    if n_ok >= TR.MIN_RUNS_FOR_BANDS:
        bands = (f"Successful runs: the median (dark line) and the {pct[1]:g}-{pct[3]:g} % and {pct[0]:g}-{pct[4]:g} "
                 f"% percentile bands, at each point of a common grid (every {TR.TIME_STEP_S:g} s from the release "
                 f"in time; {TR.DOWNRANGE_POINTS} equally spaced points in downrange), over the successful runs "
                 "still flying there (each run interpolated linearly between its samples; a run leaves the sample "
                 "at its cut-off, so after the earliest cut-off the bands describe the runs that burn longer); the "
                 f"bands end where fewer than {TR.MIN_RUNS_FOR_BANDS} are left. Dots: each successful run's end. ")
        if n_ok < 1000:
            bands += (f"With {n_ok:,} runs the {pct[0]:g} % and {pct[4]:g} % percentiles are those of the two or "
                      "three most extreme runs (sample estimates, no confidence). ")
    else:
        bands = (f"Only {n_ok} successful runs stored (fewer than {TR.MIN_RUNS_FOR_BANDS}): each is drawn as a line, "
                 "with no percentile band. ")
    r.figure(partial(trajectory_plots.bundle_from_dataset, ds.path, runs, ds.name), "trajectory_bundle", weight=14,
             early=True,
             caption=bands + "Failed runs: one thin line each, in its status colour, a cross at its end (the state "
                     "where it failed or cut off). Downrange is along the Earth's surface in the plane of the "
                     "release (the xy plane), from the release point; speed is inertial. The dynamic-pressure panel "
                     f"stops where q has fallen below {trajectory_plots.Q_SHOWN * 100:g} % of its peak for good "
                     "(its title says when), if that is well before the end of the flight." + cap_ok)
