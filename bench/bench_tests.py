"""The README's test command side by side: this branch against a reference commit, from fresh clones.

    python bench/bench_tests.py [--reference COMMIT] [--candidate COMMIT] [--rounds N] [--work DIR]

For each commit: ``git clone --no-local`` of this repository into a new directory, ``git checkout
COMMIT``, then the README's test command, ``python3 -m venv .venv && .venv/bin/pip install -e '.[test]'
&& .venv/bin/python -m pytest -q``, of which the last step is timed (the install is not): a fresh clone
holds no numba cache (``NUMBA_CACHE_DIR`` is removed from the environment, so the cache is the clone's
own ``__pycache__``), so the time includes compiling the kernels, and no ``.pytest_cache``.  The two
commits' test runs go one after the other (with ``--rounds N``: N rounds, the order alternating), and it
prints each run's wall time, the CPU time of its process tree (user + system; over the wall time: the
cores it used on average), the machine's load average over the run (sampled every 2 s from
``/proc/loadavg``: the runnable processes, the run's own among them; the load less the run's own cores
is about what the other processes asked for), then the ratio of the wall times.

The reference's tests run exactly as its pyproject.toml says.  Both runs start with SIGINT's default
disposition (as a terminal's foreground job), whatever this script was started with: tests that send
Ctrl-C to a campaign need it.

Defaults: the reference is ``90bf813`` (main as this branch last merged it: the same tests, run one
process, compiling as each test needs), the candidate this checkout's ``HEAD``.  (Before that merge the
reference was ``fb4e72d``: main at a416508 with the import fix its tests need to be collected at all.)
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INSTALL = "python3 -m venv .venv && .venv/bin/pip install -q -e '.[test]'"
TEST = [".venv/bin/python", "-m", "pytest", "-q"]
REFERENCE = "90bf813"


def sh(cmd, cwd=None, **kw):
    return subprocess.run(cmd, cwd=cwd, check=True, text=True, **kw)


def rev(commit):
    return sh(["git", "rev-parse", "--short", commit], cwd=ROOT, capture_output=True).stdout.strip()


def prepare(commit, work):
    """A fresh clone at ``commit`` with its venv installed (not timed); its directory."""
    d = work / f"clone-{rev(commit)}"
    if d.exists():
        shutil.rmtree(d)
    sh(["git", "clone", "-q", "--no-local", str(ROOT), str(d)])
    sh(["git", "checkout", "-q", commit], cwd=d)
    t0 = time.perf_counter()
    with open(work / f"install-{rev(commit)}.log", "w") as log:
        sh(["bash", "-c", INSTALL], cwd=d, env=clean_env(), stdout=log, stderr=subprocess.STDOUT)
    print(f"  {rev(commit)}: cloned and installed in {time.perf_counter() - t0:.0f} s (not timed)", flush=True)
    return d


def clean_env():
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_") and not k.startswith("PYTEST_")}
    env.pop("VIRTUAL_ENV", None)
    return env


class LoadSampler:
    """The 1-minute load average, every 2 s, while a run goes on."""

    def __init__(self):
        self.samples, self._stop = [], threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            self.samples.append(float(Path("/proc/loadavg").read_text().split()[0]))
            self._stop.wait(2.0)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()


def default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_tests(d, log):
    """The timed step: the tests in the clone (no cache of any kind); wall s, CPU s, load, summary line."""
    for p in d.rglob("__pycache__"):  # a fresh clone has none: make sure
        shutil.rmtree(p, ignore_errors=True)
    shutil.rmtree(d / ".pytest_cache", ignore_errors=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(log, "w") as out, LoadSampler() as load:
        t0 = time.perf_counter()
        p = subprocess.run(TEST, cwd=d, env=clean_env(), stdout=out, stderr=subprocess.STDOUT,
                           preexec_fn=default_sigint)
        wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    text = Path(log).read_text()
    summary = [ln for ln in text.splitlines() if re.search(r"\d+ (passed|failed|error)", ln)]
    return {"wall": wall, "cpu": cpu, "load": sum(load.samples) / max(1, len(load.samples)),
            "summary": summary[-1].strip("= ") if summary else f"exit status {p.returncode}", "rc": p.returncode}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reference", default=REFERENCE, help=f"the commit measured against (default {REFERENCE})")
    ap.add_argument("--candidate", default="HEAD", help="the commit measured (default HEAD)")
    ap.add_argument("--rounds", type=int, default=1, help="rounds of both runs, the order alternating")
    ap.add_argument("--work", help="directory for the clones (default: a new temporary one, removed after)")
    a = ap.parse_args(argv)
    work = Path(a.work) if a.work else Path(tempfile.mkdtemp(prefix="bench-tests-"))
    work.mkdir(parents=True, exist_ok=True)
    cores = os.cpu_count()
    print(f"README test command, side by side: {rev(a.reference)} (reference) and {rev(a.candidate)} "
          f"(candidate), {cores} CPUs, work dir {work}", flush=True)
    try:
        clones = {"reference": prepare(a.reference, work), "candidate": prepare(a.candidate, work)}
        results = {"reference": [], "candidate": []}
        for r in range(a.rounds):
            order = ("reference", "candidate") if r % 2 == 0 else ("candidate", "reference")
            for name in order:
                print(f"  round {r + 1}: {name} ({rev(getattr(a, name))}) ...", flush=True)
                res = run_tests(clones[name], work / f"{name}-{r + 1}.log")
                results[name].append(res)
                own = res["cpu"] / res["wall"]
                print(f"    {res['wall']:7.1f} s wall, {res['cpu']:7.1f} s CPU ({own:.2f} cores on average), "
                      f"load average {res['load']:.2f} (about {max(0.0, res['load'] - own):.1f} of it other "
                      f"processes): {res['summary']}", flush=True)
        print()
        print(f"{'':10s} {'commit':8s} {'wall s':>8s} {'CPU s':>8s} {'load':>5s}  result")
        for name in ("reference", "candidate"):
            for res in results[name]:
                print(f"{name:10s} {rev(getattr(a, name)):8s} {res['wall']:8.1f} {res['cpu']:8.1f} "
                      f"{res['load']:5.2f}  {res['summary']}")
        ratios = [c["wall"] / r["wall"] for r, c in zip(results["reference"], results["candidate"])]
        print("candidate / reference wall time: " + ", ".join(f"{x:.2f}" for x in ratios))
        return 0 if all(res["rc"] == 0 for v in results.values() for res in v) else 1
    finally:
        if not a.work:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
