"""Sub-command ``simulate`` of ``python -m mc``.

simulate FILE [--json] [--trajectory OUT.parquet]
    Fly one scenario and print its outputs: a readable summary, or (``--json``) one JSON object of
    the outputs in SI units; ``--trajectory`` writes its time history to a Parquet file.
"""
from __future__ import annotations

import json
import math

from ..errors import InputError


def _fmt_outputs(name, row, elements=False):
    """Readable summary of one run's outputs (a dict of :func:`mc.dataset.outputs_dict`), for any status.

    A value that is not finite (``None`` in the dict: no cut-off, a hyperbolic
    apogee, a run that was not flown) prints as ``-``.  ``elements``: the target is an orbit by
    its elements (a scenario of schema version 2): the orbit's errors against it are shown, and
    no errors in xyz.
    """
    d = row
    ok_cut = d["status"] in ("ok", "missed_orbit")  # cut off by the guidance: the errors are at insertion
    lines = [
        f"scenario          {name}",
        f"status            {d['status']}" + (f" ({d['reason']})" if d.get("reason") else ""),
    ]
    if all(d.get(k) is None for k in ("t_event", "final_mass", "rx")):
        # nothing was flown (invalid_input) or nothing came back (exception): no outputs to show
        return "\n".join(lines + ["outputs           - (no flight)"])
    if d.get("time_of_flight") is not None:
        lines.append(f"time of flight    {_num(d['time_of_flight'], '.3f')} s (from ignition)")
    else:
        lines.append(f"time of flight    - (no cut-off; the run ended at t = {_num(d.get('t_event'), '.3f')} s)")
    lines += [
        f"propellant used   {_num(d.get('propellant_used'), '.2f')} kg",
        f"total impulse     {_num(_scaled(d.get('total_impulse'), 1e-6), '.4f')} MN s",
        f"final mass        {_num(d.get('final_mass'), '.2f')} kg",
        "margin            " + _num(d.get("propellant_margin"), ".2f") + " kg left in the burning stage ("
        + _num(d.get("dv_margin"), ".1f") + " m/s at its exhaust velocity)",
        "insertion errors (klm frame at the insertion point):" if ok_cut else
        "errors of the final state (klm frame; not an insertion: the run ended before cut-off):",
        f"  eps_rl {_num(d.get('eps_rl'), '+.4f')} m     eps_rm {_num(d.get('eps_rm'), '+.4f')} m",
        f"  eps_vk {_num(d.get('eps_vk'), '+.5f')} m/s   eps_vl {_num(d.get('eps_vl'), '+.5f')} m/s"
        f"   eps_vm {_num(d.get('eps_vm'), '+.5f')} m/s",
        "orbit:" if ok_cut else "osculating orbit of the final state:",
        f"  a {_num(_scaled(d.get('sma'), 1e-3), '.3f')} km   e {_num(d.get('ecc'), '.3e')}"
        f"   i {_num(_deg(d.get('inc')), '.4f')} deg"
        + (f"   RAAN {_num(_deg(d.get('raan')), '.4f')} deg   argp {_num(_deg(d.get('argp')), '.4f')} deg"
           if elements else f"   (to the target plane {_num(_deg(d.get('inc_target')), '.5f')} deg)"),
        f"  perigee {_num(_scaled(d.get('perigee_alt'), 1e-3), '.3f')} km"
        f"   apogee {_num(_scaled(d.get('apogee_alt'), 1e-3), '.3f')} km",
    ]
    if elements:
        lines += [f"  against the target: a {_num(_scaled(d.get('sma_error'), 1e-3), '+.4f')} km"
                  f"   e {_num(d.get('ecc_error'), '+.2e')}   i {_num(_deg(d.get('inc_error')), '+.5f')} deg"
                  f"   RAAN {_num(_deg(d.get('node_error')), '+.5f')} deg"
                  f"   argp {_num(_deg(d.get('argp_error')), '+.5f')} deg"]
    lines += [
        f"max q             {_num(_scaled(d.get('max_q'), 1e-3), '.2f')} kPa",
        f"max acceleration  {_num(d.get('max_accel'), '.2f')} m/s^2"
        f" ({_num(_scaled(d.get('max_accel'), 1 / 9.80665), '.2f')} g)",
        f"guidance          {_num(d.get('n_updates'), 'd')} solutions, at most {_num(d.get('iter_max'), 'd')}"
        f" iterations, last Tgo {_num(d.get('tgo_last'), '.2f')} s",
    ]
    lines += _thrust_lines(d, elements)
    return "\n".join(lines)


def _num(v, fmt):
    """``v`` formatted, or ``-`` for a missing (non-finite) value."""
    return "-" if v is None else format(v, fmt)


def _scaled(v, k):
    return None if v is None else v * k


def _deg(v):
    return None if v is None else math.degrees(v)


def _thrust_lines(d, elements=False):
    """Target errors in xyz (thesis Table 4.4; not for a target by its elements), eq 3.17's cost and
    the commanded thrust range."""
    if d.get("thrust_cmd_max") is None and d.get("eps_rx") is None:
        return []
    out = "left the engine's range for " + _num(d.get("time_out_of_range"), ".2f") + " s" \
        if d.get("throttle_out_of_range") else "within the engine's range"
    xyz = [] if elements else [
        "target errors (xyz, against the guidance's insertion point):",
        "  eps_rx " + _num(d.get("eps_rx"), "+.4f") + " m   eps_ry " + _num(d.get("eps_ry"), "+.4f")
        + " m   eps_rz " + _num(d.get("eps_rz"), "+.4f") + " m",
        "  eps_vx " + _num(d.get("eps_vx"), "+.5f") + " m/s eps_vy " + _num(d.get("eps_vy"), "+.5f")
        + " m/s eps_vz " + _num(d.get("eps_vz"), "+.5f") + " m/s"]
    return xyz + [
        "int |a_T| dt      " + _num(d.get("thrust_dv"), ".1f") + " m/s (eq 3.17)",
        "commanded thrust  " + _num(None if d.get("thrust_cmd_min") is None else d["thrust_cmd_min"] / 1e3, ".2f")
        + " .. " + _num(None if d.get("thrust_cmd_max") is None else d["thrust_cmd_max"] / 1e3, ".2f")
        + " kN (throttle " + _num(d.get("throttle_cmd_min"), ".3f") + " .. " + _num(d.get("throttle_cmd_max"), ".3f")
        + " of rated), " + out,
    ]


def cmd_simulate(args):
    from ..dataset import outputs_dict, write_trajectory
    from ..engine.single import simulate_scenario
    from ..inputs.scenario import load_scenario

    sc = load_scenario(args.file)
    if args.trajectory:
        check_writable(args.trajectory)
    row, traj = simulate_scenario(sc, trajectory=bool(args.trajectory))
    if args.trajectory:
        write_trajectory(traj, args.trajectory, run_id=0)
    if args.json:
        print(json.dumps(outputs_dict(row)))
    else:
        print(_fmt_outputs(sc.name, outputs_dict(row), elements=sc.data["schema_version"] == 2))
    return 0


def check_writable(path):
    """Refuse (:class:`mc.errors.InputError`) a ``--trajectory`` file whose directory is missing or not writable."""
    import os
    from pathlib import Path

    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("command line", "--trajectory", f"directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError("command line", "--trajectory", f"directory {str(parent)!r} is not writable")


def register(sub):
    s = sub.add_parser("simulate", help="fly one scenario file and print its outputs")
    s.add_argument("file", help="scenario TOML file")
    s.add_argument("--json", action="store_true", help="print one JSON object of the outputs (SI units)")
    s.add_argument("--trajectory", metavar="OUT.parquet", help="write the time history to a Parquet file")
    s.set_defaults(func=cmd_simulate)
