"""How long ``python -m mc report`` takes: the whole process, on the thesis campaign at 500 and 100,000 runs.

    python bench/bench_report.py [--repeat 5] [--sizes 500,100000] [--workers 1,2]
                                 [--trajectories with,without] [--against DIR] [--profile]

Datasets (made once, kept under ``runs/``; a real campaign, not a synthetic table):

* ``runs/thesis-mc``: ``python -m mc run campaigns/thesis-monte-carlo.toml --out runs/thesis-mc``
  (the README's main job, 500 runs, with the decimated time histories the campaign records: the
  report's trajectory bundle);
* ``runs/thesis-mc-notraj``: the same dataset without its ``trajectories/`` (the manifest, the
  samples and the run parts hard-linked or copied: the same bytes), for the report without the
  bundle, measured side by side (``--trajectories with,without``, the default at 500 runs);
* ``runs/thesis-mc-100k``: the same campaign with ``--runs 100000`` (800 Parquet parts of 125
  runs, as the campaign file's ``chunk_size`` writes them; about a minute to fly with 2 jobs),
  flown from a copy of the campaign that records no time history (100,000 of them would be
  1.5 GB; the report reads at most 2,500 of them anyway: ``mc.analysis.trajectories``).

Each measurement is a fresh ``python -m mc report DATASET --out TMP`` process (interpreter,
imports, reading the dataset, statistics, every table and figure, the HTML): the wall time from
start to exit, and the CPU seconds of the process and of the figure process it forks.  The
configurations -- figures drawn by 1 or 2 processes (``MC_REPORT_JOBS``), and with
``--against DIR`` the same command run from another checkout (e.g. the code before this
change, for a ratio measured side by side) -- alternate within each repeat so that load from
elsewhere on a shared machine hits them alike.  Printed: median, best and worst wall of
``--repeat`` runs, median CPU, and the share of the machine other processes used meanwhile
(busy CPU from ``/proc/stat`` minus the command's own): a figure taken while that share is high
is not the machine's.  Targets (issue 15): 5 s at 500 runs, 15 s at 100,000 runs.

``--profile`` adds, for the first size, where the time goes inside one report (imports, reading,
each section, drawing the figures), measured in-process.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_suite import without_trajectories  # noqa: E402
THESIS = ROOT / "campaigns" / "thesis-monte-carlo.toml"
DATASETS = {500: ROOT / "runs" / "thesis-mc", 100_000: ROOT / "runs" / "thesis-mc-100k"}
TARGET_S = {500: 5.0, 100_000: 15.0}


def busy_cpu_s():
    """CPU seconds the whole machine has spent busy since boot (``/proc/stat``: all but idle and iowait)."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except OSError:
        return float("nan")
    return (sum(v[:8]) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


def dataset(n):
    """The thesis campaign's dataset with ``n`` runs (flown once if missing)."""
    path = DATASETS.get(n, ROOT / "runs" / f"thesis-mc-{n}")
    if (path / "manifest.json").is_file() and (path / "runs").is_dir():
        return path
    camp = THESIS if n == 500 else without_trajectories(THESIS, ROOT / "runs" / ".campaigns")
    cmd = [sys.executable, "-m", "mc", "run", str(camp), "--out", str(path), "--quiet"]
    if n != 500:
        cmd += ["--runs", str(n), "--jobs", "2"]
    print(f"flying {n} runs: {' '.join(cmd)}", flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    return path


def without_trajectories(src):
    """``src`` without its ``trajectories/``: ``runs/<name>-notraj`` (files hard-linked where possible)."""
    dst = src.with_name(src.name + "-notraj")
    if (dst / "manifest.json").is_file():
        return dst
    tmp = dst.with_name("." + dst.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)

    def link(a, b):
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)
    shutil.copytree(src, tmp, ignore=shutil.ignore_patterns("trajectories", "report"), copy_function=link)
    os.replace(tmp, dst)
    return dst


def disk_bytes(path):
    """(files, bytes of their contents, bytes allocated on disk) under ``path``."""
    n = size = alloc = 0
    for f in Path(path).rglob("*"):
        if f.is_file():
            st = f.stat()
            n, size, alloc = n + 1, size + st.st_size, alloc + st.st_blocks * 512
    return n, size, alloc


def report_once(ds, out, cwd, workers):
    """One ``python -m mc report`` process: wall s, CPU s (itself and the children it waited for), others' share."""
    env = dict(os.environ, PYTHONPATH=str(cwd))
    if workers is not None:
        env["MC_REPORT_JOBS"] = str(workers)
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "mc", "report", str(ds), "--out", str(out)]
    with tempfile.TemporaryFile("w+") as fo, tempfile.TemporaryFile("w+") as fe:
        b0 = busy_cpu_s()
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=fo, stderr=fe, text=True)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        so, se = fo.read(), fe.read()
    if p.returncode != 0 or not (Path(out) / "report.html").is_file():
        raise SystemExit(f"report failed: {' '.join(cmd)} (in {cwd})\n{so}\n{se}")
    cpu = ru.ru_utime + ru.ru_stime
    others = max(0.0, busy_cpu_s() - b0 - cpu) / (wall * (os.cpu_count() or 1))
    return wall, cpu, others


def _median(xs):
    xs = sorted(xs)
    n = len(xs)
    return float("nan") if not n else xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def profile(ds):
    """Where the time goes inside one report (in this process: imports, reading, sections, figures)."""
    code = r"""
import sys, time
t0 = time.perf_counter()
import matplotlib; matplotlib.use("Agg")
import mc.report as R
from mc.analysis import stats
from mc.report import render
t1 = time.perf_counter()
rows = [("imports (matplotlib, pandas, pyarrow, scipy.special, mc)", t1 - t0)]
orig = R.Section.write
def timed(self, r, ds):
    a = time.perf_counter(); out = orig(self, r, ds); rows.append((f"section {self.key} (tables, statistics)", time.perf_counter() - a)); return out
R.Section.write = timed
orig_finish = R.Report.finish
def finish(self, workers=None):
    a = time.perf_counter(); n = len(self._pending); orig_finish(self, workers)
    rows.append((f"drawing the {n} figures ({render.default_workers() if workers is None else workers} processes)", time.perf_counter() - a))
R.Report.finish = finish
a = time.perf_counter(); ds = stats.load(sys.argv[1]); rows.append(("reading the dataset", time.perf_counter() - a))
import tempfile
R.write_report(ds, tempfile.mkdtemp())
rows.append(("total", time.perf_counter() - t0))
for k, v in rows:
    print(f"    {k:62s} {v:6.2f} s")
"""
    subprocess.run([sys.executable, "-c", code, str(ds)], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                   check=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="reports per configuration (default 5)")
    ap.add_argument("--sizes", default="500,100000", help="dataset sizes (default 500,100000)")
    ap.add_argument("--workers", default="1,2", help="figure processes to compare (default 1,2)")
    ap.add_argument("--trajectories", default="with,without",
                    help="at 500 runs: the dataset with its time histories, without them, or both (default)")
    ap.add_argument("--against", metavar="DIR", help="also time the report of another checkout (its mc/)")
    ap.add_argument("--profile", action="store_true", help="where the time goes, for the first size")
    a = ap.parse_args(argv)
    sizes = [int(s) for s in a.sizes.split(",") if s.strip()]
    workers = [int(w) for w in a.workers.split(",") if w.strip()]
    kinds = [k.strip() for k in a.trajectories.split(",") if k.strip()]
    configs = [(f"this checkout, figures in {w} process{'es' if w > 1 else ''}", ROOT, w) for w in workers]
    if a.against:
        configs.append((f"{a.against} (its default)", Path(a.against).resolve(), None))
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    print(f"bench_report {_dt.datetime.now().astimezone().isoformat(timespec='minutes')}  {platform.node()}  "
          f"{os.cpu_count()} cores  python {platform.python_version()}  load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    # (size, label of the dataset, path): at 500 runs with and without the time histories
    dss = []
    for n in sizes:
        d = dataset(n)
        has = (d / "trajectories").is_dir()
        if n == 500 and has:
            for k in kinds:
                dss.append((n, f"{k} trajectories", d if k == "with" else without_trajectories(d)))
        else:
            dss.append((n, "with trajectories" if has else "no trajectories", d))
    for n, lab, d in dss:
        if (d / "trajectories").is_dir():
            f, size, alloc = disk_bytes(d / "trajectories")
            g, size_all, alloc_all = disk_bytes(d)
            print(f"  {n:,} runs, {lab}: trajectories/ {f:,} files, {size / 2**20:.1f} MiB "
                  f"({alloc / 2**20:.1f} MiB on disk) of the dataset's {size_all / 2**20:.1f} MiB "
                  f"({alloc_all / 2**20:.1f} MiB on disk)")
    tmp = Path(tempfile.mkdtemp(prefix="bench-report-"))
    res = {(n, lab, c[0]): [] for n, lab, _ in dss for c in configs}
    try:
        for rep in range(a.repeat):
            for n, lab, d in dss:
                for name, cwd, w in configs:
                    res[(n, lab, name)].append(report_once(d, tmp / "out", cwd, w))
            print(f"  repeat {rep + 1}/{a.repeat} done", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print()
    print(f"python -m mc report, whole process, {a.repeat} runs each (median [best - worst] wall; median CPU; "
          "others' share of the machine)")
    print(f"{'runs':>8}  {'dataset':19s} {'configuration':50s} {'median':>7} {'best':>6} {'worst':>6} {'CPU':>6}  "
          f"{'others':>6}  target")
    for n in sizes:
        base = None
        for (m, lab, name), xs in res.items():
            if m != n:
                continue
            walls = [x[0] for x in xs]
            med = _median(walls)
            base = med if base is None else base
            t = TARGET_S.get(n)
            verdict = "" if t is None else (f"<= {t:g} s: {'met' if med <= t else 'NOT met'}")
            print(f"{n:>8,}  {lab:19s} {name:50s} {med:6.2f}s {min(walls):5.2f}s {max(walls):5.2f}s "
                  f"{_median([x[1] for x in xs]):5.2f}s  {_median([x[2] for x in xs]) * 100:5.0f} %  {verdict}"
                  + (f"  ({med / base:.2f}x the first row)" if med != base else ""))
    if a.profile:
        print(f"\nwhere the time goes, {dss[0][0]:,} runs, {dss[0][1]} (one report, in-process):")
        profile(dss[0][2])


if __name__ == "__main__":
    main()
