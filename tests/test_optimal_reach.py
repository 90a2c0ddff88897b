"""The optimum never depends on one guidance law flying (core.reference.optimal.choose_warm_start), and says
whether an orbit is within the vehicle's propellant (the last burn is not bounded by the load).

References: the IGM laws flown here with the vehicle's own load (an optimum is a lower bound on
every law's propellant: where a law reaches the orbit the optimum lands at or below it, and where
the optimum needs more than the load no law can reach); the same optimum solved directly and by
continuation from a lower target.
"""
import numpy as np
import pytest

from conftest import scenario_records

pytest.importorskip("casadi")

from core.params import CUTOFFS, LAWS, STATUS, STEERINGS  # noqa: E402
from core.flight import simulate_batch  # noqa: E402

GRID = dict(n_intervals=21, step=1.0)  # coarse: the margins tested are tens of kg


def _case(alt_km, drop):
    rec = scenario_records("thesis-comparison", rec_every=1)
    rec["tgt_r"] = rec["re"] + alt_km * 1e3
    rec["tgt_v"] = np.sqrt(rec["mu"] / rec["tgt_r"])
    rec["drop"] = drop
    return rec


def _laws_with_the_load(rec):
    """Every IGM law and form flown with the vehicle's own load: {(law, steering): output row}."""
    out = {}
    for law in ("igm-thesis", "igm-flight"):
        for steering in STEERINGS:
            r = rec.copy()
            r["law"] = LAWS[law]
            r["steering"] = STEERINGS[steering]
            if law == "igm-flight":
                r["cut_mode"] = CUTOFFS["predicted"]
            out[(law, steering)] = simulate_batch(r)[0]
    return out


def test_400_km_without_the_drop_lands_at_or_below_igm():
    from core.reference.optimal import solve_optimal

    rec = _case(400.0, 0.0)
    res = solve_optimal(rec[0], **GRID)
    assert res.converged, res.status
    assert res.within_propellant and res.propellant_margin > 10.0
    assert "within the vehicle's propellant" in res.verdict()
    assert max(abs(v) for v in res.residuals.values()) < 1e-4
    laws = _laws_with_the_load(rec)
    reached = {k: o for k, o in laws.items() if int(o["status"]) == 0}
    assert ("igm-thesis", "linear-tangent") in reached  # 216.18 s / 6335.5 kg in the independent code
    assert ("igm-thesis", "linear-angle") not in reached  # ground impact
    for k, o in reached.items():
        assert res.propellant_used <= o["propellant_used"], k
    assert res.propellant_used <= res.warm_start["propellant_used"]
    # the warm start is the law reaching the orbit with the least propellant: PEG here (6304.6 kg
    # against the tangent IGM's 6335.5 kg, docs/peg.md)
    assert res.warm_start["law"] == "peg" and res.warm_start["source"].startswith("peg (the best law")


def test_an_orbit_beyond_the_load_is_an_answer():
    """450 km with the 5 s drop: the optimum converges and needs more than the 1550 kg of stage 2;
    consistently, no law reaches it with the load."""
    from core.reference.optimal import solve_optimal

    rec = _case(450.0, 5.0)
    res = solve_optimal(rec[0], **GRID)
    assert res.converged, res.status
    assert not res.within_propellant and res.propellant_margin < -1.0
    assert res.verdict().startswith("out of the vehicle's reach: the best steering needs")
    assert res.last_stage_burned == pytest.approx(1550.0 - res.propellant_margin, rel=1e-12)
    assert max(abs(v) for v in res.residuals.values()) < 1e-4
    for k, o in _laws_with_the_load(rec).items():
        assert int(o["status"]) != 0, (k, STATUS[int(o["status"])])
    row = res.summary()
    assert row["within_propellant"] is False and row["propellant_margin"] == res.propellant_margin


@pytest.mark.slow
def test_continuation_from_a_lower_target_finds_the_same_optimum(monkeypatch):
    """With every law made to fail at the record's own target, the warm start continues from a lower
    one; the optimum it reaches is the one solved from the IGM flight directly."""
    import core.reference.optimal as opt

    grid = dict(n_intervals=21, step=1.0)
    rec = scenario_records("thesis-comparison", rec_every=1)[0]
    direct = opt.solve_optimal(rec, **grid)
    assert direct.converged
    real = opt._guidance_runs
    target = float(rec["tgt_r"])

    def no_law_at_the_target(r):
        runs = real(r)
        if float(r["tgt_r"]) != target:
            return runs
        failed = []
        for law, steering, out, traj in runs:  # as if every law ran out of propellant there
            out = out.copy()
            out["status"] = 2
            failed.append((law, steering, out, traj))
        return failed

    monkeypatch.setattr(opt, "_guidance_runs", no_law_at_the_target)
    lines = []
    warm, info = opt.choose_warm_start(rec, progress=lines.append, **grid)
    assert info["continuation"], info
    assert info["continuation"][-1] == pytest.approx(target - rec["re"])
    assert "solved" in info and lines and lines[0].startswith("continuation:")
    res = info["solved"]
    assert res.converged
    assert res.propellant_used == pytest.approx(direct.propellant_used, abs=1e-3)
    assert res.time_of_flight == pytest.approx(direct.time_of_flight, abs=1e-4)
