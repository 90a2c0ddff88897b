"""The one place where numba compilation flags are set.

Every kernel in :mod:`core` is decorated with :func:`jit` from this module so
that caching and floating-point semantics are uniform.

Arithmetic is strict IEEE: no ``fastmath`` flag at all.  Same inputs must give the
same bits in every process, and numba does not run one copy of a function: a
callee's code is linked into each caller's module *and* kept in its own library,
and which copy runs depends on what the process compiled or loaded from the cache
first.  With value-changing flags (``contract``: fused multiply-add; ``arcp``:
``a / b`` as ``a * (1 / b)``; ``nsz``: the sign of a zero, which ``atan2`` reads)
LLVM optimises each copy in its own context, and a PEG flight differed by 3 ulp
between a process that had just compiled the kernels and one that loaded them
(an optimum solved in one and resumed in the other differed in its last bits).
``tests/test_cache_identity.py`` flies every law both ways (what strict arithmetic
costs: ``docs/performance.md``).  ``nnan``/``ninf`` are not set: non-finite states are
detected.  ``error_model="numpy"``: a division by zero gives inf/nan
(caught by the run loop's finiteness check and recorded as a status) instead of
raising out of the kernel -- and saves a branch per division.
"""
import hashlib
import os
from pathlib import Path

import numba

FASTMATH = set()  # no fast-math flag: see the module docstring


def jit(func=None, **kwargs):
    """``numba.njit`` with the project's flags (nopython, cache, strict IEEE arithmetic)."""
    opts = dict(cache=True, fastmath=FASTMATH, nogil=True, error_model="numpy")
    opts.update(kwargs)
    if func is None:
        return lambda f: numba.njit(**opts)(f)
    return numba.njit(**opts)(func)


#: numba's (private) option that compiles a function without its reference counting (NRT)
NO_NRT = {"_nrt": False}


def jit_noalloc(func=None, **kwargs):
    """:func:`jit` without numba's reference counting, for a kernel that allocates nothing and is
    called often with array arguments: the run loop (:func:`core.flight.loop._loop`) and its
    helpers, the RK4 steps (truth, INS, commanded thrust) and their dispatcher, the guidance solvers
    and their integrals, the cut-off's functions of the state.

    A function with reference counting pays an atomic increment and decrement per array argument
    and call when called out of line, and per array argument bound to a new variable when inlined
    (numba cannot prune them across the function's branches); without it, neither (what they cost:
    ``docs/performance.md``).  Such a function must not create arrays or lists, nor assign to a
    slice (numba refuses to compile one that does: ``NRT required but not enabled``); views are
    allowed.  Reference counting changes no arithmetic: the same bits.
    """
    return jit(func, **NO_NRT, **kwargs)


def _drop_stale_cache():
    """Delete numba's cache of ``core`` when any ``core`` source file changed.

    numba keys a cached function on its own file only: a kernel that calls a
    jitted function of another module keeps its stale machine code after that
    module is edited (numba issues 1833, 8396).  A hash of every source file of
    the package and its subpackages, stamped in ``core/__pycache__``, catches
    that; every ``__pycache__`` of the package is then cleared of numba's files.
    Only the default cache location (``__pycache__`` beside the sources) is
    managed; a missing or read-only directory is left alone.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = Path(__file__).resolve().parent
    cache = here / "__pycache__"
    try:
        digest = hashlib.sha256()
        for f in sorted(here.rglob("*.py")):
            digest.update(f.relative_to(here).as_posix().encode())
            digest.update(f.read_bytes())
        h = digest.hexdigest()
        stamp = cache / "numba-sources.sha256"
        if stamp.is_file() and stamp.read_text() == h:
            return
        cache.mkdir(exist_ok=True)
        for d in [cache] + [p for p in here.rglob("__pycache__") if p != cache]:
            for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
                f.unlink(missing_ok=True)
        tmp = cache / f".numba-sources.{os.getpid()}"
        tmp.write_text(h)
        os.replace(tmp, stamp)
    except OSError:
        pass


_drop_stale_cache()
