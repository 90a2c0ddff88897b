"""Command line: ``python -m mc COMMAND ...``.

Commands
--------
simulate FILE [--json] [--trajectory OUT.parquet]
    Fly one scenario and print its outputs.

Bad input prints one line ``error: FILE: KEY: problem`` and exits with status 2,
writing nothing.
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import sys

from .errors import InputError

#: modules that add sub-commands: each has ``register(subparsers)`` and sets ``func``
PLUGINS = ("mc.cli_campaign", "mc.cli_report", "mc.cli_compare", "mc.reach")


def _fmt_outputs(name, row):
    """Readable summary of one run's outputs (a dict)."""
    d = row
    deg = math.degrees
    lines = [
        f"scenario          {name}",
        f"status            {d['status']}" + (f" ({d['reason']})" if d.get("reason") else ""),
        f"time of flight    {d['time_of_flight']:.3f} s (from ignition)",
        f"propellant used   {d['propellant_used']:.2f} kg",
        f"total impulse     {d['total_impulse'] / 1e6:.4f} MN s",
        f"final mass        {d['final_mass']:.2f} kg",
        "margin            " + _num(d.get("propellant_margin"), ".2f") + " kg left in the burning stage ("
        + _num(d.get("dv_margin"), ".1f") + " m/s at its exhaust velocity)",
        "insertion errors (klm frame at the insertion point):",
        f"  eps_rl {d['eps_rl']:+.4f} m     eps_rm {d['eps_rm']:+.4f} m",
        f"  eps_vk {d['eps_vk']:+.5f} m/s   eps_vl {d['eps_vl']:+.5f} m/s   eps_vm {d['eps_vm']:+.5f} m/s",
        "orbit:",
        f"  a {d['sma'] / 1e3:.3f} km   e {d['ecc']:.3e}   i {deg(d['inc']):.4f} deg"
        f"   (to the target plane {deg(d['inc_target']):.5f} deg)",
        f"  perigee {d['perigee_alt'] / 1e3:.3f} km   apogee {d['apogee_alt'] / 1e3:.3f} km",
        f"max q             {d['max_q'] / 1e3:.2f} kPa",
        f"max acceleration  {d['max_accel']:.2f} m/s^2 ({d['max_accel'] / 9.80665:.2f} g)",
        f"guidance          {int(d['n_updates'])} solutions, at most {int(d['iter_max'])} iterations,"
        f" last Tgo {d['tgo_last']:.2f} s",
    ]
    lines += _thrust_lines(d)
    return "\n".join(lines)


def _num(v, fmt):
    return "-" if v is None else format(v, fmt)


def _thrust_lines(d):
    """Target errors in xyz (thesis Table 4.4), eq 3.17's cost and the commanded thrust range."""
    if d.get("thrust_cmd_max") is None and d.get("eps_rx") is None:
        return []
    out = "left the engine's range for " + _num(d.get("time_out_of_range"), ".2f") + " s" \
        if d.get("throttle_out_of_range") else "within the engine's range"
    return [
        "target errors (xyz, against the guidance's insertion point):",
        "  eps_rx " + _num(d.get("eps_rx"), "+.4f") + " m   eps_ry " + _num(d.get("eps_ry"), "+.4f")
        + " m   eps_rz " + _num(d.get("eps_rz"), "+.4f") + " m",
        "  eps_vx " + _num(d.get("eps_vx"), "+.5f") + " m/s eps_vy " + _num(d.get("eps_vy"), "+.5f")
        + " m/s eps_vz " + _num(d.get("eps_vz"), "+.5f") + " m/s",
        "int |a_T| dt      " + _num(d.get("thrust_dv"), ".1f") + " m/s (eq 3.17)",
        "commanded thrust  " + _num(None if d.get("thrust_cmd_min") is None else d["thrust_cmd_min"] / 1e3, ".2f")
        + " .. " + _num(None if d.get("thrust_cmd_max") is None else d["thrust_cmd_max"] / 1e3, ".2f")
        + " kN (throttle " + _num(d.get("throttle_cmd_min"), ".3f") + " .. " + _num(d.get("throttle_cmd_max"), ".3f")
        + " of rated), " + out,
    ]


def cmd_simulate(args):
    from .scenario import load_scenario
    from .single import outputs_dict, simulate_scenario, write_trajectory

    sc = load_scenario(args.file)
    if args.trajectory:
        _check_writable(args.trajectory)
    row, traj = simulate_scenario(sc, trajectory=bool(args.trajectory))
    if args.trajectory:
        write_trajectory(traj, args.trajectory, run_id=0)
    if args.json:
        print(json.dumps(outputs_dict(row)))
    else:
        print(_fmt_outputs(sc.name, outputs_dict(row)))
    return 0


def _check_writable(path):
    import os
    from pathlib import Path

    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("command line", "--trajectory", f"directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError("command line", "--trajectory", f"directory {str(parent)!r} is not writable")


def build_parser():
    p = argparse.ArgumentParser(prog="python -m mc", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="fly one scenario file and print its outputs")
    s.add_argument("file", help="scenario TOML file")
    s.add_argument("--json", action="store_true", help="print one JSON object of the outputs (SI units)")
    s.add_argument("--trajectory", metavar="OUT.parquet", help="write the time history to a Parquet file")
    s.set_defaults(func=cmd_simulate)
    for modname in PLUGINS:
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as e:
            if e.name != modname:
                raise
            continue
        mod.register(sub)
    return p


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args) or 0
    except InputError as e:
        print(f"error: {e.line()}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
