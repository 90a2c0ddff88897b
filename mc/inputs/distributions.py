"""Distributions of dispersed parameters: validated specs -> frozen scipy.stats laws.

A distribution is a TOML inline table, in the units of the parameter it
disperses.  It has exactly one of two keys naming its law:

``dist = "..."`` -- a shorthand engineers write:

=====================  ==========================================================
``normal``             ``mean`` (default: the nominal), ``sigma`` > 0
``uniform``            ``low`` < ``high``, or ``nominal`` (default: the nominal)
                       and ``half_width`` > 0 (``nominal +/- half_width``)
``truncated_normal``   ``mean`` (default: the nominal), ``sigma`` > 0 and at
                       least one of ``low`` / ``high`` (the bounds, in the
                       parameter's units, not in sigmas)
``triangular``         ``low`` <= ``mode`` (default: the nominal) <= ``high``,
                       ``low`` < ``high``
``lognormal``          ``median`` > 0 and ``sigma_log`` > 0 (the sigma of
                       ln x), or ``mean`` > 0 and ``sigma`` > 0 of x itself
                       (moment-matched)
=====================  ==========================================================

``scipy = "NAME"`` -- any continuous distribution of :mod:`scipy.stats` by name,
with its own parameter names (shape parameters, ``loc``, ``scale``), e.g.
``{ scipy = "gamma", a = 4.0, loc = 390.0, scale = 2.5 }``.

Every value is mapped from the unit interval through the law's ``ppf``, so any
sampling method (random, LHS, Sobol) works with any distribution.

``normal`` and ``uniform`` (the thesis's laws) are :class:`LocScaleLaw` objects:
their ``ppf`` is the exact arithmetic of scipy's (``ndtri(q) * scale + loc``,
``q * scale + loc``; bit-identical, tested) without scipy.stats' per-call
argument handling and without importing scipy.stats at all; every
other attribute (``mean``, ``var``, ``rvs``...) is the frozen scipy.stats law's.
"""
from __future__ import annotations

import math

from ..errors import InputError

_NUM = (int, float)

#: shorthand -> (allowed keys, short description)
SHORTHANDS = {
    "normal": ("mean", "sigma"),
    "uniform": ("low", "high", "nominal", "half_width"),
    "truncated_normal": ("mean", "sigma", "low", "high"),
    "triangular": ("low", "mode", "high"),
    "lognormal": ("median", "sigma_log", "mean", "sigma"),
}


class LocScaleLaw:
    """A normal or uniform law with a lean ``ppf`` (bit-identical to scipy.stats'); see the module docstring."""

    def __init__(self, kind, loc, scale):
        self.kind, self.loc, self.scale = kind, float(loc), float(scale)
        self._frozen = None
        if kind == "normal":
            import scipy.special  # noqa: F401  (a fixed cost of loading the campaign, not of sampling)

    def ppf(self, q):
        import numpy as np

        q = np.asarray(q, dtype=np.float64)
        if self.kind == "normal":
            from scipy.special import ndtri

            z = ndtri(q)
        else:
            z = q.copy()
        out = z * self.scale + self.loc
        # scipy's conventions outside (0, 1): the support's ends at 0 and 1, NaN elsewhere
        bad = ~((q > 0) & (q < 1))
        if np.any(bad):
            lo, hi = (-np.inf, np.inf) if self.kind == "normal" else (self.loc, self.loc + self.scale)
            out[bad] = np.where(q[bad] == 0, lo, np.where(q[bad] == 1, hi, np.nan))
        return out

    def cdf(self, x):
        """P[X <= x] (scipy.special's ``ndtr`` for the normal: no scipy.stats import)."""
        if self.kind == "normal":
            from scipy.special import ndtr

            return ndtr((x - self.loc) / self.scale)
        return min(max((x - self.loc) / self.scale, 0.0), 1.0)

    def sf(self, x):
        """P[X > x]."""
        if self.kind == "normal":
            from scipy.special import ndtr

            return ndtr((self.loc - x) / self.scale)
        return min(max((self.loc + self.scale - x) / self.scale, 0.0), 1.0)

    @property
    def frozen(self):
        """The equivalent frozen scipy.stats law."""
        if self._frozen is None:
            from scipy import stats

            self._frozen = (stats.norm if self.kind == "normal" else stats.uniform)(loc=self.loc, scale=self.scale)
        return self._frozen

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.frozen, name)

    def __repr__(self):
        return f"LocScaleLaw({self.kind!r}, loc={self.loc!r}, scale={self.scale!r})"


def _num(file, key, spec, name, required=False, default=None):
    if name not in spec:
        if required:
            raise InputError(file, f"{key}.{name}", "missing required key")
        return default
    v = spec[name]
    if not isinstance(v, _NUM) or isinstance(v, bool) or not math.isfinite(float(v)):
        raise InputError(file, f"{key}.{name}", f"must be a finite number, got {v!r}")
    return float(v)


def _positive(file, key, name, v):
    if v is not None and not v > 0:
        raise InputError(file, f"{key}.{name}", f"must be > 0 (got {v!r})")


def make_distribution(spec, nominal, file="<campaign>", key="distribution"):
    """Validate a distribution spec (dict) and return a frozen scipy.stats law.

    Parameters
    ----------
    spec : dict
        The table as written in the campaign file.
    nominal : float or None
        The parameter's nominal value (default for ``mean`` / ``nominal`` /
        ``mode``); ``None`` when the paths of a dispersion disagree on it.
    file, key : str
        Where the spec is, for error messages.
    """
    if not isinstance(spec, dict):
        raise InputError(file, key, "must be a table, e.g. { dist = \"normal\", mean = 0.0, sigma = 1.0 }")
    has_dist, has_scipy = "dist" in spec, "scipy" in spec
    if has_dist == has_scipy:
        raise InputError(file, key, "needs exactly one of 'dist' (a shorthand: "
                                    f"{', '.join(SHORTHANDS)}) or 'scipy' (a scipy.stats name)")

    def need_nominal(name):
        if nominal is None:
            raise InputError(file, f"{key}.{name}", "missing: the nominal values of this dispersion's paths "
                                                    "differ, so it must be given")
        return nominal

    if has_scipy:
        from scipy import stats

        name = spec["scipy"]
        if not isinstance(name, str):
            raise InputError(file, f"{key}.scipy", f"must be a string, got {name!r}")
        law = getattr(stats, name, None)
        if not isinstance(law, stats.rv_continuous):
            raise InputError(file, f"{key}.scipy", f"unknown distribution {name!r} "
                                                   "(not a continuous distribution of scipy.stats)")
        kw = {}
        for k, v in spec.items():
            if k == "scipy":
                continue
            kw[k] = _num(file, key, spec, k)
        allowed = set((law.shapes or "").replace(" ", "").split(",")) - {""} | {"loc", "scale"}
        for k in kw:
            if k not in allowed:
                raise InputError(file, f"{key}.{k}", f"unknown parameter of scipy.stats.{name} "
                                                     f"(allowed: {', '.join(sorted(allowed))})")
        for k in sorted(allowed - {"loc", "scale"} - set(kw)):
            raise InputError(file, f"{key}.{k}", f"missing shape parameter of scipy.stats.{name}")
        if "scale" in kw:
            _positive(file, key, "scale", kw["scale"])
        try:
            frozen = law(**kw)
            import numpy as np
            with np.errstate(all="ignore"):
                q = frozen.ppf([1e-6, 0.5, 1 - 1e-6])
        except Exception as e:  # scipy rejects some parameter sets by raising
            raise InputError(file, key, f"invalid parameters for scipy.stats.{name}: {e}") from None
        if not np.all(np.isfinite(q)):
            raise InputError(file, key, f"invalid parameters for scipy.stats.{name} ({kw}): "
                                        "its quantiles are not finite")
        return frozen

    kind = spec["dist"]
    if kind not in SHORTHANDS:
        raise InputError(file, f"{key}.dist", f"unknown distribution {kind!r} (shorthands: "
                                              f"{', '.join(SHORTHANDS)}; or use scipy = \"NAME\")")
    allowed = SHORTHANDS[kind]
    for k in spec:
        if k != "dist" and k not in allowed:
            raise InputError(file, f"{key}.{k}", f"unknown key for dist = {kind!r} (allowed: {', '.join(allowed)})")
    g = lambda n, **kw: _num(file, key, spec, n, **kw)  # noqa: E731

    if kind == "normal":
        sigma = g("sigma", required=True)
        _positive(file, key, "sigma", sigma)
        mean = g("mean") if "mean" in spec else need_nominal("mean")
        return LocScaleLaw("normal", mean, sigma)

    if kind == "uniform":
        form_lh = "low" in spec or "high" in spec
        form_hw = "half_width" in spec or "nominal" in spec
        if form_lh and form_hw:
            raise InputError(file, key, "give either low/high or nominal/half_width, not both")
        if form_lh:
            low, high = g("low", required=True), g("high", required=True)
            if not low < high:
                raise InputError(file, f"{key}.low", f"must be < high (low = {low!r}, high = {high!r})")
        else:
            hw = g("half_width", required=True)
            _positive(file, key, "half_width", hw)
            c = g("nominal") if "nominal" in spec else need_nominal("nominal")
            low, high = c - hw, c + hw
        return LocScaleLaw("uniform", low, high - low)

    from scipy import stats

    if kind == "truncated_normal":
        sigma = g("sigma", required=True)
        _positive(file, key, "sigma", sigma)
        mean = g("mean") if "mean" in spec else need_nominal("mean")
        low, high = g("low"), g("high")
        if low is None and high is None:
            raise InputError(file, f"{key}.low", "missing: a truncated normal needs low and/or high")
        if low is not None and high is not None and not low < high:
            raise InputError(file, f"{key}.low", f"must be < high (low = {low!r}, high = {high!r})")
        a = -math.inf if low is None else (low - mean) / sigma
        b = math.inf if high is None else (high - mean) / sigma
        if a > 30 or b < -30:
            raise InputError(file, key, "the bounds leave no probability (more than 30 sigma from the mean)")
        return stats.truncnorm(a, b, loc=mean, scale=sigma)

    if kind == "triangular":
        low, high = g("low", required=True), g("high", required=True)
        mode = g("mode") if "mode" in spec else need_nominal("mode")
        if not low < high:
            raise InputError(file, f"{key}.low", f"must be < high (low = {low!r}, high = {high!r})")
        if not low <= mode <= high:
            raise InputError(file, f"{key}.mode", f"must be within [low, high] (got {mode!r})")
        return stats.triang((mode - low) / (high - low), loc=low, scale=high - low)

    # lognormal
    f_med = "median" in spec or "sigma_log" in spec
    f_mom = "mean" in spec or "sigma" in spec
    if f_med and f_mom:
        raise InputError(file, key, "give either median/sigma_log or mean/sigma, not both")
    if f_med or not f_mom:
        med, s = g("median", required=True), g("sigma_log", required=True)
        _positive(file, key, "median", med)
        _positive(file, key, "sigma_log", s)
    else:
        m, sd = g("mean", required=True), g("sigma", required=True)
        _positive(file, key, "mean", m)
        _positive(file, key, "sigma", sd)
        s = math.sqrt(math.log1p((sd / m) ** 2))
        med = m / math.sqrt(1.0 + (sd / m) ** 2)
    return stats.lognorm(s, scale=med)
