"""The campaign dataset on disk: the one reader and writer of datasets.

Schema, atomic part files, manifest, samples, time histories, reading; and what a run's output row
means as data (its status name, the reason in words, its outputs as a dict: :func:`outputs_dict`).
Every other module reads and writes datasets through this one.

Layout of a dataset directory ``DIR``::

    DIR/manifest.json            campaign text and hash, seed, versions, times, counts
    DIR/samples.parquet          every sampled input of every run, drawn up front
    DIR/runs/part-00000.parquet  chunk k = run ids [k * chunk_size, (k + 1) * chunk_size)
    DIR/runs/part-00001.parquet  ...
    DIR/trajectories/run_id=N/part-0.parquet   (optional) time histories

``pandas.read_parquet(DIR / "runs")`` (or :func:`load_dataset`) reads all parts
as one table, one row per run, columns in this order (the schema is
:func:`runs_schema`; every field's unit and description are in its metadata):

* ``run_id`` (int64), ``status`` (string, a name of ``core.params.STATUS``),
  ``reason`` (string: why the run failed; the traceback for ``exception``),
  ``status_code`` (int32);
* one float64 column per sampled input: the truth parameter's path (e.g.
  ``vehicle.stage[1].mass_flow_kg_s``), or ``knowledge.`` + path for the
  guidance's knowledge; units are the scenario's (kg, s, kg/s, m, m/s, deg);
* ``seed`` (int64): the run's sensor-noise seed;
* every output of ``core.params.OUTPUTS`` except ``status`` (float64, SI units:
  see ``manifest.json["outputs"]``).  Outputs that a failed run never reached
  are NaN; ``exception`` rows have NaN outputs.  They include, for every law,
  the errors against the guidance's target insertion state in xyz
  (``eps_rx`` .. ``eps_vz``, thesis Table 4.4), eq 3.17's ``thrust_dv``, and the
  commanded thrust range (``thrust_cmd_min``/``_max`` in N,
  ``throttle_cmd_min``/``_max`` as fractions of the rated thrust) with
  ``throttle_out_of_range`` (0/1) and ``time_out_of_range`` (s) against the
  stages' ``min_throttle``/``max_throttle``; and the margin: the propellant
  left in the stage burning at the end (``propellant_margin``, kg) and its
  delta-v at that stage's exhaust velocity (``dv_margin``, m/s).

Reading (:func:`load_dataset`) takes the finished part files and nothing else in ``runs/``.  A
directory with no part is not a dataset of 0 runs: unless its manifest plans no run at all
(``n_runs = 0``) it is refused (:class:`mc.errors.InputError`: a campaign whose first part is
not written yet, or not a dataset); a dataset with some parts missing (interrupted, running)
reads as the runs of its finished parts, and its manifest says it is incomplete.

Every file is written to a temporary name in the same directory and renamed
into place (``os.replace``), so a part file either exists complete or not at
all; an interrupted campaign keeps every finished chunk.  The temporary name
is unique per writer (pid and a random suffix), so two hosts writing into a
shared directory never write the same temporary file.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import uuid
from pathlib import Path

import numpy as np

from core.params import OUT_DTYPE, OUTPUTS, STATUS, STATUS_ERROR, TRAJ_COLUMNS

from .errors import InputError

DATASET_VERSION = 1
MANIFEST = "manifest.json"
SAMPLES = "samples.parquet"
RUNS = "runs"
TRAJ = "trajectories"
_PART_RE = re.compile(r"^part-(\d{5,})\.parquet$")

#: output columns of the runs table (all of OUTPUTS but the status code)
OUTPUT_COLUMNS = [(n, u, d) for n, u, d in OUTPUTS if n != "status"]
HEAD = [
    ("run_id", "int64", "-", "run id: 0 .. n_runs - 1"),
    ("status", "string", "-", "termination status: " + ", ".join(STATUS.values())),
    ("reason", "string", "-", "why the run ended when it is not ok (traceback text for exceptions)"),
    ("status_code", "int32", "-", "numeric status code (core.params.STATUS)"),
]


# ---- a run's output row: its status name, its reason in words, its outputs as a dict ---------------
_REASON_FMT = {
    1: "guidance did not converge at t = {t:.2f} s after {it} iterations",
    2: "last stage ran out of propellant at t = {t:.2f} s before cut-off",
    3: "vehicle fell below the ground at t = {t:.2f} s",
    4: "state became non-finite at t = {t:.2f} s",
    5: "time limit reached at t = {t:.2f} s without cut-off",
    7: ("cut off at t = {t:.2f} s on an orbit whose perigee is {p:.1f} km"
        " (below the scenario's floor): orbit not reached"),
    8: ("E guidance: its matrix F (eqs 3.27-3.30) was singular or non-finite at t = {t:.2f} s"
        " (y1 changes sign, or no burn time is left before the final time)"),
}


def reason(row):
    """A sentence saying why a run ended (from its output row, ``core.params.OUT_DTYPE``); "" for ``ok``."""
    code = int(row["status"])
    if code == 0:
        return ""
    fmt = _REASON_FMT.get(code)
    if fmt is None:
        return STATUS.get(code, "unknown")
    return fmt.format(t=float(row["t_event"]), it=int(row["iter_last"]) if code == 1 else 0,
                      p=float(row["perigee_alt"]) / 1e3)


def reasons(out):
    """:func:`reason` of every row of an output array (the same strings; columns read once): the
    ``reason`` column of the runs table."""
    codes = out["status"].tolist()
    if not any(codes):
        return [""] * len(codes)
    t = out["t_event"].tolist()
    it = out["iter_last"].tolist()
    per = (out["perigee_alt"] / 1e3).tolist()
    res = []
    for c, ti, ii, pi in zip(codes, t, it, per):
        if c == 0:
            res.append("")
        elif c in _REASON_FMT:
            res.append(_REASON_FMT[c].format(t=ti, it=int(ii), p=pi))
        else:
            res.append(STATUS.get(c, "unknown"))
    return res


def outputs_dict(row):
    """One output row as a plain dict: stable keys, SI units (see :data:`core.params.OUTPUTS`).

    ``status`` is the status name, with ``status_code`` and ``reason`` (:func:`reason`); a value
    that is not finite is ``None``; the counters (``n_updates``, ``iter_max``, ``iter_last``,
    ``cutoff_iter``, ``n_steps``) are ints.
    """
    d = {}
    for name, _, _ in OUTPUTS:
        v = row[name]
        if name == "status":
            d["status"] = STATUS[int(v)]
            d["status_code"] = int(v)
            d["reason"] = reason(row)
        else:
            v = float(v)
            d[name] = v if math.isfinite(v) else None
    for k in ("n_updates", "iter_max", "iter_last", "cutoff_iter", "n_steps"):
        if d[k] is not None:
            d[k] = int(d[k])
    return d


def failed_rows(n, status=None):
    """Output rows of ``n`` runs that produced no outputs: every value NaN, ``status`` (default ``exception``)."""
    out = np.zeros(n, dtype=OUT_DTYPE)
    for name in OUT_DTYPE.names:
        if name != "status":
            out[name] = np.nan
    out["status"] = STATUS_ERROR if status is None else status
    return out


def status_counts(codes):
    """``{status code: runs}`` of an array of status codes (what the engine keeps of a part)."""
    c, n = np.unique(np.asarray(codes, dtype=np.int64), return_counts=True)
    return {int(a): int(b) for a, b in zip(c, n)}


def status_totals(counts_by_part):
    """``{status name: runs}`` (every name of ``core.params.STATUS``) summed over ``{part: {code: runs}}``."""
    tot = {}
    for cnt in counts_by_part.values():
        for c, n in cnt.items():
            tot[c] = tot.get(c, 0) + n
    return {s: int(tot.get(c, 0)) for c, s in STATUS.items()}


def manifest_outputs():
    """The manifest's ``outputs`` and ``status_names`` entries: every output's name, unit and description,
    and the status names by code (``core.params.OUTPUTS``, ``STATUS``)."""
    return {"outputs": [{"name": n, "unit": u, "description": d} for n, u, d in OUTPUTS],
            "status_names": {str(c): s for c, s in STATUS.items()}}


def now():
    """The time now as the manifest writes it (local ISO 8601 with its UTC offset, to the second)."""
    return _dt.datetime.now(_dt.timezone.utc).astimezone().isoformat(timespec="seconds")


def _field(name, typ, unit, desc):
    import pyarrow as pa

    t = {"int64": pa.int64(), "int32": pa.int32(), "string": pa.string(), "float64": pa.float64()}[typ]
    return pa.field(name, t, nullable=typ == "string", metadata={"unit": unit, "description": desc})


_SCHEMAS = {}


def runs_schema(inputs):
    """The pyarrow schema of the runs table for a campaign's ``inputs`` (manifest list)."""
    key = json.dumps(inputs, sort_keys=True)
    if key not in _SCHEMAS:
        _SCHEMAS[key] = _runs_schema(inputs)
    return _SCHEMAS[key]


def _runs_schema(inputs):
    import pyarrow as pa

    fields = [_field(*h) for h in HEAD]
    for inp in inputs:
        who = "guidance knowledge of" if inp["column"].startswith("knowledge.") else "true"
        fields.append(_field(inp["column"], "float64", inp["unit"],
                             f"sampled {who} {inp['path']} (dispersion {inp.get('dispersion', inp['path'])!r})"))
    fields.append(_field("seed", "int64", "-", "per-run seed of the sensor noise"))
    fields += [_field(n, "float64", u, d) for n, u, d in OUTPUT_COLUMNS]
    return pa.schema(fields, metadata={"dataset_version": str(DATASET_VERSION)})


def samples_schema(inputs):
    import pyarrow as pa

    s = runs_schema(inputs)
    keep = ["run_id"] + [i["column"] for i in inputs] + ["seed"]
    return pa.schema([s.field(n) for n in keep], metadata=s.metadata)


def samples_table(inputs, values, seeds):
    """The ``samples.parquet`` table: ``run_id`` (0 .. n - 1), one float64 column per sampled input, ``seed``."""
    import pyarrow as pa

    n = len(seeds)
    cols = [num_array(np.arange(n, dtype=np.int64), np.int64)]
    cols += [num_array(values[i["column"]]) for i in inputs]
    cols.append(num_array(seeds, np.int64))
    return pa.Table.from_arrays(cols, schema=samples_schema(inputs))


def read_samples(d, inputs):
    """``(values, seeds)`` of ``DIR/samples.parquet``: column -> float64 array, and the int64 seeds."""
    import pyarrow.parquet as pq

    t = pq.read_table(Path(d) / SAMPLES)
    values = {i["column"]: t.column(i["column"]).to_numpy() for i in inputs}
    return values, t.column("seed").to_numpy()


def num_array(x, dtype=np.float64):
    """A pyarrow array over a numpy array's buffer (no copy; keeps pandas unimported)."""
    import pyarrow as pa

    x = np.ascontiguousarray(x, dtype=dtype)
    typ = {np.dtype(np.float64): pa.float64(), np.dtype(np.int64): pa.int64(),
           np.dtype(np.int32): pa.int32()}[x.dtype]
    return pa.Array.from_buffers(typ, len(x), [None, pa.py_buffer(x)])


def str_array(strings):
    """A pyarrow string array built from its buffers (``pa.array`` would import pandas)."""
    import pyarrow as pa

    b = [s.encode() for s in strings]
    offsets = np.zeros(len(b) + 1, dtype=np.int32)
    np.cumsum([len(x) for x in b], out=offsets[1:])
    return pa.Array.from_buffers(pa.string(), len(b), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(b))])


def runs_table(inputs, run_ids, values, seeds, out, reasons):
    """Build one chunk's table.

    Parameters
    ----------
    inputs : manifest ``inputs`` list
    run_ids : int64 array (n,)
    values : dict column -> float64 array (n,), the chunk's sampled inputs
    seeds : int64 array (n,)
    out : ndarray of core.params.OUT_DTYPE (n,)
    reasons : list of str (n,)
    """
    import pyarrow as pa

    codes = out["status"].astype(np.int32)
    cols = [num_array(run_ids, np.int64),
            str_array([STATUS.get(int(c), "unknown") for c in codes]),
            str_array(reasons),
            num_array(codes, np.int32)]
    cols += [num_array(values[i["column"]]) for i in inputs]
    cols.append(num_array(seeds, np.int64))
    cols += _output_arrays(out)
    return pa.Table.from_arrays(cols, schema=runs_schema(inputs))


def _output_arrays(out):
    """The float64 output columns of an OUT_DTYPE array: one copy of the packed block, not one per field."""
    import pyarrow as pa

    names = [n for n, _, _ in OUTPUT_COLUMNS]
    dt = out.dtype
    o0 = dt.fields[names[0]][1]
    packed = all(dt.fields[n][0] == np.float64 and dt.fields[n][1] == o0 + 8 * j for j, n in enumerate(names))
    if not (packed and len(out) and out.ndim == 1 and out.flags.c_contiguous):
        return [num_array(out[n]) for n in names]
    M = np.ndarray((len(out), len(names)), np.float64, buffer=out, offset=o0, strides=(dt.itemsize, 8)).T.copy()
    f64 = pa.float64()
    return [pa.Array.from_buffers(f64, len(out), [None, pa.py_buffer(M[j])]) for j in range(len(names))]


def _tmp(path):
    """A temporary name beside ``path``, unique to this writer even among hosts sharing the directory."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:12]}")


def atomic_write(path, write):
    """Write ``path`` atomically: ``write(temporary path)`` beside it, then a rename (the file exists
    complete or not at all)."""
    path = Path(path)
    tmp = _tmp(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_all(writes):
    """Write several files as one: ``writes`` is ``[(path, write)]``; every ``write(temporary path)`` is done
    beside its file first, then all are renamed into place with Ctrl-C held (:class:`deferred_interrupts`),
    so an error or Ctrl-C leaves all the previous files or all the new ones."""
    tmps = []
    try:
        for path, write in writes:
            tmps.append((_tmp(Path(path)), Path(path)))
            write(tmps[-1][0])
        with deferred_interrupts():
            for tmp, path in tmps:
                os.replace(tmp, path)
    finally:
        for tmp, _ in tmps:
            if tmp.exists():
                tmp.unlink()


#: Parquet options of every file: statistics only where they help filtering; no dictionaries
#: (floats, a few short strings)
PARQUET_OPTIONS = dict(compression="snappy", use_dictionary=False, write_statistics=["run_id", "status_code"])


def write_table(table, path):
    """Write a pyarrow table to Parquet atomically (temporary file in the same directory, rename)."""
    import pyarrow.parquet as pq

    atomic_write(path, lambda t: pq.write_table(table, t, **PARQUET_OPTIONS))


class PartWriter:
    """A Parquet file opened before its rows exist; :meth:`finish` writes them and renames it into place.

    Opening the writer (schema, metadata, file) is half the cost of writing a
    part; the engine opens the next part's writer while the kernel flies.  The
    file is the same, byte for byte, as :func:`write_table`'s: the same
    temporary name, options and rename.
    """

    def __init__(self, path, schema):
        import pyarrow.parquet as pq

        self.path = Path(path)
        self.tmp = _tmp(self.path)
        self._writer = pq.ParquetWriter(self.tmp, schema, **PARQUET_OPTIONS)

    def finish(self, table):
        try:
            self._writer.write_table(table)
            self._writer.close()
            os.replace(self.tmp, self.path)
        finally:
            if self.tmp.exists():
                self.tmp.unlink()

    def discard(self):
        """Close and delete the temporary file (nothing is renamed into place)."""
        try:
            self._writer.close()
        finally:
            if self.tmp.exists():
                self.tmp.unlink()


def part_path(d, k):
    return Path(d) / RUNS / f"part-{k:05d}.parquet"


def part_status_counts(d, k):
    """``{status code: runs}`` of part ``k`` of dataset ``d``, read back from its file."""
    import pyarrow.parquet as pq

    t = pq.read_table(part_path(d, k), columns=["status_code"])
    return status_counts(t.column(0).combine_chunks().to_numpy(zero_copy_only=False))


def done_chunks(d):
    """Chunk numbers whose part file exists (complete by construction: parts appear by rename)."""
    p = Path(d) / RUNS
    if not p.is_dir():
        return set()
    out = set()
    for f in p.iterdir():
        m = _PART_RE.match(f.name)
        if m:
            out.add(int(m.group(1)))
    return out


def remove_temporaries(d):
    """Delete temporary files left by a killed writer, and probe files of an interrupted Dask client.

    Neither ever counts as results (pyarrow and pandas skip names that start with a dot).
    """
    for sub in (Path(d), Path(d) / RUNS):
        if sub.is_dir():
            for f in sub.iterdir():
                if f.name.startswith(".") and (".tmp-" in f.name or f.name.startswith(".mc-probe-")) and f.is_file():
                    f.unlink(missing_ok=True)
    t = Path(d) / TRAJ
    if t.is_dir():
        for f in t.rglob(".*.tmp-*"):
            f.unlink(missing_ok=True)


def write_manifest(d, man):
    """Write ``manifest.json`` atomically."""
    text = json.dumps(man, indent=1, allow_nan=False, default=_json_default)
    atomic_write(Path(d) / MANIFEST, lambda t: Path(t).write_text(text + "\n"))


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


class DatasetError(InputError, ValueError):
    """A damaged dataset (a file hand-edited, truncated or overwritten): one line naming the file, what is
    wrong and whether ``--resume`` can repair it (``mc`` exits with status 2).  A ValueError too, as the
    JSON error a damaged manifest used to raise (code that catches ``(OSError, ValueError)`` still does)."""


#: what the message of a damaged manifest says: resume compares the campaign with it, so it cannot
NO_REPAIR = ("--resume cannot repair it (the manifest is the dataset's identity): restore it, or fly the "
             "campaign again into a new directory")


def _kind(v):
    return {dict: "object", list: "array", str: "string", bool: "boolean", int: "number", float: "number",
            type(None): "null"}.get(type(v), type(v).__name__)


def read_manifest(d):
    """``DIR/manifest.json`` as a dict; a file that is unreadable, not JSON or not an object is a
    :class:`DatasetError` (one line, saying that ``--resume`` cannot repair it).  A missing one raises
    FileNotFoundError, as it always did (whether a directory holds a dataset is the caller's question)."""
    p = Path(d) / MANIFEST
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise
    except IsADirectoryError:
        raise DatasetError(p, "", f"is a directory, not the dataset's manifest; {NO_REPAIR}") from None
    except OSError as e:
        raise DatasetError(p, "", f"cannot be read ({e.strerror or e})") from None
    try:
        man = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        raise DatasetError(p, "", f"is not valid JSON ({e}); {NO_REPAIR}") from None
    if not isinstance(man, dict):
        raise DatasetError(p, "", f"holds a JSON {_kind(man)}, not the manifest's object; {NO_REPAIR}")
    return man


def _count(low):
    return lambda v: None if isinstance(v, int) and not isinstance(v, bool) and v >= low else \
        f"must be an integer >= {low}, got {_kind(v)} {str(v)[:40]}"


def _inputs_ok(v):
    if not isinstance(v, list):
        return f"must be an array of the sampled inputs, got {_kind(v)}"
    for i, x in enumerate(v):
        if not (isinstance(x, dict) and isinstance(x.get("column"), str) and isinstance(x.get("path"), str)):
            return f"entry {i} is not an input (an object with \"column\" and \"path\")"
    return None


def _text_ok(v):
    return None if isinstance(v, str) else f"must be a string, got {_kind(v)}"


#: what a dataset's manifest holds for its readers: key -> check (an error text or None)
MANIFEST_CHECKS = {"n_runs": _count(0), "chunk_size": _count(1), "inputs": _inputs_ok, "seed": _count(0),
                   "campaign_file": _text_ok, "campaign_text": _text_ok, "scenario_file": _text_ok,
                   "scenario_text": _text_ok}
#: what every reader needs (the report, rerun, resume)
MANIFEST_KEYS = ("n_runs", "chunk_size", "inputs")


def check_manifest(d, man, keys=MANIFEST_KEYS):
    """Check that a manifest (:func:`read_manifest`) holds ``keys`` with their types; return it.

    A missing or mistyped key is a :class:`DatasetError` naming ``DIR/manifest.json`` and the key.
    """
    p = Path(d) / MANIFEST
    for k in keys:
        if k not in man:
            raise DatasetError(p, k, f"missing (every dataset's manifest has it); {NO_REPAIR}")
        why = MANIFEST_CHECKS[k](man[k])
        if why:
            raise DatasetError(p, k, f"{why}; {NO_REPAIR}")
    return man


def resume_command(d, man):
    """The command that finishes (or repairs the parts of) dataset ``d``, from its manifest."""
    camp = man.get("campaign_file") if isinstance(man.get("campaign_file"), str) else "CAMPAIGN.toml"
    if man.get("kind") == "optimal-reach":
        return f"mc reach {camp} --out {d} --resume"
    if man.get("budget_group") is not None:
        return f"mc budget {camp} --out DIR --resume (DIR holding {d})"
    return f"mc run {camp} --out {d} --resume"


def _first_line(e):
    return next((ln.strip() for ln in str(e).splitlines() if ln.strip()), type(e).__name__)


def part_problem(f, rows=None, names=None):
    """Why the file ``f`` is not a readable part (footer, row count, columns), or None: cheap (its footer)."""
    import pyarrow.parquet as pq

    try:
        md = pq.read_metadata(f)
    except Exception as e:  # pyarrow.ArrowInvalid (not Parquet, truncated), OSError
        return f"is not a readable Parquet file ({_first_line(e)})"
    if rows is not None and md.num_rows != rows:
        return f"holds {md.num_rows} rows, its part has {rows} runs"
    if names is not None and list(md.schema.to_arrow_schema().names) != list(names):
        return "does not have the dataset's columns"
    return None


def damaged_parts(d, n_chunks, rows_of, names):
    """``{k: problem}`` of the part files of ``d`` (chunks ``< n_chunks``) that are not readable parts with
    ``rows_of(k)`` rows and the columns ``names`` (hand-damaged: the engine writes parts whole)."""
    bad = {}
    for k in sorted(done_chunks(d)):
        if k < n_chunks:
            why = part_problem(part_path(d, k), rows_of(k), names)
            if why:
                bad[k] = why
    return bad


def _damaged_part(d, files, e):
    """The :class:`DatasetError` of the first part among ``files`` that cannot be read (else ``e`` re-raised)."""
    import pyarrow.parquet as pq

    man = {}
    try:
        man = read_manifest(d) if (Path(d) / MANIFEST).is_file() else {}
    except DatasetError:
        pass
    for f in files:
        why = part_problem(f)
        if why is None:
            try:
                pq.read_table(f)
            except Exception as ex:
                why = f"cannot be read ({_first_line(ex)})"
        if why:
            fix = (f"`{resume_command(d, man)}` flies its runs again" if man
                   else "the dataset has no manifest.json, so --resume cannot repair it: remove the file")
            return DatasetError(f, "", f"{why}; {fix}")
    return None


class DamagedPartWarning(UserWarning):
    """A resume found a damaged part file: it is flown again."""


def trajectory_path(d, run_id):
    """Where a dataset ``d`` stores run ``run_id``'s time history: ``DIR/trajectories/run_id=N/part-0.parquet``."""
    return Path(d) / TRAJ / f"run_id={int(run_id)}" / "part-0.parquet"


def trajectory_table(traj, run_id=None):
    """A pyarrow table of one time history: the columns of ``core.params.TRAJ_COLUMNS`` (float64, each
    field's unit in its metadata).

    With ``run_id`` (a standalone file: ``mc simulate --trajectory``, ``mc rerun --trajectory``) an
    int64 ``run_id`` column comes first and the units are also in the schema metadata (``unit.t``,
    ``unit.x``, ...); without it (a dataset's ``trajectories/run_id=N/``, whose directory names the
    run) the table is the time history alone.
    """
    import pyarrow as pa

    fields = [pa.field(n, pa.float64(), nullable=False, metadata={"unit": u}) for n, u in TRAJ_COLUMNS]
    cols = [num_array(traj[:, j]) for j in range(len(fields))]
    if run_id is None:
        return pa.Table.from_arrays(cols, schema=pa.schema(fields))
    fields.insert(0, pa.field("run_id", pa.int64(), nullable=False, metadata={"unit": "-"}))
    cols.insert(0, num_array(np.full(traj.shape[0], int(run_id), dtype=np.int64), np.int64))
    return pa.Table.from_arrays(cols, schema=pa.schema(fields, metadata={f"unit.{n}": u for n, u in TRAJ_COLUMNS}))


def write_trajectory(traj, path, run_id=None):
    """Write one run's time history to the Parquet file ``path`` atomically (the one writer of time histories).

    Parameters
    ----------
    traj : ndarray (n, len(TRAJ_COLUMNS))
        The time history (:func:`core.flight.simulate_one` with ``trajectory=True``).
    path : path
        The file; its directory is created if missing.  A dataset's: :func:`trajectory_path`.
    run_id : int, optional
        Given for a standalone file (see :func:`trajectory_table`).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_table(trajectory_table(traj, run_id), path)


def part_files(d):
    """The finished part files of dataset ``d`` (``runs/part-NNNNN.parquet``), in part order."""
    p = Path(d) / RUNS
    if not p.is_dir():
        return []
    parts = [(int(m.group(1)), f) for f in p.iterdir() if (m := _PART_RE.match(f.name))]
    return [f for _, f in sorted(parts)]


def load_dataset(d, columns=None):
    """Read a campaign dataset's runs table as one :class:`pandas.DataFrame`, sorted by ``run_id``.

    The one reader of runs tables (the statistics, the report and the notebook read through it).
    It reads the finished part files (``runs/part-NNNNN.parquet``, nothing else in ``runs/``): an
    interrupted or running campaign gives the runs of its finished parts (the manifest's
    ``complete`` and ``n_runs`` say how many are missing; the report says so too).

    Parameters
    ----------
    d : path of the dataset directory (``--out DIR``)
    columns : list of str, optional
        Read only these columns.

    Returns
    -------
    pandas.DataFrame
        One row per run.  A dataset of no run at all (its manifest plans ``n_runs = 0``) gives an
        empty table with the columns of its schema.

    Raises
    ------
    FileNotFoundError
        ``d`` is not a directory.
    mc.errors.InputError
        ``d`` holds no finished part: not a dataset (no ``manifest.json``, no ``runs/``), or a
        campaign whose first part is not written yet (its manifest plans runs): an empty ``runs/``
        is not a dataset of 0 runs.
    """
    import pyarrow.parquet as pq

    d = Path(d)
    if not d.is_dir():
        raise FileNotFoundError(f"dataset directory {str(d)!r} does not exist")
    parts = part_files(d)
    if not parts:
        man = check_manifest(d, read_manifest(d), ("n_runs",)) if (d / MANIFEST).is_file() else None
        if man is None:
            raise InputError(str(d), "", f"holds no campaign dataset (no {MANIFEST}, no {RUNS}/part-*.parquet)")
        if man.get("n_runs") != 0:
            raise InputError(str(d), "", f"no run is written yet: {RUNS}/ holds no part of the "
                                         f"{man.get('n_runs')} runs planned (an interrupted or running campaign: "
                                         "the same command with --resume finishes it)")
        t = runs_schema(man.get("inputs") or []).empty_table()
        return (t.select(columns) if columns else t).to_pandas()
    try:
        df = pq.ParquetDataset(parts).read(columns=columns, use_pandas_metadata=True).to_pandas()
    except Exception as e:  # a damaged part: say which one, and how to repair it
        err = _damaged_part(d, parts, e)
        if err is None:
            raise
        raise err from None
    if "run_id" in df:
        df = df.sort_values("run_id", kind="stable").reset_index(drop=True)
    return df


def load_trajectories(d, run_ids=None):
    """Read stored time histories as one DataFrame (``run_id`` int64 first, then TRAJ_COLUMNS)."""
    import pandas as pd
    import pyarrow.parquet as pq

    base = Path(d) / TRAJ
    if run_ids is None:
        dirs = sorted(base.glob("run_id=*"), key=lambda q: int(q.name.split("=")[1])) if base.is_dir() else []
    else:
        dirs = [base / f"run_id={int(i)}" for i in run_ids]
    frames = []
    for q in dirs:
        f = q / "part-0.parquet"
        if not f.exists():
            raise FileNotFoundError(f"no stored time history for {q.name}")
        t = pq.read_table(f).to_pandas()
        t.insert(0, "run_id", np.int64(int(q.name.split("=")[1])))
        frames.append(t)
    cols = ["run_id"] + [n for n, _ in TRAJ_COLUMNS]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=cols)


def trajectory_ids(d):
    """The run ids of dataset ``d`` that have a stored time history (sorted int64 array; empty if none).

    Read from the directory names (``trajectories/run_id=N/part-0.parquet``), not the files.
    """
    base = Path(d) / TRAJ
    if not base.is_dir():
        return np.zeros(0, dtype=np.int64)
    ids = []
    with os.scandir(base) as it:
        for e in it:
            if e.name.startswith("run_id=") and e.is_dir():
                try:
                    ids.append(int(e.name[7:]))
                except ValueError:
                    continue
    return np.array(sorted(ids), dtype=np.int64)


def read_trajectory_columns(d, run_ids, columns=("t", "x", "y", "z", "vx", "vy", "vz", "altitude", "q")):
    """Some columns of several stored time histories, as numpy arrays (for a trajectory bundle).

    Parameters
    ----------
    d : path of the dataset directory
    run_ids : sequence of int
        Runs whose time history is stored (:func:`trajectory_ids`).
    columns : sequence of str
        Names of ``core.params.TRAJ_COLUMNS`` (SI units: s, m, m/s, kg, rad, Pa, N).

    Returns
    -------
    dict
        ``{run_id: float64 array (rows, len(columns))}``, each run's rows in time order, in the
        order of ``run_ids``.

    Notes
    -----
    Each file is read by ``pyarrow.parquet.ParquetFile(...).read`` on this thread: about 0.4 ms a
    file of the thesis campaign (``every = 10``), half what ``read_table`` or a
    ``pyarrow.dataset`` scan of the same files costs, and no thread pool in a forked process.
    """
    import pyarrow.parquet as pq

    cols = list(columns)
    out = {}
    for i in run_ids:
        t = pq.ParquetFile(trajectory_path(d, i)).read(columns=cols, use_threads=False)
        out[int(i)] = (np.column_stack([t.column(j).to_numpy() for j in range(len(cols))]) if t.num_rows
                       else np.zeros((0, len(cols))))
    return out


def read_run(d, run_id, chunk_size):
    """The stored row of one run (dict), read from its part file only."""
    import pyarrow.parquet as pq

    f = part_path(d, int(run_id) // int(chunk_size))
    if not f.exists():
        return None
    try:
        t = pq.read_table(f)
    except Exception as e:
        raise _damaged_part(d, [f], e) or e from None
    ids = t.column("run_id").to_numpy()
    i = np.nonzero(ids == int(run_id))[0]
    if not len(i):
        return None
    return {k: v[0] for k, v in t.slice(int(i[0]), 1).to_pydict().items()}


# ---- output locations: checked up front, written whole ----------------------------------------------
def _nearest_existing(p):
    p = Path(os.path.abspath(p))
    while not _exists(p):
        p = p.parent
    return p


def _name_max(p):
    try:
        return os.pathconf(p, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return 255


def check_names(path, key="--out"):
    """Refuse (:class:`InputError`) a path with a name longer than its filesystem allows (``NAME_MAX``,
    255 bytes on Linux) or longer than ``PATH_MAX`` in all: checked first, as such a path cannot even be
    looked at (``stat`` fails with ENAMETOOLONG)."""
    full = os.path.abspath(path)
    if len(os.fsencode(full)) >= 4096:
        raise InputError("command line", key, f"{str(path)[:60]!r}... is {len(os.fsencode(full))} bytes long: "
                                              "longer than a path may be (4096)")
    p = Path(full)
    lim = 255
    for part in p.parts:
        if len(os.fsencode(part)) > 255:  # before anything looks at the path (stat would fail)
            break
    else:
        lim = _name_max(_nearest_existing(p))
    for part in p.parts:
        n = len(os.fsencode(part))
        if n > lim:
            raise InputError("command line", key, f"{str(path)[:40]!r}...: a name of {n} bytes ({part[:16]}...) is "
                                                  f"longer than the {lim} the filesystem allows")


def _exists(p):
    """``Path.exists`` that says False for a path the OS cannot look at (a name too long, ...)."""
    try:
        return os.path.lexists(p)
    except (OSError, ValueError):
        return False


def check_creatable(path, key="--out", what="directory"):
    """Refuse (:class:`InputError`, before anything is written) an output ``path`` that cannot be created.

    Every name in it must fit the filesystem (``NAME_MAX``, 255 on Linux), its nearest existing
    ancestor must be a writable directory, and that directory must accept a new entry: a
    directory made and removed at once there (``/proc`` and ``/sys`` pass the permission test but
    refuse it).  ``what`` (``"directory"`` or ``"file"``) words the message.
    """
    path = Path(path)
    check_names(path, key)
    anc = _nearest_existing(path)
    if not anc.is_dir():
        raise InputError("command line", key, f"cannot create {str(path)!r}: {str(anc)!r} is not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise InputError("command line", key, f"cannot create {str(path)!r}: {str(anc)!r} is not writable")
    probe = anc / f".mc-can-create-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        os.mkdir(probe)
    except OSError as e:
        raise InputError("command line", key, f"cannot create {str(path)!r}: {str(anc)!r} accepts no new "
                                              f"{what} ({e.strerror or e})") from None
    os.rmdir(probe)
    return anc


def check_writable_file(path, key):
    """Refuse (:class:`InputError`) an output file that cannot be written: an existing directory, a
    missing or unwritable directory, a name too long, a filesystem that accepts no new file."""
    p = Path(path)
    check_names(p, key)
    if p.is_dir():
        raise InputError("command line", key, f"{str(p)!r} is a directory; give a file name (e.g. {str(p / 'x.parquet')!r})")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("command line", key, f"{str(parent)!r} is not a directory" if parent.exists()
                         else f"directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError("command line", key, f"directory {str(parent)!r} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError("command line", key, f"{str(p)!r} exists and is not writable")
    check_creatable(p, key, "file")


def _take_sigint(handler):
    """Install ``handler`` for SIGINT and return the handler it replaces, or None (and install
    nothing) outside the main thread (where Python runs no signal handler) or where SIGINT is
    ignored (it stays ignored)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    old = signal.getsignal(signal.SIGINT)
    if old in (signal.SIG_IGN, None):
        return None
    signal.signal(signal.SIGINT, handler)
    return old


class deferred_interrupts:
    """Hold Ctrl-C (SIGINT) for the ``with`` block (a rename that must not stop half-way), then raise it.

    Only in the main thread (where Python runs signal handlers); a SIGINT already ignored stays ignored.
    ``self.hit`` is True if one arrived.
    """

    def __init__(self):
        self.hit = False
        self._old = None

    def __enter__(self):
        self._old = _take_sigint(self._handler)
        return self

    def _handler(self, signum, frame):
        self.hit = True

    def __exit__(self, et, ev, tb):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        if self.hit and et is None:
            raise KeyboardInterrupt
        return False


class Interrupted(KeyboardInterrupt):
    """Ctrl-C while an output directory was built (:func:`atomic_directory`); ``committed``: whether the new
    output was already in place (it arrived during the rename)."""

    def __init__(self, out, committed):
        super().__init__(str(out))
        self.out = out
        self.committed = committed


class _InterruptGuard:
    """Ctrl-C while an output is built: raised at once as usual, and remembered (code that swallows a
    KeyboardInterrupt cannot make the build look complete); while ``holding``, only remembered."""

    def __init__(self):
        self.hit = False  # a Ctrl-C while building
        self.held = False  # a Ctrl-C while holding (the rename)
        self.holding = False
        self._old = None

    def __enter__(self):
        self._old = _take_sigint(self._handler)
        return self

    def _handler(self, signum, frame):
        if self.holding:
            self.held = True
            return
        self.hit = True
        raise KeyboardInterrupt

    def restore(self):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None


def _rename_exchange(a, b):
    """Swap two paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where it is not available."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd, exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: this filesystem cannot; fall back to two renames
        return False
    raise OSError(err, os.strerror(err), str(b))


_TMP_DIR_RE = re.compile(r"^\.(?P<name>.*)\.(?:tmp|old)-(?P<pid>\d+)-[A-Za-z0-9_]+$")


def _remove_stale(base, name):
    """Temporary directories of ``name`` left in ``base`` by a process that no longer runs (killed)."""
    import shutil

    for f in base.glob(f".{name[:40]}.*-*"):
        m = _TMP_DIR_RE.match(f.name)
        if m and f.is_dir() and int(m.group("pid")) != os.getpid():
            try:
                os.kill(int(m.group("pid")), 0)
            except ProcessLookupError:
                shutil.rmtree(f, ignore_errors=True)
            except OSError:
                pass


class atomic_directory:
    """Build an output directory whole: ``with atomic_directory(out) as tmp:`` writes into ``tmp``, a
    temporary directory beside ``out``, which replaces ``out`` in one rename when the block ends.

    An exception or Ctrl-C in the block leaves ``out`` as it was (a previous output, or nothing) and
    removes ``tmp``; a Ctrl-C that some code swallowed still counts (the rename does not happen).  An
    existing ``out`` is exchanged with the new one (``renameat2(RENAME_EXCHANGE)``, else two renames)
    and removed.  Ctrl-C during the rename is held until it is done.  Missing parents of ``out`` are
    created only then.  An interruption raises :class:`Interrupted` (a KeyboardInterrupt) saying
    whether the new output was already in place.
    """

    def __init__(self, out):
        self.out = Path(out)
        self.tmp = None

    def __enter__(self):
        import tempfile

        base = _nearest_existing(self.out.parent)
        _remove_stale(base, self.out.name)
        self.guard = _InterruptGuard().__enter__()
        try:
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.out.name[:40]}.tmp-{os.getpid()}-", dir=base))
        except BaseException:
            self.guard.restore()
            raise
        return self.tmp

    def __exit__(self, et, ev, tb):
        import shutil

        g = self.guard
        g.holding = True  # from here on a Ctrl-C is only remembered
        committed = False
        try:
            if et is None and not g.hit:
                self.out.parent.mkdir(parents=True, exist_ok=True)
                old = self._swap()
                committed = True
                if old is not None:
                    shutil.rmtree(old, ignore_errors=True)
        finally:
            if not committed:
                shutil.rmtree(self.tmp, ignore_errors=True)
            g.restore()
        if et is not None and not issubclass(et, KeyboardInterrupt):
            return False  # the exception goes on
        if et is not None or g.hit or g.held:
            if isinstance(ev, Interrupted):
                return False
            raise Interrupted(self.out, committed) from None
        return False

    def _swap(self):
        """Put ``tmp`` at ``out``; return the path now holding the previous ``out`` (to remove), or None."""
        out, tmp = self.out, self.tmp
        if not os.path.lexists(out):
            try:
                os.rename(tmp, out)
                return None
            except OSError:
                if not os.path.lexists(out):
                    raise
        if out.is_dir() and not out.is_symlink():
            if not any(out.iterdir()):
                os.rename(tmp, out)  # replaces an empty directory
                return None
            if _rename_exchange(tmp, out):
                return tmp
        old = tmp.with_name(tmp.name.replace(".tmp-", ".old-", 1))
        os.rename(out, old)
        os.rename(tmp, out)
        return old
