"""The insertion error budget: the campaign all together and each group of dispersions alone.

``python -m mc budget CAMPAIGN --out DIR`` (:func:`run_budget`) flies, as one
resumable family of datasets written by the campaign engine
(:func:`mc.engine.run.run_campaign`: ``--jobs``, ``--resume`` and the Dask backend as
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
(:func:`mc.inputs.navigation.ins_groups`).  ``[budget] groups = [...]`` fixes the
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

**The table** is :mod:`mc.analysis.budget`'s (:func:`mc.analysis.budget.budget_table`), written
beside the all-together dataset once every member is complete.
"""
from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np

from ..analysis.budget import FAMILY, SUBDIR, budget_table, write_table
from ..errors import InputError
from ..inputs.campaign import Campaign, budget_groups, load_campaign, parse_campaign
from ..inputs.scenario import campaign_scenario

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
    ov = {**camp.overrides, **extra}
    raw = tomllib.loads(camp.text)["scenario"] if camp.scenario_inline else tomllib.loads(camp.scenario_text)
    return campaign_scenario(raw, camp.scenario_file, camp.scenario_text, ov, camp.file), ov


def members(camp):
    """The family of a campaign: ``[(name, directory, GroupCampaign)]``, the all-together member first."""
    from ..inputs.navigation import ins_groups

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

    Parameters are those of :func:`mc.engine.run.run_campaign`; ``echo(text)``, if
    given, is called with one line as each member finishes.

    Raises
    ------
    InputError
        Bad campaign or options, or a directory of another family; nothing is created.
    CampaignInterrupted
        A member stopped; the finished parts are kept (``resume=True`` completes the family).
    """
    from .. import dataset as ds
    from ..engine import jobs as jobs_mod
    from ..engine.planning import check_out_dir, is_auto, resolve_backend, resolve_jobs
    from ..engine.run import run_campaign
    from ..inputs.sampling import METHODS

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

        from ..engine.dask import DaskSession
        from ..engine.worker import warm_kernels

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
                text = json.dumps(_family(camp, mem, outputs), indent=1)
                ds.atomic_write(fam_path, lambda p: Path(p).write_text(text))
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
