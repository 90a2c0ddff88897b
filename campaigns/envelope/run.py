"""Run the shipped envelope studies: every law's grid campaign, the free optimum's reach, the reports, the figure.

    python campaigns/envelope/run.py [--out runs/envelope] [--jobs N] [--no-optimum] [--only TEXT]
                                     [--figure docs/figures/envelope_reach.png]

* each ``campaigns/envelope/<law>-*.toml`` is flown with ``mc run`` (a grid campaign: a few hundred
  runs of the numba kernel, seconds each) into ``OUT/<name>``;
* each ``campaigns/envelope/optimum-*.toml`` is solved with ``mc reach`` (the minimum-propellant
  ascent at every grid point, CasADi + Ipopt: seconds to a minute per point, ``--jobs`` at once)
  into ``OUT/<name>``;
* each dataset gets its report (``OUT/<name>/report/report.html``); a law's report is drawn against
  the optimum over the same axes and Earth (``--compare``);
* the reach of every law beside the optimum's limit is drawn as one figure (``--figure``) and
  tabulated (``OUT/reach.csv``).

A dataset already complete is kept (delete its directory to fly it again); an interrupted one is
resumed.  See docs/envelope.md for what the maps show and what the results say.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: the figure's panels: (title, study suffix shared by a law's file and its optimum's)
PANELS = [("release speed, Earth not rotating", "speed-altitude"),
          ("release speed, Earth rotating", "speed-altitude-rotating"),
          ("release flight-path angle (300 m/s), Earth not rotating", "fpa-altitude")]


def _study(stem):
    """(law label, study suffix) of a campaign name: 'igm-thesis-tangent-speed-altitude' -> ..."""
    for _, suffix in sorted(PANELS, key=lambda p: -len(p[1])):
        if stem.endswith("-" + suffix):
            return stem[: -len(suffix) - 1], suffix
    return stem, ""


def _complete(d):
    from mc import dataset as ds

    try:
        return bool(ds.read_manifest(d).get("complete"))
    except (OSError, ValueError):
        return False


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="runs/envelope", help="where the datasets go (default runs/envelope)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--no-optimum", action="store_true", help="skip mc reach (the optimum: the slow part)")
    p.add_argument("--only", default="", help="only the campaigns whose name contains this text")
    p.add_argument("--figure", default=str(ROOT / "docs" / "figures" / "envelope_reach.png"),
                   help="the reach figure (default docs/figures/envelope_reach.png)")
    p.add_argument("--no-reports", action="store_true", help="datasets and figure only")
    a = p.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import mc
    from mc.analysis import stats
    from mc.analysis.envelope import reach_lines
    from mc.report.sections.envelope import reach_figure
    from mc.studies.reach import run_reach
    from mc.report import write_report

    out = Path(a.out)
    files = sorted(f for f in HERE.glob("*.toml") if a.only in f.stem)
    laws = [f for f in files if not f.stem.startswith("optimum-")]
    opts = [] if a.no_optimum else [f for f in files if f.stem.startswith("optimum-")]
    for f in laws + opts:
        d = out / f.stem
        if _complete(d):
            print(f"{f.stem}: complete, kept ({d})")
            continue
        t0 = time.perf_counter()
        if f in laws:
            res = mc.run_campaign(f, d, jobs=a.jobs, resume=d.exists())
            print(res.summary() + f" ({time.perf_counter() - t0:.0f} s)")
        else:
            c = run_reach(f, d, jobs=a.jobs, resume=d.exists(),
                          progress=lambda i, n: print(f"\r  {f.stem}: {i}/{n} points", end="", flush=True))
            print(f"\r{f.stem}: the optimum at {sum(c.values())} points, {c.get('ok', 0)} within reach "
                  f"({time.perf_counter() - t0:.0f} s)")
    loaded = {f.stem: stats.load(out / f.stem) for f in sorted(HERE.glob("*.toml")) if _complete(out / f.stem)}
    if not a.no_reports:
        for name, ds in loaded.items():
            law, suffix = _study(name)
            other = loaded.get(f"optimum-{suffix}") if not name.startswith("optimum-") else None
            path = write_report(ds, out / name / "report", other=other)
            print(f"wrote {path}")
    panels, rows = [], []
    for title, suffix in PANELS:
        laws_here = [(_study(n)[0], ds) for n, ds in loaded.items()
                     if _study(n)[1] == suffix and not n.startswith("optimum-")]
        opt = loaded.get(f"optimum-{suffix}")
        if not laws_here and opt is None:
            continue
        panels.append((title, laws_here, opt))
        for label, ds in laws_here + ([("optimum", opt)] if opt is not None else []):
            x, high, lim = reach_lines(ds)
            for xi, hi, li in zip(x, high, lim):
                rows.append({"study": suffix, "law": label, "x": xi, "highest_reached_m": hi, "limit_by_margin_m": li})
    if panels:
        import pandas as pd

        fig = reach_figure(panels)
        Path(a.figure).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(a.figure, dpi=90)
        pd.DataFrame(rows).to_csv(out / "reach.csv", index=False)
        print(f"wrote {a.figure} and {out / 'reach.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
