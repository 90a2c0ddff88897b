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


def read_manifest(d):
    return json.loads((Path(d) / MANIFEST).read_text())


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
        man = read_manifest(d) if (d / MANIFEST).is_file() else None
        if man is None:
            raise InputError(str(d), "", f"holds no campaign dataset (no {MANIFEST}, no {RUNS}/part-*.parquet)")
        if man.get("n_runs") != 0:
            raise InputError(str(d), "", f"no run is written yet: {RUNS}/ holds no part of the "
                                         f"{man.get('n_runs')} runs planned (an interrupted or running campaign: "
                                         "the same command with --resume finishes it)")
        t = runs_schema(man.get("inputs") or []).empty_table()
        return (t.select(columns) if columns else t).to_pandas()
    df = pq.ParquetDataset(parts).read(columns=columns, use_pandas_metadata=True).to_pandas()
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
    t = pq.read_table(f)
    ids = t.column("run_id").to_numpy()
    i = np.nonzero(ids == int(run_id))[0]
    if not len(i):
        return None
    return {k: v[0] for k, v in t.slice(int(i[0]), 1).to_pydict().items()}
