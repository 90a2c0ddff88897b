"""Drag from a drag-coefficient table over Mach (thesis eqs 2.31, 2.32, 2.34).

``D = 1/2 rho |v_air|^2 S Cd(M)`` opposite to the air-relative velocity.  The
thesis prints no Cd values; the default table (``campaigns/*.toml``) is an
assumption documented in docs/model.md (Drag table).  The table is vehicle data, not code.
"""
from .._jit import jit


@jit
def cd_lookup(mach, mach_tab, cd_tab, n):
    """Linear interpolation of a Cd table, clamped at both ends.

    Parameters
    ----------
    mach : float
        Mach number, -.
    mach_tab : ndarray
        Increasing Mach breakpoints (first ``n`` used), -.
    cd_tab : ndarray
        Drag coefficients at the breakpoints, -.
    n : int
        Number of breakpoints in use (>= 1).

    Returns
    -------
    float
        Drag coefficient, -.

    Notes
    -----
    A bracket search written out by hand rather than ``np.interp``, whose cost
    inside the right-hand side is in docs/performance.md.  Exactly the linear
    interpolation: ``cd_tab[lo] + (mach - mach_tab[lo]) * slope``.
    """
    if n == 1 or mach <= mach_tab[0]:
        return cd_tab[0]
    if mach >= mach_tab[n - 1]:
        return cd_tab[n - 1]
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if mach_tab[mid] <= mach:
            lo = mid
        else:
            hi = mid
    # the slope depends on the bracket only, so its division is off the chain through ``mach``
    return cd_tab[lo] + (mach - mach_tab[lo]) * ((cd_tab[hi] - cd_tab[lo]) / (mach_tab[hi] - mach_tab[lo]))
