"""The one place where numba compilation flags are set.

Every kernel in :mod:`core` is decorated with :func:`jit` from this module so
that caching and floating-point semantics are uniform.  ``fastmath`` is enabled
only for the flags that do not change the meaning of NaN or infinity
(``nnan``/``ninf`` are *not* set, so non-finite states are still detected) and
that do not reassociate sums (``reassoc`` is not set, so results do not depend
on vectorisation choices).  ``error_model="numpy"``: a division by zero gives
inf/nan (caught by the run loop's finiteness check and recorded as a status)
instead of raising out of the kernel -- and saves a branch per division.
"""
import numba

FASTMATH = {"nsz", "arcp", "contract"}


def jit(func=None, **kwargs):
    """``numba.njit`` with the project's flags (nopython, cache, limited fastmath)."""
    opts = dict(cache=True, fastmath=FASTMATH, nogil=True, error_model="numpy")
    opts.update(kwargs)
    if func is None:
        return lambda f: numba.njit(**opts)(f)
    return numba.njit(**opts)(func)
