"""Insertion dispersion: pairs of outputs, their sample 3-sigma ellipse and the requirement limits.

For two outputs ``(x, y)`` of the successful runs (the insertions; failed runs are not), the
sample mean ``m`` and covariance ``C`` (``numpy.cov``, n - 1) define the **sample k-sigma
ellipse** ``(p - m)^T C^-1 (p - m) = k^2`` (:func:`ellipse`, k = :data:`SIGMA` = 3).  For a
bivariate Gaussian it holds ``1 - exp(-k^2 / 2)`` of the runs (98.89 % at k = 3: the 3-sigma
ellipse is not a 99.73 % region, which is k = 3.44); the figure counts the runs outside it, which
says how far from Gaussian the sample is.  It is a description of the sample, not a tolerance
bound (those are the report's Wilks bounds).

:func:`pairs` chooses the pairs a reviewer reads: perigee against apogee altitude, then

* the **orbital-element errors** a requirement names (a target given by its elements, vehicle
  description 2: ``sma_error``, ``ecc_error``, ``inc_error``, ``node_error``, ``argp_error``), in
  that order, two by two (``sma_error`` / ``ecc_error``, ``inc_error`` / ``argp_error`` on the
  Delta III campaign); one left over is drawn against its partner (:data:`ELEMENT_PARTNER`);
* the **klm pairs** with at least one output a requirement names -- ``eps_vk`` / ``eps_vl`` (the
  in-plane velocity errors), ``eps_vl`` / ``eps_vm`` (radial against out-of-plane velocity),
  ``eps_rl`` / ``eps_rm`` (radial against out-of-plane position);
* ``eps_vl`` / ``eps_vm`` when no requirement names an element or a klm output.

Only outputs with a finite value in some successful run take part (``argp_error`` is NaN when the
target leaves the argument free, the klm errors of a launcher flown to elements are its own).
:func:`limits` gives the requirement limits on an output.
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
#: the klm pair drawn when no requirement names a klm or an element output
DEFAULT_PAIR = ("eps_vl", "eps_vm")
#: the orbital-element errors, in the order they are paired
ELEMENT_ERRORS = ("sma_error", "ecc_error", "inc_error", "node_error", "argp_error")
#: the partner of an element error left without one: the same orbit's shape, or its plane
ELEMENT_PARTNER = {"sma_error": "ecc_error", "ecc_error": "sma_error", "inc_error": "node_error",
                   "node_error": "inc_error", "argp_error": "ecc_error"}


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
    # singular or not is judged on the correlation matrix: the two outputs may be in units 10^10 apart
    # (a semi-major axis in m, an eccentricity), which the covariance's eigenvalues would call singular
    sd = np.sqrt(np.diag(cov))
    if not np.all(np.isfinite(sd)) or not np.all(sd > 0):
        return None
    corr = cov / np.outer(sd, sd)
    if not 1.0 - abs(corr[0, 1]) > 1e-10:
        return None
    chol = np.linalg.cholesky(corr)
    a = np.linspace(0.0, 2.0 * math.pi, points)
    outline = mean[:, None] + k * sd[:, None] * (chol @ np.vstack([np.cos(a), np.sin(a)]))
    z = np.vstack([(x - mean[0]) / sd[0], (y - mean[1]) / sd[1]])
    md2 = np.einsum("ij,ij->j", z, np.linalg.solve(corr, z))
    w, v = np.linalg.eigh(cov)
    return {"mean": mean, "cov": cov, "n": int(len(x)), "x": outline[0], "y": outline[1],
            "outside": int(np.count_nonzero(md2 > k * k)), "semi_axes": k * np.sqrt(np.maximum(w, 0.0)),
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
        The outputs present in the dataset (pass only those with a finite value in some
        successful run: :func:`drawable`).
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
    el = [c for c in ELEMENT_ERRORS if c in named and c in have]
    elements = [(el[i], el[i + 1]) for i in range(0, len(el) - 1, 2)]
    if len(el) % 2:
        last = el[-1]
        partner = ELEMENT_PARTNER[last]
        if partner in have:
            elements.append(tuple(sorted((last, partner), key=ELEMENT_ERRORS.index)))
    klm = [p for p in KLM_PAIRS if set(p) <= have and (named & set(p))]
    if not klm and not elements and set(DEFAULT_PAIR) <= have:
        klm = [DEFAULT_PAIR]
    return out + elements + klm


def drawable(ok, outputs):
    """The ``outputs`` with a finite value in at least one row of ``ok`` (the successful runs' table)."""
    return [c for c in outputs if c in ok.columns and bool(np.isfinite(ok[c].to_numpy(float)).any())]
