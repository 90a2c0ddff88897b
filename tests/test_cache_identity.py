"""Same inputs, same bits, whether the kernels were just compiled or loaded from numba's cache.

numba links a callee's code into each caller's module and also keeps the callee's own library;
which of the two copies runs depends on what the process compiled or loaded first.  With
value-changing fast-math flags (``contract``: fused multiply-add, ``arcp``: reciprocals) LLVM
optimises the two copies differently, and a PEG flight differed by 3 ulp between a process that
compiled the kernels and one that loaded them from the cache (an optimum solved in one process and
resumed in another differed in its last bits).  ``core/_jit.py`` therefore compiles with strict
IEEE arithmetic.  This test flies every law, with perfect navigation and with the INS, and Delta III
(vehicle description 2) with PEG and with its open-loop steering (``tests/fixtures/kernel_flights.py``), in a process that compiled every kernel into an empty cache
and in one that loads them, after first calling a few sub-kernels on their own (so their stand-alone
libraries are loaded before the flight's), and compares every output bit for bit.

The kernels are compiled once per session (``tests/fixtures/session.py``): the session's warm-up flies
the same cases on numba's default cache before the tests that need the kernels run.  The compile
compared against the load is

* a cold cache (a fresh clone, CI): the warm-up itself, which compiled every kernel into the default
  cache; the load is a process on that cache;
* a warm cache: the fresh compile an earlier session made of exactly these sources, with this numba,
  llvmlite, numpy, Python and CPU (kept in pytest's cache under their fingerprint); the loads are the
  warm-up's flight and a process on the default cache, sub-kernels first;
* a warm cache without such a record (sources changed since, ``-p no:cacheprovider``, a cache filled
  outside the tests): a compile into an empty cache of its own, here, then a load from it (and the
  default cache's load is checked against that compile too: numba does not see that a callee in
  another file changed, so a stale default cache flies other bits and fails here).
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fixtures import kernel_flights
from fixtures.session import flight_state, lock_path, store_fresh_compile

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _fly(tmp_path, mode, cache=None):
    """Fly the cases in a new process (``cache``: numba's cache directory; None: the default one)."""
    env = dict(os.environ)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    out = tmp_path / f"{mode}-{'own' if cache else 'default'}.json"
    r = subprocess.run([sys.executable, kernel_flights.__file__, str(ROOT), mode, str(out), lock_path() or ""],
                       env=env, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(out.read_text())


def _loads_the_flight(rec):
    """The process loaded the batch kernel from the cache (and did not compile it)."""
    assert rec["batch"]["hits"] >= 1 and rec["batch"]["misses"] == 0, rec["batch"]


def _same_bits(fresh, loaded, what):
    assert len(fresh) == len(loaded) > 0
    laws = {line.split()[0] for line in fresh}
    assert laws == {"e-guidance", "igm-flight", "igm-thesis", "peg", "delta-iii/peg", "delta-iii/open-loop"}
    differ = [a.split()[:3] for a, b in zip(fresh, loaded) if a != b]
    assert not differ, f"{len(differ)} outputs differ between {what}: {differ[:8]}"


def test_fresh_compile_and_cache_load_fly_the_same_bits(tmp_path, kernel_warm_up, request):
    w = kernel_warm_up
    stored = w.get("stored") or {}
    if w["state"] == "compiled":
        # this session compiled every kernel into the default cache: load them from it
        loaded = _fly(tmp_path, "sub-kernels-first")
        _loads_the_flight(loaded)
        _same_bits(w["lines"], loaded["lines"], "the session's fresh compile and a cache load")
    elif w["state"] == "loaded" and stored.get("fingerprint") == w["fingerprint"]:
        # the default cache was warm: an earlier session's fresh compile of these very sources
        loaded = _fly(tmp_path, "sub-kernels-first")
        _loads_the_flight(loaded)
        _same_bits(stored["lines"], w["lines"], "a fresh compile of these sources and the session's cache load")
        _same_bits(stored["lines"], loaded["lines"], "a fresh compile of these sources and a cache load "
                                                     "(sub-kernels first)")
    else:
        # no record of a fresh compile of these sources: compile into an empty cache here
        cache = tmp_path / "numba-cache"
        fresh = _fly(tmp_path, "flight-only", cache)  # compiles every kernel into the empty cache
        assert flight_state(fresh) == "compiled" and fresh["core"]["hits"] == 0, fresh["core"]  # every kernel
        assert any(cache.rglob("*.nbc")), "nothing was cached"
        loaded = _fly(tmp_path, "sub-kernels-first", cache)  # loads them, sub-kernels before the flight's
        _loads_the_flight(loaded)
        _same_bits(fresh["lines"], loaded["lines"], "a fresh compile and the cache load")
        if w["state"] in ("loaded", "mixed"):
            _same_bits(fresh["lines"], w["lines"], "a fresh compile and numba's default cache (stale? numba does "
                                                   "not see a callee change in another file: delete the "
                                                   "__pycache__ directories under core/)")
        if w["state"] != "absent" and getattr(request.config, "cache", None) is not None:
            store_fresh_compile(request.config, fresh["lines"])
