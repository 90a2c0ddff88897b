"""Same inputs, same bits, whether the kernels were just compiled or loaded from numba's cache.

numba links a callee's code into each caller's module and also keeps the callee's own library;
which of the two copies runs depends on what the process compiled or loaded first.  With
value-changing fast-math flags (``contract``: fused multiply-add, ``arcp``: reciprocals) LLVM
optimises the two copies differently, and a PEG flight differed by 3 ulp between a process that
compiled the kernels and one that loaded them from the cache (an optimum solved in one process and
resumed in another differed in its last bits).  ``core/_jit.py`` therefore compiles with strict
IEEE arithmetic.  This test flies every law, with perfect navigation and with the INS, in a process
that compiles every kernel into an empty cache, then in one that loads them, after first calling a
few sub-kernels on their own (so their stand-alone libraries are loaded before the flight's), and
compares every output bit for bit.
"""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r'''
import sys
from pathlib import Path
root = Path(sys.argv[1]); sys.path.insert(0, str(root))
import numpy as np
if sys.argv[2] == "sub-kernels-first":
    from core.models import gravity
    from core.guidance import peg
    gravity.gravity(7.0e6, 1.0e5, 0.0, 3.986004418e14)
    peg._stumpff(0.06)
    peg._conic(3.986004418e14, 7.0e6, 0.0, 0.0, 0.0, 7.6e3, 10.0, 100.0)
from core.params import LAWS
from core.flight import simulate_batch
from mc.inputs.scenario import load_scenario
camp = root / "campaigns"
cases = []
for law in sorted(LAWS):
    path = camp / ("thesis-comparison-e-guidance.toml" if law == "e-guidance" else "thesis-mc-nominal.toml")
    for nav in ("perfect", "ins"):
        ov = {"navigation.model": nav}
        if law != "e-guidance":
            ov["guidance.law"] = law
        if nav == "ins":   # about tactical grade, every error source on
            ov.update({"navigation.alignment_tilt_mrad": 0.3, "navigation.alignment_heading_mrad": 2.0,
                       "navigation.gyro_bias_deg_h": 1.0, "navigation.angle_random_walk_deg_rt_h": 0.1,
                       "navigation.accel_bias_micro_g": 100.0, "navigation.accel_scale_factor_ppm": 100.0,
                       "navigation.accel_misalignment_mrad": 0.1, "navigation.velocity_random_walk_m_s_rt_h": 0.05,
                       "navigation.handover_position_m": 2.0, "navigation.handover_velocity_m_s": 0.075})
        cases.append((law, nav, load_scenario(path, ov).records(2, seeds=np.arange(1, 3))))
for law, nav, recs in cases:
    out = simulate_batch(recs)
    for name in out.dtype.names:
        print(law, nav, name, " ".join(float(x).hex() for x in np.asarray(out[name], dtype=float)))
'''


def _fly(cache, mode):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(ROOT), mode], env=env, capture_output=True,
                       text=True, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout.splitlines()


def test_fresh_compile_and_cache_load_fly_the_same_bits(tmp_path):
    cache = tmp_path / "numba-cache"
    fresh = _fly(cache, "flight-only")          # compiles every kernel into the empty cache
    assert any(cache.rglob("*.nbc")), "nothing was cached"
    loaded = _fly(cache, "sub-kernels-first")    # loads them, sub-kernels before the flight's
    assert len(fresh) == len(loaded) > 0
    laws = {line.split()[0] for line in fresh}
    assert laws == {"e-guidance", "igm-flight", "igm-thesis", "peg"}
    differ = [a.split()[:3] for a, b in zip(fresh, loaded) if a != b]
    assert not differ, f"{len(differ)} outputs differ between a fresh compile and the cache: {differ[:8]}"
