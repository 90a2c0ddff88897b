"""The insertion error budget: the campaign all together and each group of dispersions alone.

``python -m mc budget CAMPAIGN --out DIR`` (:func:`run_budget`) flies, as one
resumable family of datasets written by the campaign engine
(:func:`mc.engine.run_campaign`: ``--jobs``, ``--resume`` and the Dask backend as
for ``mc run``)::

    DIR/                     the campaign all together (an ordinary dataset: mc report DIR)
    DIR/budget/family.json   the members: groups, their dispersions, the outputs
    DIR/budget/GROUP/        the campaign with only GROUP's dispersions drawn
    DIR/budget/table.csv     the budget table (also table.parquet)

**Groups.** Each ``[[dispersion]]`` may carry ``group = "..."``; an ungrouped
dispersion is a group of its own (named after it).  The INS's own random
draws (alignment, sensor errors, noise, hand-over: :mod:`core.nav`) join the
groups ``navigation.group`` of the scenario gives them: one name for every
source (default ``"navigation"``) or a table by 1-sigma key with a ``default``
(:func:`mc.navigation.ins_groups`).  ``[budget] groups = [...]`` fixes the
order of the table (every name must be carried by something).

**A group alone** is the same campaign -- same run ids, seeds, sample table --
with every column of the other groups' dispersions replaced by its nominal
(the scenario's value at that path: a dispersion whose mean differs from the
nominal, as the thesis's Isp N(405, 5) about 400 s, shows its offset in its own
group), and with the INS drawing only the group's own sources
(``navigation.draw = [...]``, or ``false`` for none: an override stored in the
manifest, so ``mc rerun`` reproduces a member's run).  A source's draws do not
depend on which others are drawn (:func:`core.nav.constant_errors`), so each
group's draws are the all-together ones.  With random or LHS sampling a group's
dispersion draws are the all-together ones too (they depend only on the seed,
the dispersion's name and the run id); the replacement keeps that true for
Sobol'.  Design samplings (grid, sobol-indices, morris) are refused.

**The table** (:func:`budget_table`), per output and member, over the
successful runs: the 99.865th percentile of ``|x - x_nominal|`` (``x_nominal``:
the undispersed flight, the manifest's ``nominal``) and 3 sigma (three sample
standard deviations), the mean deviation, the runs and failures; then the
root-sum-square of the groups' values and the all-together values beside
them.  The RSS is the all-together figure only if the groups' effects add
linearly and independently: a ratio far from 1 says they interact (or that
the members lost different runs to failures).  With fewer than ~1000 runs the
99.865th percentile is interpolated among the few largest deviations: read it
with the 3 sigma beside it.
"""
from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import numpy as np

from .inputs.campaign import Campaign, apply_overrides, budget_groups, load_campaign, parse_campaign
from .errors import InputError

SUBDIR = "budget"
FAMILY = "family.json"
TABLE = "table"
PERCENTILE = 99.865
#: the table's outputs unless [budget] outputs says otherwise (the nav_err_* follow with an INS)
DEFAULT_OUTPUTS = ("eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm", "perigee_alt", "apogee_alt", "inc_error",
                   "node_error")
NAV_OUTPUTS = ("nav_err_rk", "nav_err_rl", "nav_err_rm", "nav_err_vk", "nav_err_vl", "nav_err_vm")


@dataclasses.dataclass
class GroupCampaign(Campaign):
    """A member of a budget family: the campaign with only some dispersions drawn (see the module docstring).

    ``budget_group`` is None for the all-together member.  The engine stores
    ``budget_group`` in the manifest and refuses to resume a directory of
    another member.
    """

    budget_group: object = None
    flown: tuple = ()  # the dispersions drawn
    ins_draws: tuple = ()  # the INS's sources drawn (1-sigma keys)

    def sample(self):
        values, seeds = super().sample()
        if self.budget_group is None:
            return values, seeds
        truth, know = self.scenario.parameters(), self.scenario.knowledge()
        for d in self.dispersions:
            if d.name in self.flown:
                continue
            for col, path, target in d.columns():
                values[col] = np.full(self.runs, (truth if target == "truth" else know)[path], dtype=np.float64)
        return values, seeds

    def manifest_fields(self):
        return {**super().manifest_fields(), "budget_group": self.budget_group,
                "budget_dispersions": list(self.flown), "budget_ins_draws": list(self.ins_draws)}


def _scenario_with(camp, extra):
    """The campaign's scenario with more overrides (and the overrides it was built with)."""
    from .inputs.campaign import _validate_with_overrides
    from .inputs.scenario import Scenario

    ov = {**camp.overrides, **extra}
    raw = tomllib.loads(camp.text)["scenario"] if camp.scenario_inline else tomllib.loads(camp.scenario_text)
    data = _validate_with_overrides(camp.file, raw, camp.scenario_file, ov)
    return Scenario(data, camp.scenario_file, camp.scenario_text), ov


def members(camp):
    """The family of a campaign: ``[(name, directory, GroupCampaign)]``, the all-together member first."""
    from .inputs.navigation import ins_groups

    groups = budget_groups(camp.dispersions, camp.scenario)
    order = camp.budget.get("groups") or list(groups)
    base = {f.name: getattr(camp, f.name) for f in dataclasses.fields(Campaign)}
    nav = camp.scenario.data["navigation"]
    out = [("all", ".", GroupCampaign(**base, budget_group=None, flown=tuple(d.name for d in camp.dispersions),
                                      ins_draws=tuple(k for ks in ins_groups(nav).values() for k in ks)))]
    nav = camp.scenario.data["navigation"]
    for g in order:
        fields = dict(base)
        disp = tuple(n for n in groups[g] if not n.startswith("ins:"))
        draw = [n[4:] for n in groups[g] if n.startswith("ins:")]
        if nav["model"] == "ins" and nav["draw"] and draw != nav["draw"]:
            # the INS draws only this group's sources (none: its fixed errors alone)
            fields["scenario"], fields["overrides"] = _scenario_with(camp, {"navigation.draw": draw or False})
        out.append((g, f"{SUBDIR}/{g}", GroupCampaign(**fields, budget_group=g, flown=disp, ins_draws=tuple(draw))))
    return out


def outputs_of(camp):
    """The budget table's outputs: ``[budget] outputs``, else the insertion errors (and the navigation errors)."""
    if camp.budget.get("outputs"):
        return list(camp.budget["outputs"])
    out = list(DEFAULT_OUTPUTS)
    if camp.scenario.data["navigation"]["model"] == "ins":
        out += NAV_OUTPUTS
    return out


@dataclasses.dataclass
class BudgetResult:
    out: Path
    results: list  # [(member name, CampaignResult)]
    table: object  # pandas.DataFrame or None (incomplete)

    @property
    def complete(self):
        return all(r.complete for _, r in self.results) and self.table is not None


def _family(camp, mem, outputs):
    return {"campaign_name": camp.name, "campaign_file": camp.file, "campaign_sha256": camp.sha256,
            "seed": camp.seed, "n_runs": camp.runs, "outputs": outputs,
            "members": [{"name": n, "dir": d, "group": c.budget_group, "dispersions": list(c.flown),
                         "ins_draws": list(c.ins_draws)} for n, d, c in mem]}


def run_budget(campaign, out, runs=None, seed=None, jobs="auto", resume=False, quiet=True, backend="local",
               scheduler=None, task_runs=None, echo=None):
    """Fly (or resume) a campaign's error-budget family into ``out`` and write its table.

    Parameters are those of :func:`mc.engine.run_campaign`; ``echo(text)``, if
    given, is called with one line as each member finishes.

    Raises
    ------
    InputError
        Bad campaign or options, or a directory of another family; nothing is created.
    CampaignInterrupted
        A member stopped; the finished parts are kept (``resume=True`` completes the family).
    """
    from . import dataset as ds
    from .engine import jobs as jobs_mod
    from .engine.planning import check_out_dir, is_auto, resolve_backend, resolve_jobs
    from .engine.run import run_campaign
    from .inputs.sampling import METHODS

    out = Path(out)
    auto = is_auto(jobs)
    resolve_backend(backend, scheduler, None if auto else jobs)
    if not auto:
        jobs = resolve_jobs(jobs)
    camp = campaign if isinstance(campaign, Campaign) else load_campaign(campaign, runs=runs, seed=seed)
    if isinstance(campaign, Campaign) and (runs is not None or seed is not None):
        camp = parse_campaign(camp.text, camp.file, runs=runs, seed=seed)
    if METHODS[camp.sampling].design:
        raise InputError(camp.file, "sampling", f"mc budget flies random, lhs or sobol samples; "
                                                f"sampling = {camp.sampling!r} is a design (its points are not a "
                                                f"sample of the dispersions, and a group alone would change it)")
    mem = members(camp)
    outputs = outputs_of(camp)
    fam_path = out / SUBDIR / FAMILY
    # every member's directory checked before anything is created
    if fam_path.is_file():
        fam = json.loads(fam_path.read_text())
        if fam.get("campaign_sha256") != camp.sha256 or fam.get("seed") != camp.seed or fam.get("n_runs") != camp.runs:
            raise InputError("command line", "--out", f"{str(out)!r} holds the error budget of another campaign "
                                                      f"({fam.get('campaign_name')!r}, seed {fam.get('seed')}, "
                                                      f"{fam.get('n_runs')} runs); choose another directory")
    elif (out / SUBDIR).exists():
        raise InputError("command line", "--out", f"{str(out / SUBDIR)!r} exists and holds no error budget; "
                                                  "choose a new or empty directory")
    for name, d, c in mem:
        check_out_dir(out / d, c, resume)
    session = None
    if backend == "dask" and scheduler is None:
        # one local cluster for the whole family (each member would start its own)
        import threading

        from .engine.dask import DaskSession
        from .engine.worker import warm_kernels

        warm_kernels()
        ev = threading.Event()
        ev.set()
        session = DaskSession.connect(None, jobs_mod.cores() if auto else jobs, ev)
        scheduler, jobs = session.client, None
    results = []
    try:
        for name, d, c in mem:
            res = run_campaign(c, out / d, jobs=jobs, resume=resume or name != "all", quiet=quiet,
                               task_runs=task_runs, backend=backend, scheduler=scheduler)
            results.append((name, res))
            if name == "all" and not fam_path.is_file():
                (out / SUBDIR).mkdir(exist_ok=True)
                ds.atomic_write(fam_path, lambda p: Path(p).write_text(json.dumps(_family(camp, mem, outputs), indent=1)))
            if echo is not None:
                echo(f"{name:>14}: {res.summary()}")
    finally:
        if session is not None:
            session.close()
    table = None
    if all(r.complete for _, r in results):
        table = budget_table(out)
        write_table(table, out)
    return BudgetResult(out, results, table)


# ---- the table ------------------------------------------------------------------------------------
def _stats(x, x0):
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0 or x0 is None or not math.isfinite(x0):
        return math.nan, (3.0 * float(np.std(x, ddof=1)) if n > 1 else math.nan), math.nan
    d = x - x0
    p = float(np.percentile(np.abs(d), PERCENTILE))
    s3 = 3.0 * float(np.std(x, ddof=1)) if n > 1 else math.nan
    return p, s3, float(np.mean(d))


def budget_table(out):
    """The budget table of a complete family in ``out`` (a long pandas DataFrame, SI units).

    Columns: ``output``, ``unit``, ``row`` (``group``, ``rss`` or ``all``), ``name``
    (the group; ``RSS of groups``; ``all together``), ``dispersions``, ``runs``,
    ``ok``, ``p99865_abs_dev`` (99.865th percentile of ``|x - nominal|``),
    ``three_sigma``, ``mean_dev``; the RSS rows hold the root-sum-square of the
    group rows, and ``ratio_to_rss`` (all together / RSS) on the ``all`` rows.
    """
    import pandas as pd

    from .stats import load

    out = Path(out)
    fam = json.loads((out / SUBDIR / FAMILY).read_text())
    outputs = fam["outputs"]
    data = {m["name"]: load(out / m["dir"]) for m in fam["members"]}
    nominal = data["all"].nominal
    rows = []
    for o in outputs:
        unit = data["all"].unit(o)
        x0 = nominal.get(o)
        grp = []
        for m in fam["members"]:
            dset = data[m["name"]]
            ok = dset.ok
            p, s3, mu = _stats(ok[o].to_numpy(dtype=float) if o in ok else np.array([]), x0)
            row = {"output": o, "unit": unit, "row": "all" if m["group"] is None else "group",
                   "name": "all together" if m["group"] is None else m["name"],
                   "dispersions": ", ".join(m["dispersions"] + [f"INS {k}" for k in m.get("ins_draws", [])]),
                   "runs": len(dset.runs), "ok": len(ok), "p99865_abs_dev": p, "three_sigma": s3, "mean_dev": mu}
            (grp.append(row) if m["group"] is not None else None)
            rows.append(row)
        rss = {"output": o, "unit": unit, "row": "rss", "name": "RSS of groups", "dispersions": "",
               "runs": math.nan, "ok": math.nan,
               "p99865_abs_dev": float(np.sqrt(sum(r["p99865_abs_dev"] ** 2 for r in grp))),
               "three_sigma": float(np.sqrt(sum(r["three_sigma"] ** 2 for r in grp))), "mean_dev": math.nan}
        rows.append(rss)
    df = pd.DataFrame(rows)
    df["ratio_to_rss"] = math.nan
    for o in outputs:
        a = (df["output"] == o) & (df["row"] == "all")
        r = df[(df["output"] == o) & (df["row"] == "rss")].iloc[0]
        df.loc[a, "ratio_to_rss"] = df.loc[a, "three_sigma"] / r["three_sigma"] if r["three_sigma"] > 0 else math.nan
    order = {"group": 0, "rss": 1, "all": 2}
    df["_k"] = df["row"].map(order)
    df["_o"] = df["output"].map({o: i for i, o in enumerate(outputs)})
    df = df.sort_values(["_o", "_k"], kind="stable").drop(columns=["_k", "_o"]).reset_index(drop=True)
    return df


def write_table(df, out):
    """Write the table as ``DIR/budget/table.csv`` and ``.parquet`` (atomically)."""
    from . import dataset as ds

    base = Path(out) / SUBDIR / TABLE
    ds.atomic_write(base.with_suffix(".csv"), lambda p: df.to_csv(p, index=False))
    ds.atomic_write(base.with_suffix(".parquet"), lambda p: df.to_parquet(p, index=False))


def read_table(dataset):
    """The budget table next to a dataset (the all-together member of a family), or None."""
    p = Path(dataset) / SUBDIR / f"{TABLE}.parquet"
    if not p.is_file():
        return None
    import pandas as pd

    return pd.read_parquet(p)


def format_table(df, outputs=None):
    """A plain-text view of the budget table (3 sigma and p99.865 per group, RSS, all together)."""
    lines = []
    for o in outputs or list(dict.fromkeys(df["output"])):
        t = df[df["output"] == o]
        unit = t["unit"].iloc[0]
        lines.append(f"{o} [{unit}]")
        for _, r in t.iterrows():
            ratio = f"   all/RSS {r['ratio_to_rss']:.2f}" if r["row"] == "all" and np.isfinite(r["ratio_to_rss"]) else ""
            ok = "" if r["row"] == "rss" else f"   ({int(r['ok'])}/{int(r['runs'])} ok)"
            lines.append(f"  {r['name']:<22} 3 sigma {r['three_sigma']:>12.5g}   p99.865 {r['p99865_abs_dev']:>12.5g}"
                         f"{ok}{ratio}")
    return "\n".join(lines)
