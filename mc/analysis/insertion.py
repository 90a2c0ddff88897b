"""Insertion dispersion: pairs of outputs, their sample 3-sigma ellipse and the requirement limits.

For two outputs ``(x, y)`` of the successful runs (the insertions; failed runs are not), the
sample mean ``m`` and covariance ``C`` (``numpy.cov``, n - 1) define the **sample k-sigma
ellipse** ``(p - m)^T C^-1 (p - m) = k^2`` (:func:`ellipse`, k = :data:`SIGMA` = 3).  For a
bivariate Gaussian it holds ``1 - exp(-k^2 / 2)`` of the runs (98.89 % at k = 3: the 3-sigma
ellipse is not a 99.73 % region, which is k = 3.44); the figure counts the runs outside it, which
says how far from Gaussian the sample is.  It is a description of the sample, not a tolerance
bound (those are the report's Wilks bounds).

:func:`pairs` chooses the pairs a reviewer reads: perigee against apogee altitude, then the klm
pairs with at least one output a requirement names -- ``eps_vk`` / ``eps_vl`` (the in-plane
velocity errors), ``eps_vl`` / ``eps_vm`` (radial against out-of-plane velocity), ``eps_rl`` /
``eps_rm`` (radial against out-of-plane position) -- or ``eps_vl`` / ``eps_vm`` when no
requirement names one.  :func:`limits` gives the requirement limits on an output.
"""
from __future__ import annotations

import math

import numpy as np

#: the ellipse's Mahalanobis radius
SIGMA = 3.0
#: the orbit pair, always drawn when both outputs are present
ORBIT_PAIR = ("perigee_alt", "apogee_alt")
#: the klm pairs, in the order drawn
KLM_PAIRS = (("eps_vk", "eps_vl"), ("eps_vl", "eps_vm"), ("eps_rl", "eps_rm"))
#: the klm pair drawn when no requirement names a klm output
DEFAULT_PAIR = ("eps_vl", "eps_vm")


def gaussian_share(k=SIGMA):
    """Share of a bivariate Gaussian inside its k-sigma ellipse, ``1 - exp(-k^2 / 2)``."""
    return 1.0 - math.exp(-0.5 * k * k)


def ellipse(x, y, k=SIGMA, points=241):
    """The sample k-sigma ellipse of the points ``(x, y)``.

    Parameters
    ----------
    x, y : array_like
        The points, any one unit each (the ellipse is in the same units); non-finite pairs are
        left out.
    k : float
        Mahalanobis radius (3: the 3-sigma ellipse).
    points : int
        Points on the returned outline.

    Returns
    -------
    dict or None
        ``mean`` (2,), ``cov`` (2, 2), ``n`` (points used), ``x``, ``y`` (the outline, ``points``
        values each), ``outside`` (points with a Mahalanobis distance above ``k``),
        ``semi_axes`` (2,) and ``angle`` (rad, of the first semi-axis from the x axis); ``None``
        with fewer than 3 points or a singular covariance (a constant or perfectly correlated
        pair: no ellipse).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    m = np.isfinite(x) & np.isfinite(y)
    x, y = x[m], y[m]
    if len(x) < 3:
        return None
    mean = np.array([x.mean(), y.mean()])
    cov = np.cov(np.vstack([x, y]))
    w, v = np.linalg.eigh(cov)
    if not np.all(np.isfinite(w)) or w[0] <= max(1e-12 * w[1], 0.0):
        return None
    a = np.linspace(0.0, 2.0 * math.pi, points)
    outline = mean[:, None] + k * (v * np.sqrt(w)) @ np.vstack([np.cos(a), np.sin(a)])
    d = np.vstack([x - mean[0], y - mean[1]])
    md2 = np.einsum("ij,ij->j", d, np.linalg.solve(cov, d))
    return {"mean": mean, "cov": cov, "n": int(len(x)), "x": outline[0], "y": outline[1],
            "outside": int(np.count_nonzero(md2 > k * k)), "semi_axes": k * np.sqrt(w),
            "angle": float(math.atan2(v[1, 0], v[0, 0]))}


def limits(requirements, output):
    """The requirement limits on ``output``, in its SI unit.

    Parameters
    ----------
    requirements : list of dict
        The manifest's requirements (``output``, ``min``, ``max``, ``abs``, ``name``).
    output : str

    Returns
    -------
    list of dict
        ``{"name", "values", "kind"}`` for each limit: ``values`` the lines to draw (``[-max,
        max]`` for ``|x| <= max``), ``kind`` ``"max"`` or ``"min"``, ``abs`` whether it bounds
        ``|x|``.
    """
    out = []
    for q in requirements or []:
        if q.get("output") != output:
            continue
        for key in ("min", "max"):
            lim = q.get(key)
            if lim is None:
                continue
            lim = float(lim)
            vals = [-lim, lim] if q.get("abs") and lim > 0 else [lim]
            out.append({"name": q.get("name") or output, "values": vals, "kind": key, "abs": bool(q.get("abs")),
                        "limit": lim})
    return out


def pairs(outputs, requirements):
    """The output pairs of the insertion figure (module docstring).

    Parameters
    ----------
    outputs : collection of str
        The outputs present in the dataset.
    requirements : list of dict
        The manifest's requirements.

    Returns
    -------
    list of (str, str)
        ``(x output, y output)``, in the order drawn.
    """
    have = set(outputs)
    named = {q.get("output") for q in requirements or []}
    out = [ORBIT_PAIR] if set(ORBIT_PAIR) <= have else []
    klm = [p for p in KLM_PAIRS if set(p) <= have and (named & set(p))]
    if not klm and set(DEFAULT_PAIR) <= have:
        klm = [DEFAULT_PAIR]
    return out + klm
