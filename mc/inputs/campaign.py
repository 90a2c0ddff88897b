"""Campaign files: strict TOML validation, the sample table, and run records.

A campaign file (``schema_version = 1``) names a nominal scenario, the number
of runs, a seed, a sampling method and its dispersions::

    schema_version = 1
    name = "my-campaign"                 # optional (default: the file name)
    description = "..."                  # optional
    scenario = "thesis-mc-nominal.toml"  # a path relative to this file, or an
                                         # inline [scenario] table (a scenario file's keys)
    runs = 500                           # > 0 (omitted when the sampling method's design fixes it)
    seed = 20240501                      # integer >= 0
    sampling = "random"                  # "random" | "lhs" | "sobol" | "sobol-indices" | "morris" | "grid"
                                         # (see mc.inputs.sampling.METHODS)
    chunk_size = 50                      # optional: runs per chunk / part file

    [overrides]                          # optional: fixed scenario values (see below)
    "guidance.law" = "igm-flight"
    "sensor.noise_m_s2" = 0.0049
    "vehicle.stage[2].propellant_kg" = 1600.0

    [[dispersion]]
    name = "isp"                         # optional (default: the first path); [A-Za-z0-9_.-]
    paths = ["vehicle.stage[1].isp_s", "vehicle.stage[2].isp_s"]  # or path = "..."
    applies_to = "truth"                 # "truth" (default) | "guidance" | "both"
    distribution = { dist = "normal", mean = 405.0, sigma = 5.0 }
    group = "propulsion"                 # optional: its error-budget group (mc budget; see mc.studies.budget)

    [sensitivity]                        # sampling = "sobol-indices" or "morris" only (mc.analysis.sensitivity)
    base_samples = 1024                  # sobol-indices: N, a power of two; runs = N (D + 2)
    second_order = false                 # sobol-indices: true for S2 (runs = N (2D + 2))
    # trajectories = 20; levels = 4      # morris: r trajectories on a p-level grid; runs = r (D + 1)

    [correlation]                        # optional: Gaussian copula over named dispersions
    names = ["isp", "mdot"]
    matrix = [[1.0, 0.5], [0.5, 1.0]]

    [output]                             # optional: time histories
    trajectories = "none"                # "none" | "decimated" (all runs) | "selected"
    every = 10                           # decimated: keep every n-th integrator step
    runs = [0, 1]                        # selected: full histories of these run ids

    [[requirement]]                      # optional, evaluated by the statistics code
    name = "horizontal velocity error"
    output = "eps_vk"                    # a name of core.params.OUTPUTS
    abs = true                           # apply min/max to |value| (default false)
    max = 5.0                            # and/or min
    coverage = 0.9973                    # 0 < c < 1 (default 0.9973)
    confidence = 0.95                    # 0 < c < 1 (default 0.95)

    [budget]                             # optional, for mc budget
    groups = ["propulsion", "release", "navigation"]   # the table's order; each carried by something
    outputs = ["eps_vk", "inc_error"]    # the table's outputs (default: the insertion errors)

Parameter paths are those of :mod:`mc.inputs.scenario` (``Scenario.paths("truth")`` for
the truth, ``Scenario.paths("guidance")`` for the guidance's knowledge).  One draw of a
dispersion is applied to every path it lists (e.g. one engine type's Isp on
both stages).  Drawn values replace the nominal (they are not offsets), in the
parameter's units.  ``applies_to = "both"`` gives the truth and the guidance the
same drawn value (the guidance knows it exactly).

``[overrides]`` sets scenario values for this campaign without copying the
scenario file -- e.g. the guidance law of issue 5, selectable per scenario (its
``[guidance] law``) and per campaign (``"guidance.law"`` here).  Each key is a
*quoted* dotted key of the scenario file (``"section.key"``, ``"sensor.bias_m_s2.x"``,
``"vehicle.stage[N].field"`` with ``N`` counting stages from 1 as in the
parameter paths; missing tables such as ``[sensor]`` are created).  The
overrides are applied to the scenario's parsed TOML before the scenario's own
strict validation, so any scenario key and value rule applies; an unknown key
or a bad value is reported against the campaign file as ``overrides."KEY"``.
Dispersions then start from the overridden nominal.  The manifest stores the
overrides (``overrides``) next to the scenario's text, and ``rerun`` applies
them again.

Grids (``sampling = "grid"``, envelope studies): each ``[[dispersion]]`` gives
its *levels* instead of a distribution, in the parameter's units::

    [[dispersion]]
    name = "speed"
    path = "release.speed_m_s"
    levels = [200.0, 300.0, 500.0, 800.0]   # strictly increasing numbers

    [[dispersion]]
    name = "altitude"
    path = "target.altitude_m"
    start = 250000.0                        # or: num evenly spaced levels from start
    stop = 450000.0                         # to stop, both included (numpy.linspace)
    num = 9

The runs are the full factorial of the levels, the first dispersion varying
slowest and the last fastest (:func:`mc.inputs.sampling.grid_points`; run ``i`` holds
level ``numpy.unravel_index(i, shape)``); the run count is the product of the
level counts, so ``runs`` may be left out (a ``runs`` in the file or ``--runs``
on the command line that disagrees with it is refused).  Each level must lie in
the parameter's domain (the scenario loader's rule for that key).  A grid has no
distributions: no ``distribution`` key, no ``[correlation]``; the ``seed`` still
seeds the per-run sensor noise.  The manifest's ``grid`` entry gives the
dispersions, their levels, the shape and the order.

In the dataset each (path, target) pair is one column: the truth parameter is
named by its path (``vehicle.stage[1].isp_s``), the guidance's knowledge by
``knowledge.`` + path.  The manifest's ``inputs`` list gives for each column its
dispersion name, so the columns of one shared draw can be grouped.

Validation reads one way: the scenario first, complete (:mod:`mc.inputs.scenario`:
the file or the inline table, with the overrides set, into a validated
:class:`mc.inputs.scenario.Scenario`), then this file against it.  Every question
about a parameter (does the path exist for the truth or the guidance, its nominal,
domain, unit and column, the rules between parameters) is asked of that scenario;
the scenario module imports nothing from here.
"""
from __future__ import annotations

import hashlib
import math
import re
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..dataset import OUTPUT_COLUMNS
from ..errors import InputError
from .distributions import make_distribution
from .sampling import GRID_ORDER, METHODS, design_seeds, gaussian_copula, unit_cube
from .scenario import (Scenario, apply_overrides, campaign_scenario, check_overrides, column_of,  # noqa: F401
                       target_of, unit_of)  # (apply_overrides: re-exported)

SCHEMA_VERSION = 1
TOP = {"schema_version", "name", "description", "scenario", "runs", "seed", "sampling", "chunk_size",
       "overrides", "dispersion", "correlation", "output", "requirement", "budget"} | {
       m.table for m in METHODS.values() if m.table}
#: ``runs`` is required unless the sampling method's design fixes it (see mc.inputs.sampling.METHODS)
REQUIRED = ("schema_version", "scenario", "seed", "sampling", "dispersion")
APPLIES = ("truth", "guidance", "both")
TRAJ_MODES = ("none", "decimated", "selected")
DEFAULT_CHUNK = 50
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-\[\]]*$")


@dataclass
class Dispersion:
    name: str
    paths: list
    applies_to: str
    spec: dict
    dist: object = field(repr=False)
    levels: list = None  # sampling = "grid": the levels (parameter units, strictly increasing)
    group: object = None  # error-budget group (mc budget), or None

    def columns(self):
        """(column, path, target) of every dataset column this dispersion fills: the truth's, then the
        guidance's knowledge's (:func:`mc.inputs.scenario.column_of`)."""
        out = []
        if self.applies_to in ("truth", "both"):
            out += [(column_of(p, "truth"), p, "truth") for p in self.paths]
        if self.applies_to in ("guidance", "both"):
            out += [(column_of(p, "guidance"), p, "guidance") for p in self.paths]
        return out


@dataclass
class Campaign:
    """A validated campaign (see the module docstring for the file format)."""

    file: str
    text: str
    sha256: str
    name: str
    description: str
    scenario: object  # mc.inputs.scenario.Scenario
    scenario_file: str
    scenario_text: str
    scenario_inline: bool
    runs: int
    seed: int
    sampling: str
    chunk_size: int
    dispersions: list
    corr_names: list
    corr_matrix: list
    requirements: list
    output: dict
    overrides: dict = field(default_factory=dict)
    #: the sampling method's validated options (its table, e.g. ``[sensitivity]``); {} for most methods
    sampling_options: dict = field(default_factory=dict)
    budget: dict = field(default_factory=dict)  # the [budget] table (mc budget), validated

    @property
    def n_chunks(self):
        return -(-self.runs // self.chunk_size)

    def chunk_ids(self, k):
        """Run ids of chunk ``k``: ``[k * chunk_size, (k + 1) * chunk_size)`` within the campaign."""
        return np.arange(k * self.chunk_size, min(self.runs, (k + 1) * self.chunk_size), dtype=np.int64)

    def inputs(self):
        """One dict per sampled-input column, in dataset order (the manifest's ``inputs``)."""
        out = []
        for d in self.dispersions:
            for col, path, target in d.columns():
                out.append({"column": col, "path": path, "applies_to": d.applies_to, "target": target,
                            "dispersion": d.name, "distribution": d.spec, "unit": unit_of(path)})
                if d.group is not None:
                    out[-1]["group"] = d.group
        return out

    @property
    def grid_shape(self):
        """The level counts of a grid campaign, in file order (``None`` for other samplings)."""
        return tuple(len(d.levels) for d in self.dispersions) if self.sampling == "grid" else None

    def sample(self):
        """Draw every input of every run up front.

        The method's points (:data:`mc.inputs.sampling.METHODS`) are unit-cube points
        mapped through each dispersion's ``ppf``, or, for a method whose
        dispersions give levels (``grid``), the values themselves.

        Returns
        -------
        values : dict column -> float64 array (runs,)
        seeds : int64 array (runs,), the per-run sensor-noise seeds
        """
        names = [d.name for d in self.dispersions]
        U = unit_cube(self.sampling, self.seed, names, self.runs, self.sampling_options)
        if self.corr_names:
            U = gaussian_copula(U, [names.index(n) for n in self.corr_names], self.corr_matrix)
        values = {}
        levels = METHODS[self.sampling].gives == "levels"
        for j, d in enumerate(self.dispersions):
            x = np.ascontiguousarray(U[:, j], dtype=np.float64) if levels else np.asarray(d.dist.ppf(U[:, j]),
                                                                                           dtype=np.float64)
            for col, _, _ in d.columns():
                values[col] = x
        seeds = design_seeds(self.sampling, self.seed, names, self.runs, self.sampling_options)
        return values, seeds

    def manifest_fields(self):
        return {
            "campaign_name": self.name,
            "campaign_file": self.file,
            "campaign_text": self.text,
            "campaign_sha256": self.sha256,
            "scenario_file": self.scenario_file,
            "scenario_text": self.scenario_text,
            "scenario_inline": self.scenario_inline,
            "seed": self.seed,
            "sampling": self.sampling,
            **({"sampling_options": self.sampling_options}
               if self.sampling_options and METHODS[self.sampling].gives == "distribution" else {}),
            "n_runs": self.runs,
            "chunk_size": self.chunk_size,
            "overrides": self.overrides,
            "guidance_law": self.scenario.law,
            "inputs": self.inputs(),
            "correlation": {"names": self.corr_names, "matrix": self.corr_matrix} if self.corr_names else None,
            "requirements": self.requirements,
            "output": self.output,
            **({"grid": {"dispersions": [d.name for d in self.dispersions],
                         "levels": [list(d.levels) for d in self.dispersions],
                         "shape": list(self.grid_shape), "order": GRID_ORDER}}
               if self.sampling == "grid" else {}),
            **({"budget": self.budget} if self.budget else {}),
        }


class RecordBuilder:
    """Builds the run records of some runs from their sampled values (picklable: shipped to workers).

    The engine sends each worker a compact ``(n, n_columns)`` float64 matrix of
    sampled values (columns in :meth:`Campaign.inputs` order) instead of the
    ~1.3 kB-per-run record arrays; the worker builds the records with the same
    :func:`sampled_records` that ``rerun`` uses.
    """

    def __init__(self, scenario, inputs):
        # E guidance's target resolved here, once ("from IGM" flies the IGM reference): a worker then needs,
        # and loads, only the E-guidance kernel; the scenario's text is not needed to fly
        self.scenario = scenario.for_flight()
        self.inputs = [{"column": i["column"], "path": i["path"], "target": i.get("target")} for i in inputs]
        self.sample_check = self.scenario.sample_check(self.inputs)

    def __call__(self, X, seeds):
        values = {inp["column"]: X[:, j] for j, inp in enumerate(self.inputs)}
        return sampled_records(self.scenario, self.inputs, values, seeds)

    def invalid(self, X):
        """``{row: reason}`` of the runs of ``X`` whose sampled values the scenario loader would refuse.

        Those runs are not flown: they are ``invalid_input`` rows
        (:meth:`mc.inputs.scenario.Scenario.sample_check`, the loader's own rules).
        """
        return self.sample_check.check(X)


def sampled_records(scenario, inputs, values, seeds):
    """Run records of a scenario with sampled inputs (shared by the engine and ``rerun``).

    Parameters
    ----------
    scenario : mc.inputs.scenario.Scenario
    inputs : list of dict
        The manifest's ``inputs`` (``column``, ``path`` and ``target`` or ``applies_to``).
    values : dict column -> array (n,)
    seeds : array (n,)
    """
    seeds = np.asarray(seeds, dtype=np.int64)
    truth, know = {}, {}
    for inp in inputs:
        (know if target_of(inp) == "guidance" else truth)[inp["path"]] = values[inp["column"]]
    return scenario.records(len(seeds), truth=truth, knowledge=know, seeds=seeds)


# ---- validation ------------------------------------------------------------------------------
def _int(file, key, v, low=None):
    if not isinstance(v, int) or isinstance(v, bool):
        raise InputError(file, key, f"must be an integer, got {type(v).__name__} {v!r}")
    if low is not None and v < low:
        raise InputError(file, key, f"must be >= {low} (got {v})" if low != 1 else f"must be > 0 (got {v})")
    return v


def _str(file, key, v, choices=None):
    if not isinstance(v, str):
        raise InputError(file, key, f"must be a string, got {type(v).__name__} {v!r}")
    if choices is not None and v not in choices:
        raise InputError(file, key, f"must be one of {', '.join(repr(c) for c in choices)} (got {v!r})")
    return v


def _load_scenario(file, data, overrides=None):
    """The campaign's scenario, validated with its overrides (:func:`mc.inputs.scenario.campaign_scenario`).

    Returns ``(scenario, scenario_file, scenario_text, inline)``.  Finding and reading the
    file that ``scenario = "..."`` names (relative to the campaign file) is this file's
    business, and so are its errors; an inline ``[scenario]``'s errors name the campaign
    file and ``scenario.KEY``.
    """
    overrides = overrides or {}
    sc = data["scenario"]
    if isinstance(sc, str):
        p = Path(sc)
        if not p.is_absolute():
            p = Path(file).parent / p
        if not p.is_file():
            raise InputError(file, "scenario", f"scenario file {str(p)!r} not found")
        try:
            text = p.read_text()
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(p, "", f"cannot read file ({getattr(e, 'strerror', None) or e})") from None
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise InputError(p, "", f"not valid TOML ({e})") from None
        return campaign_scenario(raw, str(p), text, overrides, file), str(p), text, False
    if isinstance(sc, dict):
        try:
            scenario = campaign_scenario(sc, file, "", overrides, file)
        except InputError as e:
            if e.key.startswith("overrides"):
                raise
            raise InputError(file, f"scenario.{e.key}" if e.key else "scenario", e.message) from None
        return scenario, str(file), "", True
    raise InputError(file, "scenario", f"must be a path (string) or an inline table, got {type(sc).__name__}")


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _levels(file, key, d, params):
    """The levels of a grid dispersion: ``levels = [...]`` or ``start``/``stop``/``num`` (linspace), each
    in the domain of every parameter of ``params`` (:class:`mc.inputs.scenario.Parameter`)."""
    if "distribution" in d:
        raise InputError(file, f"{key}.distribution", "sampling = \"grid\" takes levels, not a distribution "
                                                      "(give levels = [...] or start/stop/num)")
    form = [k for k in ("start", "stop", "num") if k in d]
    if "levels" in d and form:
        raise InputError(file, f"{key}.{form[0]}", "give either levels = [...] or start/stop/num, not both")
    if "levels" in d:
        where = f"{key}.levels"
        lv = d["levels"]
        if not isinstance(lv, list):
            raise InputError(file, where, f"must be an array of numbers, got {type(lv).__name__} {lv!r}")
        if not lv:
            raise InputError(file, where, "is empty: a grid dimension needs at least one level")
        for v in lv:
            if not _number(v) or not math.isfinite(v):
                raise InputError(file, where, f"must be finite numbers, got {v!r}")
        lv = [float(v) for v in lv]
        for a, b in zip(lv, lv[1:]):
            if b == a:
                raise InputError(file, where, f"lists {a!r} twice: levels must be strictly increasing")
            if b < a:
                raise InputError(file, where, f"is not sorted ({a!r} before {b!r}): levels must be strictly "
                                              "increasing")
    elif form:
        for k in ("start", "stop", "num"):
            if k not in d:
                raise InputError(file, f"{key}.{k}", "missing: start/stop/num need all three")
        start, stop, num = d["start"], d["stop"], d["num"]
        for k, v in (("start", start), ("stop", stop)):
            if not _number(v) or not math.isfinite(v):
                raise InputError(file, f"{key}.{k}", f"must be a finite number, got {v!r}")
        if not isinstance(num, int) or isinstance(num, bool) or num < 1:
            raise InputError(file, f"{key}.num", f"must be an integer >= 1, got {num!r}")
        if num == 1 and start != stop:
            raise InputError(file, f"{key}.num", f"num = 1 gives one level: start ({start!r}) must equal stop "
                                                 f"({stop!r})")
        if num > 1 and not start < stop:
            raise InputError(file, f"{key}.stop", f"must be > start (start = {start!r}, stop = {stop!r}): "
                                                  "levels must be strictly increasing")
        lv = [float(x) for x in np.linspace(float(start), float(stop), num)]
        where = f"{key}.start"
    else:
        raise InputError(file, f"{key}.levels", "missing: sampling = \"grid\" needs levels = [...] or "
                                                "start/stop/num")
    for prm in params:
        for v in lv:
            msg = prm.domain(float(v))
            if msg:
                raise InputError(file, where, f"level {v!r} is outside the domain of {prm.path!r} ({msg})")
    return lv


def _dispersions(file, data, scenario, gives="distribution", runs=None):
    """The ``[[dispersion]]`` tables, validated against the scenario (which answers every question about
    their parameters: :meth:`mc.inputs.scenario.Scenario.parameter_problem`, ``parameter``)."""
    lst = data["dispersion"]
    if not isinstance(lst, list) or not all(isinstance(d, dict) for d in lst):
        raise InputError(file, "dispersion", "must be an array of tables ([[dispersion]])")
    if not lst:
        raise InputError(file, "dispersion", "needs at least one [[dispersion]]")
    allowed = {"name", "path", "paths", "applies_to", "description", "group"}
    allowed |= {"distribution"} if gives == "distribution" else {"levels", "start", "stop", "num"}
    names, seen = set(), {}
    out = []
    for i, d in enumerate(lst, start=1):
        key = f"dispersion[{i}]"
        for k in d:
            if gives == "levels" and k == "distribution":
                continue  # refused below with a grid-specific message
            if k not in allowed:
                hint = (f" (levels are for sampling = \"grid\"; sampling {data.get('sampling')!r} takes a "
                        "distribution)" if k in ("levels", "start", "stop", "num") else "")
                raise InputError(file, f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})" + hint)
        if ("path" in d) == ("paths" in d):
            raise InputError(file, f"{key}.path", "give exactly one of path = \"...\" or paths = [...]")
        if "path" in d:
            paths = [_str(file, f"{key}.path", d["path"])]
        else:
            paths = d["paths"]
            if not isinstance(paths, list) or not paths or not all(isinstance(p, str) for p in paths):
                raise InputError(file, f"{key}.paths", "must be a non-empty array of parameter paths")
            if len(set(paths)) != len(paths):
                raise InputError(file, f"{key}.paths", "lists a path twice")
        applies = _str(file, f"{key}.applies_to", d.get("applies_to", "truth"), APPLIES)
        for p in paths:
            problem = scenario.parameter_problem(p, applies)
            if problem:
                raise InputError(file, f"{key}.path" if "path" in d else f"{key}.paths", problem)
        name = _str(file, f"{key}.name", d.get("name", paths[0]))
        if not _NAME_RE.match(name):
            raise InputError(file, f"{key}.name", f"must be letters, digits, _ . - [ ] (got {name!r})")
        if name in names:
            raise InputError(file, f"{key}.name", f"dispersion name {name!r} used twice")
        names.add(name)
        if "description" in d:
            _str(file, f"{key}.description", d["description"])
        group = None
        if "group" in d:
            group = _str(file, f"{key}.group", d["group"])
            if not _GROUP_RE.match(group):
                raise InputError(file, f"{key}.group", f"must be a group name: letters, digits, _ . - (got {group!r})")
        tmp = Dispersion(name, list(paths), applies, {}, None)
        for col, p, target in tmp.columns():
            if col in seen:
                raise InputError(file, f"{key}.path", f"{target} parameter {p!r} is already dispersed by "
                                                      f"dispersion {seen[col]!r}")
            seen[col] = name
        params = [scenario.parameter(p, target) for _, p, target in tmp.columns()]
        if gives == "levels":
            lv = _levels(file, key, d, params)
            out.append(Dispersion(name, list(paths), applies, {"levels": lv}, None, lv, group))
            continue
        noms = {prm.nominal for prm in params}
        nominal = noms.pop() if len(noms) == 1 else None
        if "distribution" not in d:
            raise InputError(file, f"{key}.distribution", "missing required key")
        spec = d["distribution"]
        dist = make_distribution(spec, nominal, file, f"{key}.distribution")
        _check_domain(file, f"{key}.distribution", params, dist, runs, scenario)
        out.append(Dispersion(name, list(paths), applies, dict(spec), dist, group=group))
    return out


_GROUP_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")


def budget_groups(dispersions, scenario):
    """The error-budget groups a campaign's runs carry, in order of first appearance.

    Returns ``{group: [members]}``: each dispersion's name under its ``group``
    (an ungrouped dispersion is a group of its own, named after it), and the
    INS's own random draws (:mod:`mc.inputs.navigation`) as ``"ins:<1-sigma key>"``
    under the group ``navigation.group`` gives that source (default ``"navigation"``).
    """
    groups = {}
    for d in dispersions:
        groups.setdefault(d.group if d.group is not None else d.name, []).append(d.name)
    for g, keys in scenario.ins_groups().items():
        groups.setdefault(g, []).extend("ins:" + k for k in keys)
    return groups


def _budget(file, data, dispersions, scenario):
    """Validate the optional ``[budget]`` table: ``groups`` (their order; every one carried by something)
    and ``outputs`` (the budget table's outputs)."""
    b = data.get("budget")
    if b is None:
        return {}
    if not isinstance(b, dict):
        raise InputError(file, "budget", "must be a table with groups = [...] and/or outputs = [...]")
    for k in b:
        if k not in ("groups", "outputs"):
            raise InputError(file, f"budget.{k}", "unknown key (allowed: groups, outputs)")
    out = {}
    carried = budget_groups(dispersions, scenario)
    if "groups" in b:
        g = b["groups"]
        if not isinstance(g, list) or not g or not all(isinstance(x, str) for x in g):
            raise InputError(file, "budget.groups", "must be a non-empty array of group names")
        if len(set(g)) != len(g):
            raise InputError(file, "budget.groups", "lists a group twice")
        for name in g:
            if name not in carried:
                raise InputError(file, "budget.groups", f"group {name!r} is on nothing: no [[dispersion]] carries "
                                                        f"group = {name!r}" + (" (nor is it the INS's navigation.group)"
                                                                               if scenario.navigation_model
                                                                               == "ins" else ""))
        for i, d in enumerate(dispersions, start=1):
            if (d.group or d.name) not in g:
                what = f"group {d.group!r}" if d.group else "no group"
                raise InputError(file, f"dispersion[{i}].group", f"dispersion {d.name!r} has {what}, which is not "
                                                                 f"in budget.groups ({', '.join(g)})")
        for name in carried:
            if name not in g:
                raise InputError(file, "budget.groups", f"does not list {name!r} (the INS's navigation.group, "
                                                        "which draws the INS's errors)")
        out["groups"] = list(g)
    if "outputs" in b:
        names = [n for n, _, _ in OUTPUT_COLUMNS]
        o = b["outputs"]
        if not isinstance(o, list) or not o or not all(isinstance(x, str) for x in o):
            raise InputError(file, "budget.outputs", "must be a non-empty array of output names")
        for x in o:
            if x not in names:
                raise InputError(file, "budget.outputs", f"unknown output {x!r} (known: {', '.join(names)})")
        out["outputs"] = list(dict.fromkeys(o))
    return out


#: a dispersion is warned about when its probability outside a domain exceeds this (a normal law always has
#: some: N(6500, 10) kg has 4e-51 below the 6350 kg of propellant; below 1e-9 not one run in a million-run
#: campaign is affected, with 99.9 % probability)
P_OUTSIDE_REPORTED = 1e-9


class DomainWarning(UserWarning):
    """A dispersion puts some probability outside its parameter's domain (those runs become ``invalid_input``)."""


def _check_domain(file, key, params, dist, runs, scenario):
    """Warn (one line) when a dispersion's law puts probability outside a parameter's domain; refuse it
    when all of it is outside.

    The probability is the law's own (``cdf`` below the domain plus ``sf``
    above it), i.e. the marginal of a correlated dispersion (a Gaussian copula
    keeps the marginals).  The domains are the scenario loader's (each
    :class:`mc.inputs.scenario.Parameter`'s ``domain``); the runs that draw outside
    them are ``invalid_input`` rows, not flown (:class:`mc.inputs.scenario.SampleCheck`).
    A rule between parameters (liftoff mass above the propellant, target above the
    release, ...) counts as the bound it sets on this dispersion's value with the
    other parameters at their nominal (:meth:`mc.inputs.scenario.Scenario.rule_bounds`).
    """
    checks = [(prm.column, prm.domain) for prm in params]
    truth = [prm.path for prm in params if prm.target == "truth"]
    for rule, dom in scenario.rule_bounds(truth):
        label = ", ".join(truth) + " with the other parameters nominal"
        checks.append((label if rule.key in truth else f"{label} (rule of {rule.key})", dom))
    hits = {}
    for col, dom in checks:
        p = dom.probability_outside(dist)
        if p >= 1.0:
            raise InputError(file, key, f"puts all of its probability outside the domain of {col} "
                                        f"({dom.bounds_rule()}): no run could be flown")
        if p > P_OUTSIDE_REPORTED:
            hits.setdefault((p, dom.bounds_rule()), []).append(col)
    if hits:
        parts = [f"{', '.join(cols)} ({rule}): {p:.3g} ({p * 100:.3g} %)" for (p, rule), cols in hits.items()]
        m = max(p for p, _ in hits) * runs if isinstance(runs, int) else None
        n = "" if m is None else f" (about {m:.0f} of {runs})" if m >= 1 else f" (about {m:.2g} of {runs})"
        warnings.warn(DomainWarning(
            f"{file}: {key}: puts probability outside the parameter's domain: {'; '.join(parts)}; "
            f"those runs{n} become invalid_input rows, not flown"), stacklevel=2)


def _correlation(file, data, dispersions):
    c = data.get("correlation")
    if c is None:
        return [], []
    if not isinstance(c, dict):
        raise InputError(file, "correlation", "must be a table with names and matrix")
    for k in c:
        if k not in ("names", "matrix"):
            raise InputError(file, f"correlation.{k}", "unknown key (allowed: matrix, names)")
    for k in ("names", "matrix"):
        if k not in c:
            raise InputError(file, f"correlation.{k}", "missing required key")
    names = c["names"]
    known = [d.name for d in dispersions]
    if not isinstance(names, list) or len(names) < 2 or not all(isinstance(n, str) for n in names):
        raise InputError(file, "correlation.names", "must be an array of at least two dispersion names")
    for n in names:
        if n not in known:
            raise InputError(file, "correlation.names", f"{n!r} is not a dispersion name (known: {', '.join(known)})")
    if len(set(names)) != len(names):
        raise InputError(file, "correlation.names", "lists a name twice")
    m = c["matrix"]
    k = len(names)
    if (not isinstance(m, list) or len(m) != k
            or not all(isinstance(r, list) and len(r) == k for r in m)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                       for r in m for x in r)):
        raise InputError(file, "correlation.matrix", f"must be a {k} x {k} array of numbers (one row per name)")
    M = np.array(m, dtype=float)
    if not np.array_equal(M, M.T):
        raise InputError(file, "correlation.matrix", "is not symmetric")
    if not np.all(np.diag(M) == 1.0):
        raise InputError(file, "correlation.matrix", "diagonal must be 1")
    if np.any(np.abs(M) > 1):
        raise InputError(file, "correlation.matrix", "entries must be in [-1, 1]")
    try:
        np.linalg.cholesky(M)
        ok = np.linalg.eigvalsh(M).min() > 1e-12
    except np.linalg.LinAlgError:
        ok = False
    if not ok:
        raise InputError(file, "correlation.matrix", "is not positive definite (not a valid correlation matrix)")
    return list(names), M.tolist()


def _output(file, data, runs):
    o = data.get("output", {})
    if not isinstance(o, dict):
        raise InputError(file, "output", "must be a table")
    for k in o:
        if k not in ("trajectories", "every", "runs"):
            raise InputError(file, f"output.{k}", "unknown key (allowed: every, runs, trajectories)")
    mode = _str(file, "output.trajectories", o.get("trajectories", "none"), TRAJ_MODES)
    every = _int(file, "output.every", o.get("every", 10), 1)
    ids = o.get("runs", [])
    if not isinstance(ids, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in ids):
        raise InputError(file, "output.runs", "must be an array of run ids")
    for i in ids:
        if not 0 <= i < runs:
            raise InputError(file, "output.runs", f"run id {i} is not in [0, {runs})")
    if mode == "selected" and not ids:
        raise InputError(file, "output.runs", "trajectories = \"selected\" needs the run ids")
    if mode != "selected" and ids:
        raise InputError(file, "output.runs", "only used with trajectories = \"selected\"")
    return {"trajectories": mode, "every": every if mode == "decimated" else 1, "runs": sorted(set(ids))}


def _requirements(file, data):
    lst = data.get("requirement", [])
    if not isinstance(lst, list) or not all(isinstance(r, dict) for r in lst):
        raise InputError(file, "requirement", "must be an array of tables ([[requirement]])")
    outputs = [n for n, _, _ in OUTPUT_COLUMNS]
    allowed = ("name", "output", "abs", "min", "max", "coverage", "confidence")
    out, names = [], set()
    for i, r in enumerate(lst, start=1):
        key = f"requirement[{i}]"
        for k in r:
            if k not in allowed:
                raise InputError(file, f"{key}.{k}", f"unknown key (allowed: {', '.join(allowed)})")
        for k in ("name", "output"):
            if k not in r:
                raise InputError(file, f"{key}.{k}", "missing required key")
        name = _str(file, f"{key}.name", r["name"])
        if name in names:
            raise InputError(file, f"{key}.name", f"requirement name {name!r} used twice")
        names.add(name)
        output = _str(file, f"{key}.output", r["output"])
        if output not in outputs:
            raise InputError(file, f"{key}.output", f"unknown output {output!r} (known: {', '.join(outputs)})")
        ab = r.get("abs", False)
        if not isinstance(ab, bool):
            raise InputError(file, f"{key}.abs", f"must be true or false, got {ab!r}")
        lim = {}
        for k in ("min", "max"):
            if k in r:
                v = r[k]
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                    raise InputError(file, f"{key}.{k}", f"must be a finite number, got {v!r}")
                lim[k] = float(v)
        if not lim:
            raise InputError(file, f"{key}.max", "missing: a requirement needs min and/or max")
        if "min" in lim and "max" in lim and not lim["min"] < lim["max"]:
            raise InputError(file, f"{key}.min", f"must be < max (min = {lim['min']}, max = {lim['max']})")
        prob = {}
        for k, default in (("coverage", 0.9973), ("confidence", 0.95)):
            v = r.get(k, default)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0 < v < 1:
                raise InputError(file, f"{key}.{k}", f"must be a number with 0 < {k} < 1, got {v!r}")
            prob[k] = float(v)
        out.append({"name": name, "output": output, "abs": ab, "min": lim.get("min"), "max": lim.get("max"),
                    **prob})
    return out


def parse_campaign(text, file="<campaign>", runs=None, seed=None):
    """Validate a campaign's TOML text; ``runs``/``seed`` override the file (command line)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(file, "", f"not valid TOML ({e})") from None
    for k in data:
        if k not in TOP:
            raise InputError(file, k, f"unknown key (allowed: {', '.join(sorted(TOP))})")
    for k in REQUIRED:
        if k not in data:
            raise InputError(file, k, "missing required key" if k != "dispersion"
                             else "missing required section [[dispersion]]")
    sv = data["schema_version"]
    if not isinstance(sv, int) or isinstance(sv, bool) or sv != SCHEMA_VERSION:
        raise InputError(file, "schema_version", f"must be {SCHEMA_VERSION}, got {sv!r}")
    name = _str(file, "name", data.get("name", Path(str(file)).stem))
    desc = _str(file, "description", data.get("description", ""))
    s = _int(file, "seed", data["seed"], 0)
    if seed is not None:
        s = _int("command line", "--seed", seed, 0)
    if s >= 2 ** 63:
        raise InputError(file, "seed", "must be < 2^63")
    sampling = _str(file, "sampling", data["sampling"], tuple(METHODS))
    method = METHODS[sampling]
    for m in METHODS.values():
        if m.table and m.table in data and m.table != method.table:
            users = [k for k, v in METHODS.items() if v.table == m.table]
            raise InputError(file, m.table, f"[{m.table}] is only used with sampling = "
                             + " or ".join(repr(u) for u in users) + f" (this file has sampling = {sampling!r})")
    if not method.design:
        if "runs" not in data:
            raise InputError(file, "runs", "missing required key")
        n = _int(file, "runs", data["runs"], 1)
        if runs is not None:
            n = _int("command line", "--runs", runs, 1)
    chunk = _int(file, "chunk_size", data.get("chunk_size", DEFAULT_CHUNK), 1)
    overrides = check_overrides(file, data.get("overrides"))
    scenario, sfile, stext, inline = _load_scenario(file, data, overrides)
    disp = _dispersions(file, data, scenario, method.gives, None if method.design else n)
    names = [d.name for d in disp]
    opts = {"levels": [d.levels for d in disp]} if method.gives == "levels" else {}
    if method.table is not None:
        if method.table not in data:
            raise InputError(file, method.table, f"missing: sampling = {sampling!r} takes its options from "
                                                 f"a [{method.table}] table")
        opts = method.options(file, data[method.table], names)
    if method.design:
        n = method.runs(opts, names)
        if method.gives == "levels":  # a grid: the run count is the product of the level counts
            how = " x ".join(str(len(d.levels)) for d in disp) + f" = {n}"
            if runs is not None and runs != n:
                raise InputError("command line", "--runs", f"sampling = {sampling!r} fixes the run count "
                                                           f"({how}); leave --runs out")
            if "runs" in data and _int(file, "runs", data["runs"], 1) != n:
                raise InputError(file, "runs", f"is {data['runs']} but sampling = {sampling!r} fixes the run "
                                               f"count ({how}): remove runs or set runs = {n}")
        elif runs is not None:
            raise InputError("command line", "--runs", f"not used with sampling = {sampling!r}: its design "
                                                       f"has {n} runs, set by [{method.table}] in {file}")
        elif "runs" in data:
            r = _int(file, "runs", data["runs"], 1)
            if r != n:
                raise InputError(file, "runs", f"is {r}, but sampling = {sampling!r} with these options and "
                                               f"{len(names)} dispersions has {n} runs (omit runs: it follows "
                                               f"from [{method.table}])")
    cn, cm = _correlation(file, data, disp)
    if cn and method.refuses_correlation:
        raise InputError(file, "correlation", f"cannot be used with sampling = {sampling!r}: "
                                              f"{method.refuses_correlation}")
    output = _output(file, data, n)
    reqs = _requirements(file, data)
    budget = _budget(file, data, disp, scenario)
    sha = hashlib.sha256(text.encode()).hexdigest()
    return Campaign(str(file), text, sha, name, desc, scenario, sfile, stext, inline, n, s, sampling,
                    chunk, disp, cn, cm, reqs, output, overrides, opts, budget)


def load_campaign(path, runs=None, seed=None):
    """Read and validate a campaign file; return a :class:`Campaign`."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(path, "", f"cannot read file ({getattr(e, 'strerror', None) or e})") from None
    return parse_campaign(text, str(path), runs=runs, seed=seed)


def scenario_from_manifest(man):
    """Rebuild the nominal scenario from a dataset manifest (its stored text, not the file, and overrides)."""
    ov = man.get("overrides") or {}
    if man.get("scenario_inline"):
        return Scenario.from_data(tomllib.loads(man["campaign_text"])["scenario"], man["campaign_file"], "",
                                  ov, man["campaign_file"])
    return Scenario.from_data(tomllib.loads(man["scenario_text"]), man["scenario_file"], man["scenario_text"],
                              ov, man["campaign_file"])
