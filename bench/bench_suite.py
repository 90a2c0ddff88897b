"""The benchmark suite: one command, one table -- flight core, campaigns at 500 / 10,000 / 100,000 runs, Dask.

    python bench/bench_suite.py [--quick] [--repeat 3] [--sizes 500,10000,100000] [--no-core]

Prints the machine (CPU model, cores, RAM, Python / numba / numpy / pyarrow / dask versions, date,
load average), then one table:

* **flight core**: ms per run of the kernel and its speed ratio against the numpy +
  ``solve_ivp`` baseline at equal or better accuracy -- from ``bench/bench_core.py``, run as it
  is (its own measurement; this suite only reads the two figures from its output);
* **campaigns**: the thesis campaign (``campaigns/thesis-monte-carlo.toml``, as the engine flies it
  without the time histories it records for the report: :func:`without_trajectories`;
  ``bench/bench_trajectories.py`` measures what they add) at each ``--sizes``
  run count with ``--jobs 1`` and ``--jobs 2``, each a fresh ``python -m mc run ... --quiet``
  process (interpreter, imports, kernels from numba's cache, sampling, fan-out, Parquet):
  wall seconds; engine overhead per run (jobs 1: fan-out wall minus the kernel's own time, plus
  sampling, per run -- the definition of ``bench/bench_campaign.py``); peak resident memory;
  parallel efficiency at 2 jobs, ``T_fanout(1) / (2 T_fanout(2))`` and for the whole command,
  beside what the machine allows: the kernel alone run in two processes at once
  (``kernel_s(1) / kernel_s(2)``, summed kernel seconds of the workers);
* **Dask**: the same campaign at 10,000 runs with ``--backend dask --jobs 2`` (a
  ``LocalCluster`` of 2 single-threaded worker processes started by the command) against the
  local backend with ``--jobs 2``: overhead of the fan-out and of the whole command, as the
  median over the repeats of the ratio Dask / local (each repeat runs the two back to back).

Memory: the peak of the **sum of the resident set sizes of the whole process tree** (the command,
its loky workers or Dask nannies and workers), read from ``/proc/PID/statm`` every 50 ms (Linux
only; an upper bound: pages shared between processes -- libraries -- count once per process; a
spike shorter than 50 ms can be missed), and the largest single process's peak
(``ru_maxrss`` from ``wait4``: exact, kept by the kernel).

Runs are interleaved (sizes and jobs alternate in each repeat) so that load from elsewhere on a
shared machine hits every configuration alike; the best of ``--repeat`` is reported, with the
median of the walls (the 100,000 run campaigns are run once unless ``--repeat-large``).  The share
of the machine that other processes used during each campaign is printed (busy CPU time from
``/proc/stat`` minus the command's own): figures taken while it is high are not the machine's.  ``--quick``: sizes 500 and 10,000, one
repeat, a short core benchmark (about a minute).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
THESIS = ROOT / "campaigns" / "thesis-monte-carlo.toml"
POLL_S = 0.05


def without_trajectories(campaign, directory):
    """A copy of a campaign file that records no time history, in ``directory``; the file itself if it records none.

    The engine's benchmarks and the streaming tests fly the thesis campaign at up to 100,000 runs:
    its ``[output] trajectories = "decimated"`` (the report's trajectory bundle, 500 files at 500
    runs) would write one file per run.  The copy has ``trajectories = "none"`` and its scenario by
    absolute path; its runs (the rows of the runs table) are the same.
    """
    campaign = Path(campaign)
    text = campaign.read_text()
    new = re.sub(r'(?m)^(\s*trajectories\s*=\s*)"(decimated|selected)"', r'\1"none"', text)
    new = re.sub(r"(?m)^\s*runs\s*=\s*\[[^\]]*\]\s*$", "", new) if new != text else new  # selected's run ids
    if new == text:
        return campaign
    m = re.search(r'(?m)^scenario\s*=\s*"([^"]*)"', new)
    if m:
        new = new[:m.start()] + f'scenario = "{(campaign.parent / m.group(1)).resolve()}"' + new[m.end():]
    out = Path(directory) / f"{campaign.stem}-no-trajectories.toml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(new)
    return out


# ---- measuring a process tree ---------------------------------------------------------------
def process_tree(pid):
    """``pid`` and all its descendants (from ``/proc/PID/task/TID/children``)."""
    out, i = [pid], 0
    while i < len(out):
        p = out[i]
        i += 1
        try:
            for t in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{t}/children") as f:
                    out += [int(x) for x in f.read().split()]
        except OSError:
            pass  # the process ended meanwhile
    return out


_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def rss_bytes(pid):
    """Resident set size of one process in bytes (0 if it is gone)."""
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1]) * _PAGE
    except (OSError, IndexError, ValueError):
        return 0


def busy_cpu_s():
    """CPU seconds the whole machine has spent busy since boot (``/proc/stat``: all but idle and iowait)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return (sum(v[:8]) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


def run_measured(cmd, cwd=ROOT, env=None):
    """Run ``cmd``; return its exit code, wall s, peak tree RSS and largest process peak (bytes),
    processes, stdout, stderr, and the share of the machine other processes used meanwhile."""
    env = dict(os.environ if env is None else env, PYTHONPATH=str(ROOT))
    with tempfile.TemporaryFile("w+") as fo, tempfile.TemporaryFile("w+") as fe:
        b0 = busy_cpu_s()
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=fo, stderr=fe, text=True)
        peak = procs = 0
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            tree = process_tree(p.pid)
            peak = max(peak, sum(rss_bytes(q) for q in tree))
            procs = max(procs, len(tree))
            time.sleep(POLL_S)
        wall = time.perf_counter() - t0
        # CPU time of the command and the descendants it waited for, against what the machine did meanwhile
        # (this poller's own few ms included in the latter)
        others = max(0.0, busy_cpu_s() - b0 - ru.ru_utime - ru.ru_stime) / (wall * (os.cpu_count() or 1))
        p.returncode = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        return p.returncode, wall, peak, ru.ru_maxrss * 1024, procs, fo.read(), fe.read(), others


def campaign(n, jobs, tmp, backend="local"):
    """One ``python -m mc run`` of the thesis campaign with ``n`` runs; its figures and manifest timing."""
    out = Path(tmp) / f"ds-{n}-{jobs}-{backend}-{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "mc", "run", str(without_trajectories(THESIS, tmp)), "--out", str(out), "--runs",
           str(n), "--jobs", str(jobs), "--quiet"]
    if backend != "local":
        cmd += ["--backend", backend]
    code, wall, peak, largest, procs, so, se, others = run_measured(cmd)
    if code != 0:
        raise SystemExit(f"campaign failed ({code}): {' '.join(cmd)}\n{se}")
    man = json.loads((out / "manifest.json").read_text())
    shutil.rmtree(out)
    return {"wall": wall, "peak": peak, "largest": largest, "procs": procs, "timing": man["timing"],
            "counts": man["status_counts"], "summary": so.strip(), "others": others}


# ---- the machine ----------------------------------------------------------------------------
def machine():
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        kb = next(int(ln.split()[1]) for ln in Path("/proc/meminfo").read_text().splitlines()
                  if ln.startswith("MemTotal"))
        ram = f"{kb / 2**20:.1f} GiB"
    except (OSError, StopIteration):
        ram = "?"
    from importlib.metadata import PackageNotFoundError, version

    libs = []
    for name in ("numba", "numpy", "pyarrow", "joblib", "dask", "distributed"):
        try:
            libs.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            libs.append(f"{name} -")
    virt = ""
    if Path("/sys/hypervisor").exists() or "hypervisor" in Path("/proc/cpuinfo").read_text():
        virt = ", virtual machine"
    return {"cpu": cpu, "cores": os.cpu_count(), "ram": ram, "python": platform.python_version(),
            "libs": ", ".join(libs), "os": f"{platform.system()} {platform.release()}{virt}",
            "date": _dt.datetime.now().astimezone().isoformat(timespec="minutes")}


# ---- the flight core (bench/bench_core.py, run as it is) ---------------------------------------
def core_figures(quick):
    """ms per run and the scipy-baseline ratio at the default step, read from bench/bench_core.py's output."""
    args = ["--runs", "500", "--repeats", "3", "--scipy-runs", "1"] if quick else ["--scipy-runs", "1"]
    p = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_core.py"), *args], cwd=ROOT,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True)
    if p.returncode != 0:
        return {"error": (p.stderr.strip().splitlines() or ["bench_core.py failed"])[-1]}
    out = p.stdout
    ms = re.search(r"numba:\s+([0-9.]+) ms per run at dt ([0-9.]+) s", out)
    res = {"cmd": "python bench/bench_core.py " + " ".join(args)}
    if ms:
        res["ms"], res["dt"] = float(ms.group(1)), ms.group(2)
        ratio = re.findall(rf"numba dt {re.escape(ms.group(2))}: (\d+)x\s+\(scipy (\w+) rtol ([0-9.e+-]+)", out)
        if ratio:
            res["ratio"], res["against"] = int(ratio[0][0]), f"solve_ivp {ratio[0][1]} rtol {ratio[0][2]}"
    return res


# ---- the suite --------------------------------------------------------------------------------
def _best(xs):
    return min(xs) if xs else float("nan")


def _median(xs):
    xs = sorted(xs)
    n = len(xs)
    return float("nan") if not n else xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="sizes 500 and 10,000, one repeat, a short core bench")
    ap.add_argument("--repeat", type=int, default=None, help="repeats of each campaign below 100,000 runs (3)")
    ap.add_argument("--repeat-large", type=int, default=1, help="repeats of campaigns of 100,000 runs or more")
    ap.add_argument("--sizes", default=None, help="run counts, comma separated (500,10000,100000)")
    ap.add_argument("--dask-runs", type=int, default=10000, help="run count of the Dask comparison (0: none)")
    ap.add_argument("--no-core", action="store_true", help="skip bench/bench_core.py")
    a = ap.parse_args(argv)
    sizes = [int(x) for x in (a.sizes or ("500,10000" if a.quick else "500,10000,100000")).split(",")]
    repeat = a.repeat or (1 if a.quick else 3)
    m = machine()
    load0 = os.getloadavg()
    print(f"machine   {m['cpu']}, {m['cores']} logical cores, {m['ram']} RAM, {m['os']}")
    print(f"software  Python {m['python']}, {m['libs']}")
    print(f"date      {m['date']}, load average {load0[0]:.2f} / {load0[1]:.2f} / {load0[2]:.2f} (1/5/15 min)"
          " at start", flush=True)

    core = {} if a.no_core else core_figures(a.quick)
    res = {}  # (n, jobs, backend) -> [measurements]

    def log(key, r):
        t = r["timing"]
        print(f"  {key[2]:5s} {key[0]:>7d} runs --jobs {key[1]}: wall {r['wall']:6.2f} s, fan-out {t['fanout_s']:6.2f} s,"
              f" kernel {t['kernel_s']:6.2f} s, tree peak {r['peak'] / 2**20:5.0f} MiB ({r['procs']} processes);"
              f" other processes used {100 * r['others']:3.0f} % of the machine",
              file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory(prefix="bench-suite-") as tmp:
        campaign(200, 1, tmp)  # fills numba's cache if needed (not measured)
        plan = []
        for r in range(max(repeat, a.repeat_large)):
            for n in sizes:
                if r >= (a.repeat_large if n >= 100000 else repeat):
                    continue
                plan += [(n, 1, "local"), (n, 2, "local")]
                if n == a.dask_runs:
                    plan.append((n, 2, "dask"))
        if a.dask_runs and a.dask_runs not in sizes:
            for _ in range(repeat):
                plan += [(a.dask_runs, 2, "local"), (a.dask_runs, 2, "dask")]
        for key in plan:
            r = campaign(key[0], key[1], tmp, backend=key[2])
            res.setdefault(key, []).append(r)
            log(key, r)
    load1 = os.getloadavg()

    rows = []

    def row(what, value, target="", verdict=""):
        rows.append((what, value, target, verdict))

    ok = lambda c: "met" if c else "NOT MET"  # noqa: E731
    if core.get("ms"):
        row(f"kernel, ms per run (dt {core['dt']} s, one thread)", f"{core['ms']:.4f}", "<= 0.5", ok(core["ms"] <= 0.5))
        if "ratio" in core:
            row("kernel vs numpy + solve_ivp at equal or better accuracy", f"{core['ratio']}x ({core['against']})",
                ">= 500x", ok(core["ratio"] >= 500))
    elif core:
        row("flight core (bench/bench_core.py)", core.get("error", "could not read its output"))
    for n in sizes:
        r1, r2 = res.get((n, 1, "local"), []), res.get((n, 2, "local"), [])
        if not r1 or not r2:
            continue
        w1, w2 = _best([r["wall"] for r in r1]), _best([r["wall"] for r in r2])
        f1, f2 = _best([r["timing"]["fanout_s"] for r in r1]), _best([r["timing"]["fanout_s"] for r in r2])
        k1, k2 = _best([r["timing"]["kernel_s"] for r in r1]), _best([r["timing"]["kernel_s"] for r in r2])
        over = _best([(r["timing"]["fanout_s"] - r["timing"]["kernel_s"] + r["timing"]["sample_s"]) for r in r1])
        peak = max(max(r["peak"] for r in r1), max(r["peak"] for r in r2))
        largest = max(max(r["largest"] for r in r1), max(r["largest"] for r in r2))
        tgt = "<= 60 s" if n >= 100000 else ""
        mw = "" if len(r1) < 2 else (f" (median {_median([r['wall'] for r in r1]):.2f} / "
                                     f"{_median([r['wall'] for r in r2]):.2f})")
        row(f"{n:,} runs: wall, --jobs 1 / --jobs 2", f"{w1:.2f} s / {w2:.2f} s{mw}", tgt,
            ok(w2 <= 60) if n >= 100000 else "")
        row(f"{n:,} runs: kernel per run (jobs 1) / engine overhead per run (jobs 1)",
            f"{1e3 * k1 / n:.4f} ms / {1e3 * over / n:.4f} ms ({100 * over / k1:.1f} % of the kernel)")
        row(f"{n:,} runs: peak memory, process tree (largest process)",
            f"{peak / 2**20:.0f} MiB ({largest / 2**20:.0f} MiB)", "<= 1 GiB" if n >= 100000 else "",
            ok(peak <= 2**30) if n >= 100000 else "")
        row(f"{n:,} runs: parallel efficiency at 2 jobs, fan-out (whole command)",
            f"{100 * f1 / (2 * f2):.1f} % ({100 * w1 / (2 * w2):.1f} %); kernel alone in 2 processes "
            f"{100 * k1 / k2:.0f} % as fast", ">= 90 %", ok(f1 / (2 * f2) >= 0.9))
    dl, dd = res.get((a.dask_runs, 2, "local"), []), res.get((a.dask_runs, 2, "dask"), [])
    if dl and dd:
        fl, fd = _best([r["timing"]["fanout_s"] for r in dl]), _best([r["timing"]["fanout_s"] for r in dd])
        wl, wd = _best([r["wall"] for r in dl]), _best([r["wall"] for r in dd])
        cs = _best([r["timing"].get("cluster_s", 0.0) for r in dd])
        peak = max(r["peak"] for r in dd)
        # each repeat flies local then Dask back to back: the median of the paired ratios is the verdict
        # (a burst of load from elsewhere hits a pair, not one backend)
        paired = _median([y["timing"]["fanout_s"] / x["timing"]["fanout_s"] for x, y in zip(dl, dd)])
        paired_w = _median([y["wall"] / x["wall"] for x, y in zip(dl, dd)])
        mfl, mfd = _median([r["timing"]["fanout_s"] for r in dl]), _median([r["timing"]["fanout_s"] for r in dd])
        row(f"Dask LocalCluster (2 workers) vs local --jobs 2, {a.dask_runs:,} runs: fan-out",
            f"best {fd:.2f} vs {fl:.2f} s, median {mfd:.2f} vs {mfl:.2f} s; paired median {100 * (paired - 1):+.1f} %",
            "<= +10 %", ok(paired <= 1.1))
        row(f"  whole command (cluster start {cs:.2f} s after sampling)",
            f"best {wd:.2f} vs {wl:.2f} s; paired median {100 * (paired_w - 1):+.1f} %; "
            f"tree peak {peak / 2**20:.0f} MiB")

    others = sorted(r["others"] for rs in res.values() for r in rs)
    print(f"load average {load1[0]:.2f} / {load1[1]:.2f} / {load1[2]:.2f} at the end; best of {repeat} "
          f"(100,000 runs: {a.repeat_large}); campaign {THESIS.relative_to(ROOT)}")
    if others:
        print(f"other processes on the machine during the campaigns: median {100 * others[len(others) // 2]:.0f} %, "
              f"at most {100 * others[-1]:.0f} % of its {os.cpu_count()} cores (busy CPU time from /proc/stat "
              "minus the commands' own)")
    if core.get("cmd"):
        print(f"flight core from: {core['cmd']}")
    print()
    w = [max(len(r[i]) for r in rows + [("measured", "value", "target", "")]) for i in range(4)]
    print(f"| {'measured':{w[0]}} | {'value':{w[1]}} | {'target':{w[2]}} | {'':{w[3]}} |")
    print(f"|{'-' * (w[0] + 2)}|{'-' * (w[1] + 2)}|{'-' * (w[2] + 2)}|{'-' * (w[3] + 2)}|")
    for r in rows:
        print(f"| {r[0]:{w[0]}} | {r[1]:{w[1]}} | {r[2]:{w[2]}} | {r[3]:{w[3]}} |")


if __name__ == "__main__":
    main()
