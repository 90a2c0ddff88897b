"""How the flight-style IGM's insertion errors grow with accelerometer quality.

Runs campaigns/flight-igm-sensor-errors.toml (the thesis dispersions plus
accelerometer errors) once per sensor grade, with the same seed, so every grade
sees the same vehicles and release states; prints failures and percentiles of
the insertion errors per grade.

Usage: python bench/sensor_grades.py [--runs N] [--jobs N] [--out DIR]
"""
import argparse
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mc.inputs.campaign import parse_campaign  # noqa: E402
from mc.engine.run import run_campaign  # noqa: E402
from mc.dataset import load_dataset  # noqa: E402

G = 9.80665
# grade: (bias 1 sigma per axis m/s^2, scale-factor 1 sigma, white noise per reading m/s^2)
GRADES = {
    "perfect": (0.0, 0.0, 0.0),
    "navigation (25 ug, 50 ppm)": (25e-6 * G, 50e-6, 10e-6 * G),
    "tactical (1 mg, 300 ppm)": (1e-3 * G, 300e-6, 0.5e-3 * G),
    "industrial MEMS (10 mg, 1000 ppm)": (10e-3 * G, 1000e-6, 5e-3 * G),
    "consumer MEMS (50 mg, 5000 ppm)": (50e-3 * G, 5000e-6, 20e-3 * G),
}
CAMPAIGN = ROOT / "campaigns" / "flight-igm-sensor-errors.toml"


def grade_text(text, bias, sf, noise):
    """The campaign text with the accelerometer dispersions and the noise override set to one grade."""
    def sub(name, dist):
        pat = re.compile(r'(name = "%s"\npath = "[^"]+"\n)distribution = \{[^}]*\}' % re.escape(name))
        out, n = pat.subn(lambda m: m.group(1) + "distribution = " + dist, text_box[0])
        assert n == 1, name
        text_box[0] = out

    text_box = [text]
    tiny = 1e-300
    for ax in "xyz":
        sub(f"acc_bias_{ax}", "{ dist = \"normal\", mean = 0.0, sigma = %r }" % max(bias, tiny))
    sub("acc_scale", "{ dist = \"normal\", mean = 0.0, sigma = %r }" % max(sf, tiny))
    # the grade's white noise is a fixed scenario value: the campaign's override
    out, n = re.subn(r'(?m)^"sensor\.noise_m_s2" = [^\n#]*', '"sensor.noise_m_s2" = %r ' % float(noise), text_box[0])
    assert n == 1, "sensor.noise_m_s2 override"
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None, help="keep the datasets here (default: a temporary directory)")
    args = ap.parse_args()
    base = CAMPAIGN.read_text()
    outroot = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="sensor-grades-"))
    print(f"flight-style IGM, thesis dispersions, {args.runs} runs per grade, same seed; datasets in {outroot}")
    print("| accelerometer grade | failed | p50 abs(eps_v) (m/s) | p99.865 abs(eps_v) (m/s) | max abs(eps_v) (m/s) "
          "| p99.865 abs(eps_rl) (m) | p99.865 abs(eps_vk) (m/s) |")
    print("|---|---|---|---|---|---|---|")
    for k, (grade, (b, sf, n)) in enumerate(GRADES.items()):
        camp = parse_campaign(grade_text(base, b, sf, n), file=str(CAMPAIGN), runs=args.runs)
        out = outroot / f"grade-{k}"
        run_campaign(camp, out, jobs=args.jobs, quiet=True)
        df = load_dataset(out)
        ok = df[df["status"] == "ok"]
        ev = np.sqrt(ok["eps_vk"] ** 2 + ok["eps_vl"] ** 2 + ok["eps_vm"] ** 2)
        failed = len(df) - len(ok)
        print(f"| {grade} | {failed} | {ev.quantile(0.5):.4f} | {ev.quantile(0.99865):.4f} | {ev.max():.4f} "
              f"| {ok['eps_rl'].abs().quantile(0.99865):.3f} | {ok['eps_vk'].abs().quantile(0.99865):.4f} |")


if __name__ == "__main__":
    main()
