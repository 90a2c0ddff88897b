"""The limits every input is held to before anything runs, each refused with its reason.

Bad input is refused at load, in one line naming the file, the key and what is wrong
(:class:`mc.errors.InputError`), never later as a traceback, a hang or an exhausted memory:

* **files** (:func:`read_text`, :func:`parse_toml`, :func:`read_toml`): a scenario or campaign file
  must be a regular file (not a directory, a device such as ``/dev/zero`` or a pipe) of at most
  :data:`MAX_FILE_BYTES`, UTF-8 text, and TOML nested at most :data:`MAX_TOML_DEPTH` tables or arrays
  deep (the deepest shipped file nests 4);
* **the flight** (:func:`check_flight`, called by the validation of every schema version,
  :func:`mc.inputs.scenario.validate` and :func:`mc.inputs.launcher.validate`): the RK4 step
  ``simulation.step_s`` between a floor and a ceiling relative to the flight it integrates -- at most
  :data:`MAX_STEPS_PER_RUN` steps over ``simulation.max_time_s`` plus ``release.drop_s`` (none for a pad
  launch; one run's kernel time stays below about half a second: a run of 1e-300 s steps would never end, and a
  compiled kernel cannot be interrupted), and at least :data:`MIN_STEPS_PER_RUN` steps over
  ``simulation.max_time_s`` (a longer step does not resolve the flight); the guidance cycle
  (``guidance.update_period_s``, and E guidance's own) at most :data:`MAX_GUIDANCE_CYCLES_PER_RUN`
  cycles over the time limit (each cycle ends a step and solves the guidance);
* **designs** (:func:`check_runs`, :func:`check_levels`): a campaign's run count is computed
  exactly (no int64 wrap-around) and refused when its sample table -- every input of every run
  is drawn up front -- would not fit in :data:`SAMPLE_MEMORY_FRACTION` of the memory available
  now; a grid dimension has at most :data:`MAX_GRID_LEVELS` levels (each is stored in the
  manifest) and a Morris design at most :data:`MAX_MORRIS_LEVELS` levels.

The numbers are stated here and nowhere else; ``docs/file-reference.md`` quotes them.
"""
from __future__ import annotations

import math
import os
import stat
import tomllib
from pathlib import Path

from ..errors import InputError

#: largest scenario or campaign file read (bytes); the shipped ones are 2-6 kB
MAX_FILE_BYTES = 4 * 1024 * 1024
#: deepest nesting of tables and arrays in a scenario or campaign file (the shipped files: 4)
MAX_TOML_DEPTH = 32
#: most RK4 steps one run may take, (max_time_s + drop_s) / step_s: about 0.5 s of kernel time at the
#: measured 0.34-0.46 us per step (the shipped scenarios take 5,000; step_s = 1 ms at 1000 s is allowed)
MAX_STEPS_PER_RUN = 1_000_000
#: fewest RK4 steps over simulation.max_time_s (a step longer than a hundredth of the time limit does not
#: resolve the flight)
MIN_STEPS_PER_RUN = 100
#: most guidance cycles one run may take, max_time_s / update_period_s (0.6-9 us each: PEG's are dearest)
MAX_GUIDANCE_CYCLES_PER_RUN = 100_000
#: the sample table (every input of every run, drawn up front) may use this fraction of the memory
#: available when the campaign loads
SAMPLE_MEMORY_FRACTION = 0.5
#: levels of one grid dimension (each is stored twice in the manifest)
MAX_GRID_LEVELS = 100_000
#: levels of a Morris design (screening uses 4 to 10; SALib lays out p / 2 of them per trajectory)
MAX_MORRIS_LEVELS = 1000
#: the largest run count an int64 run id holds
INT64_MAX = 2 ** 63 - 1


# ---- files -------------------------------------------------------------------------------------
def read_text(path, file=None):
    """The text of a scenario or campaign file: a regular file, at most :data:`MAX_FILE_BYTES`, UTF-8.

    ``file`` names it in errors (default ``path``).
    """
    path = Path(path)
    file = str(path) if file is None else file
    try:
        st = os.stat(path)
    except OSError as e:
        raise InputError(file, "", f"cannot read file ({e.strerror or e})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(file, "", "is a directory, not a TOML file")
    if not stat.S_ISREG(st.st_mode):
        what = ("a character device" if stat.S_ISCHR(st.st_mode) else "a block device" if stat.S_ISBLK(st.st_mode)
                else "a pipe" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "not a regular file")
        raise InputError(file, "", f"is {what}, not a TOML file")
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(file, "", f"is {st.st_size:,} bytes: a scenario or campaign file is at most "
                                   f"{MAX_FILE_BYTES:,} bytes ({MAX_FILE_BYTES // 2 ** 20} MiB)")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)  # a file that grows (or reports no size) is still bounded
    except OSError as e:
        raise InputError(file, "", f"cannot read file ({e.strerror or e})") from None
    if len(data) > MAX_FILE_BYTES:
        raise InputError(file, "", f"is more than {MAX_FILE_BYTES:,} bytes: a scenario or campaign file is at "
                                   f"most {MAX_FILE_BYTES // 2 ** 20} MiB")
    return decode(data, file)


def decode(data, file):
    """UTF-8 text of ``data`` (bytes), or an :class:`InputError` saying where it is not."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise InputError(file, "", f"is not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}, "
                                   f"line {line}): save it as UTF-8") from None


def parse_toml(text, file):
    """Parse TOML text; its errors, and nesting deeper than :data:`MAX_TOML_DEPTH`, as :class:`InputError`."""
    if len(text) > MAX_FILE_BYTES:
        raise InputError(file, "", f"is more than {MAX_FILE_BYTES:,} characters: a scenario or campaign file is "
                                   f"at most {MAX_FILE_BYTES // 2 ** 20} MiB")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(file, "", f"not valid TOML ({e})") from None
    except RecursionError:
        raise InputError(file, "", f"nests inline tables or arrays too deeply to parse (at most "
                                   f"{MAX_TOML_DEPTH} levels)") from None
    depth, where = nesting(data)
    if depth > MAX_TOML_DEPTH:
        raise InputError(file, where, f"nests tables or arrays more than {MAX_TOML_DEPTH} deep (at most "
                                      f"{MAX_TOML_DEPTH})")
    return data


def read_toml(path, file=None):
    """``(text, data)`` of a TOML file, read (:func:`read_text`) and parsed (:func:`parse_toml`)."""
    file = str(path) if file is None else file
    text = read_text(path, file)
    return text, parse_toml(text, file)


def nesting(data):
    """``(depth, key)``: how deep tables and arrays nest in parsed TOML, and the first key that deep
    (iteratively: a structure deeper than Python's recursion limit is measured too)."""
    best, where = 0, ""
    stack = [(data, 0, "")]
    while stack:
        node, d, key = stack.pop()
        if isinstance(node, dict):
            items = node.items()
        elif isinstance(node, list):
            items = ((f"[{i}]", v) for i, v in enumerate(node))
        else:
            continue
        d += 1
        if d > best:
            best, where = d, key
            if best > MAX_TOML_DEPTH:
                break
        for k, v in items:
            if isinstance(v, (dict, list)):
                stack.append((v, d, (f"{key}{k}" if k.startswith("[") else f"{key}.{k}" if key else str(k))))
    if len(where) > 80:
        where = where[:77] + "..."
    return best, where


# ---- the flight ----------------------------------------------------------------------------------
def check_flight(file, sc):
    """The step and the guidance cycle against the flight (a validated scenario dict ``sc``); see the module."""
    sim = sc["simulation"]
    step, tmax = sim["step_s"], sim["max_time_s"]
    drop = (sc.get("release") or {}).get("drop_s", 0.0)  # a pad launch (schema version 2) has no drop
    span = tmax + drop
    steps = span / step
    if not steps <= MAX_STEPS_PER_RUN:
        over = f"simulation.max_time_s {tmax:g} s" + (f" + release.drop_s {drop:g} s" if "release" in sc else "")
        raise InputError(file, "simulation.step_s", f"{step:g} s gives {steps:.3g} steps over the flight "
                         f"({over}): at most "
                         f"{MAX_STEPS_PER_RUN:,} per run (a run must end in about half a second of kernel time), "
                         f"so step_s >= {span / MAX_STEPS_PER_RUN:.3g} s here")
    if not tmax / step >= MIN_STEPS_PER_RUN:
        raise InputError(file, "simulation.step_s", f"{step:g} s is too long for simulation.max_time_s {tmax:g} s: "
                         f"at least {MIN_STEPS_PER_RUN} steps over the time limit, so step_s <= "
                         f"{tmax / MIN_STEPS_PER_RUN:.3g} s here")
    g = sc["guidance"]
    periods = [("guidance.update_period_s", g["update_period_s"])]
    if g["law"] == "e-guidance" and "e_guidance" in g:
        periods.append(("guidance.e_guidance.update_period_s", g["e_guidance"]["update_period_s"]))
    for key, upd in periods:
        cycles = tmax / upd
        if not cycles <= MAX_GUIDANCE_CYCLES_PER_RUN:
            raise InputError(file, key, f"{upd:g} s gives {cycles:.3g} guidance cycles over simulation.max_time_s "
                             f"{tmax:g} s: at most {MAX_GUIDANCE_CYCLES_PER_RUN:,} per run, so "
                             f"{key.rsplit('.', 1)[1]} >= {tmax / MAX_GUIDANCE_CYCLES_PER_RUN:.3g} s here")


def run_steps(tmax, drop, step):
    """RK4 steps of a run over its flight (array-friendly): what :data:`MAX_STEPS_PER_RUN` bounds."""
    return (tmax + drop) / step


# ---- designs -------------------------------------------------------------------------------------
def available_memory():
    """Bytes of memory available to this process now (``MemAvailable``, within a cgroup's limit); None if unknown."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = None
    try:  # a container's limit (cgroup v2)
        lim = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if lim != "max":
            used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
            left = max(0, int(lim) - used)
            avail = left if avail is None else min(avail, left)
    except (OSError, ValueError):
        pass
    return avail


def sample_bytes(runs, dimensions, columns):
    """Peak bytes of drawing a campaign's sample table: the unit-cube points, the values, the float
    matrix the engine keeps and the table written (8 bytes each), and the seeds."""
    return int(runs) * 8 * (3 * int(dimensions) + 2 * int(columns) + 4)


def _size(b):
    for unit, k in (("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20)):
        if b >= k:
            return f"{b / k:.3g} {unit}"
    return f"{b / 1024:.3g} KiB"


def check_runs(file, key, runs, dimensions, columns, how=""):
    """Refuse a run count that overflows int64 or whose sample table would not fit in memory.

    ``runs`` is the exact count (a Python int); ``how`` says where it comes from
    (``"100000 x 100000 x 100000"``), for the message.
    """
    runs = int(runs)
    src = f" ({how})" if how else ""
    if runs > INT64_MAX:
        raise InputError(file, key, f"gives {runs:.4g} runs{src}: more than an int64 run id holds (2^63 - 1)")
    need = sample_bytes(runs, dimensions, columns)
    avail = available_memory()
    if avail is not None and need > SAMPLE_MEMORY_FRACTION * avail:
        raise InputError(file, key, f"gives {runs:,} runs{src}: drawing their inputs up front needs about "
                         f"{_size(need)}, more than {SAMPLE_MEMORY_FRACTION:.0%} of the {_size(avail)} of memory "
                         f"available; fly fewer runs (or several campaigns with other seeds)")
    return runs


def check_levels(file, key, num):
    """Refuse a grid dimension of more than :data:`MAX_GRID_LEVELS` levels (before they are laid out)."""
    if num > MAX_GRID_LEVELS:
        raise InputError(file, key, f"{num:,} levels: a grid dimension has at most {MAX_GRID_LEVELS:,} (each level "
                                    "is stored in the dataset's manifest)")
    return num
