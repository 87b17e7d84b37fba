"""The sources of a merge (:mod:`grainshear.study.merge`) read into runs: results directories, run tables
(.csv, .csv.gz, as ``grainshear export`` writes them and docs/results/*/runs hold) and folders of chunks. A
truncated, corrupt or foreign file is refused (:class:`MergeError`, naming the file by its name, never its
path); each table row's task_id is computed again from its parameters and must match.
"""

from __future__ import annotations

import glob
import gzip
import json
import math
import os
import zlib

import pandas as pd

from ..errors import ParameterError, SweepSpecError
from ..params import params_from_dict
from ..status import RunStatus
from ..sweep import layout
from ..sweep.spec import SweepSpec, prep_id_of, task_id
from ..sweep.spec import prep_params as prep_params_of
from ..sweep.store import Store, StoreError, to_json

__all__ = ["MergeError", "read_source", "source_name"]

#: the columns of a run table that are not parameters nor microstructure (the rest of load_results' columns)
_RUN_FIELDS = {
    "task_id", "geometry", "dim", "L", "sigma", "seed", "gamma_ms", "delta_ms", "censored", "converged",
    "status", "steps", "wall_seconds", "prepare_steps", "prepare_seconds", "phi_ms", "error", "version",
    "observable", "prep_id", "traceback", "packing_file", "init_file", "worker", "session", "attempts",
    "submissions", "started_at", "finished_at", "task_seconds", "cpu_seconds", "prepare_cpu_seconds",
    "prepare_status", "init_phi", "run_key", "source", "merged_at",
}  # fmt: skip
_TABLE_SUFFIXES = (".csv", ".csv.gz")
_VALUE_COLUMNS = {"shear": "gamma_ms", "riverbed": "delta_ms"}


class MergeError(ParameterError):
    """A source cannot be merged (another study, a corrupt or foreign file): nothing was written."""


def source_name(path: str) -> str:
    return os.path.basename(os.path.normpath(path)) or path


def _table_files(path: str) -> list:
    """The run-table files a source path names: itself, or the chunks of a folder (``part-*.csv.gz``)."""
    if os.path.isdir(path):
        files = sorted(glob.glob(os.path.join(path, "*.csv.gz")) + glob.glob(os.path.join(path, "*.csv")))
        if not files:
            raise MergeError(
                f"{source_name(path)}: neither a results directory (no sweep store) nor a folder of run tables"
            )
        return files
    return [path]


def _read_table(path: str) -> pd.DataFrame:
    if not os.path.isfile(path):
        raise MergeError(f"{source_name(path)}: no such file")
    if not path.endswith(_TABLE_SUFFIXES):
        raise MergeError(
            f"{source_name(path)}: not a run table (a .csv or .csv.gz that `grainshear export` writes)"
        )
    try:
        df = pd.read_csv(path, low_memory=False)
    except (OSError, EOFError, zlib.error, gzip.BadGzipFile, UnicodeDecodeError, pd.errors.ParserError,
            pd.errors.EmptyDataError) as exc:  # fmt: skip
        raise MergeError(f"{source_name(path)}: truncated or corrupt run table ({exc})") from exc
    need = {"task_id", "L", "sigma", "seed", "status"}
    missing = sorted(need - set(df.columns))
    if missing:
        raise MergeError(f"{source_name(path)}: not a grainshear run table (no column {', '.join(missing)})")
    return df


def _params_of_row(row: dict, param_cols: list, study: SweepSpec | None, where: str) -> dict:
    if param_cols:
        d = {c[len("param_") :]: _clean(row[c]) for c in param_cols}
        d = {k: v for k, v in d.items() if v is not None}
        d.update(geometry=row.get("geometry", "shear"), L=int(row["L"]), sigma=float(row["sigma"]))
        if d["geometry"] != "riverbed":
            d["dim"] = int(row.get("dim", 2))
        try:
            return params_from_dict(d).to_dict()
        except (ParameterError, TypeError) as exc:
            raise MergeError(f"{where}: a row's parameters are not valid ({exc})") from exc
    assert study is not None
    try:
        return study.build_params(int(row["L"]), float(row["sigma"])).to_dict()
    except SweepSpecError as exc:
        raise MergeError(f"{where}: {exc}") from exc


def _clean(v):
    if isinstance(v, float) and math.isnan(v):
        return None
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, float) and v.is_integer() and abs(v) < 2**53:
        return v  # kept a float: the params classes coerce where they need an int
    return v


def _table_runs(path: str, study: SweepSpec | None) -> list:
    """The runs of one run table as merge records (see :func:`read_source`)."""
    where = source_name(path)
    df = _read_table(path)
    param_cols = [c for c in df.columns if c.startswith("param_")]
    if not param_cols and study is None:
        raise MergeError(
            f"{where}: the table has no parameter columns (param_*): give the study it was made with, --study "
            "STUDY.toml"
        )
    runs = []
    built: dict = {}
    point_cols = [c for c in ("geometry", "dim", "L", "sigma") if c in df.columns] + param_cols
    for row in df.to_dict(orient="records"):
        key = tuple(_clean(row[c]) for c in point_cols)  # the rows of one point share their parameters
        if key not in built:
            params = _params_of_row(row, param_cols, study, where)
            built[key] = (params, prep_params_of(params_from_dict(params)).to_dict())
        params, pp = built[key]
        seed = int(row["seed"])
        tid = task_id(params, seed)
        if str(row["task_id"]) != tid:
            raise MergeError(
                f"{where}: run {row['task_id']} (L = {row['L']}, Sigma = {row['sigma']}, seed {seed}) was not made "
                f"with {'its parameter columns' if param_cols else 'the study ' + (study.name or study.source)}"
                " (its task id does not match them): not this study's table, or a table of another version"
            )
        runs.append(_record_from_row(row, params, pp, seed, tid, where))
    return runs


def _record_from_row(row: dict, params: dict, prep_params: dict, seed: int, tid: str, where: str) -> dict:
    geometry = params["geometry"]
    observable = _VALUE_COLUMNS.get(geometry, "value")
    try:
        status = RunStatus(str(row["status"]))
    except ValueError as exc:
        raise MergeError(f"{where}: run {tid} has an unknown status {row['status']!r}") from exc
    value = _clean(row.get(observable))
    measure = {
        k: _clean(v)
        for k, v in row.items()
        if k not in _RUN_FIELDS and not k.startswith(("param_", "init_", "plate_initial_", "plate_final_"))
    }
    init = {
        k[len("init_") :]: _clean(v) for k, v in row.items() if k.startswith("init_") and k != "init_file"
    }
    init_phi = init.pop("phi", None)
    plate = {
        name: [
            _clean(row[f"{name}_{a}"])
            for a in "xyz"
            if f"{name}_{a}" in row and _clean(row[f"{name}_{a}"]) is not None
        ]
        for name in ("plate_initial", "plate_final")
    }
    result = {
        "task_id": tid,
        "status": status.value,
        "observable": observable,
        "value": value,
        "censored": None
        if not status.has_value and status is not RunStatus.PREPARE_CAP
        else int(status.censored),
        "converged": _int_or_none(row.get("converged")),
        "steps": _int_or_none(row.get("steps")),
        "wall_seconds": _clean(row.get("wall_seconds")),
        "task_seconds": _clean(row.get("task_seconds")),
        "cpu_seconds": _clean(row.get("cpu_seconds")),
        "prepare_steps": _int_or_none(row.get("prepare_steps")),
        "prepare_seconds": _clean(row.get("prepare_seconds")),
        "phi_ms": _clean(row.get("phi_ms")),
        "plate_initial": to_json(plate["plate_initial"]),
        "plate_final": to_json(plate["plate_final"]),
        "measure": to_json(measure) if measure else None,
        "error": _str_or_none(row.get("error")),
        "traceback": _str_or_none(row.get("traceback")),
        "packing_file": None,
        "worker": None,
        "version": _str_or_none(row.get("version")),
        "attempts": _int_or_none(row.get("attempts")),
        "started_at": _clean(row.get("started_at")),
        "finished_at": _clean(row.get("finished_at")),
    }
    pid = prep_id_of(prep_params, seed)
    prep = {
        "prep_id": pid,
        "status": RunStatus.PREPARE_CAP.value if status is RunStatus.PREPARE_CAP else RunStatus.MS.value,
        "converged": 0 if status is RunStatus.PREPARE_CAP else 1,
        "steps": result["prepare_steps"],
        "wall_seconds": result["prepare_seconds"],
        "cpu_seconds": _clean(row.get("prepare_cpu_seconds")),
        "phi": init_phi,
        "measure": to_json(init) if init else None,
        "packing_file": None,
        "version": result["version"],
    }
    if status is RunStatus.FAILED and str(result["error"] or "").startswith("preparation failed"):
        prep = None
    return {"params": params, "seed": seed, "prep_id": pid, "result": result, "prep": prep}


def _int_or_none(v):
    v = _clean(v)
    return None if v is None else int(v)


def _str_or_none(v):
    v = _clean(v)
    return None if v is None else str(v)


def _directory_runs(path: str) -> list:
    """The finished runs of a results directory as merge records (its preparations with them)."""
    try:
        store = Store.open_readonly(layout.db_path(path))
    except StoreError as exc:
        raise MergeError(f"{source_name(path)}: {exc}") from exc
    with store:
        tasks = store.task_identities()
        have = store.columns("results")
        results = store.result_rows()
        preps = store.preps()
    runs = []
    for r in results:
        t = tasks.get(r["task_id"])
        if t is None:
            raise MergeError(
                f"{source_name(path)}: result {r['task_id']} has no task: not a whole sweep store"
            )
        params = json.loads(t["params"])
        result = {k: r.get(k) for k in r if k in have}
        result["packing_file"] = None  # packings are not carried over
        p = preps.get(t["prep_id"])
        prep = None
        if p is not None:
            prep = {k: p[k] for k in ("prep_id", "status", "converged", "steps", "wall_seconds", "phi",
                                      "measure", "version", "cpu_seconds") if k in p}  # fmt: skip
            prep["packing_file"] = None
        runs.append({"params": params, "seed": int(t["seed"]), "prep_id": t["prep_id"], "result": result,
                     "prep": prep})  # fmt: skip
    return runs


def read_source(path, study: SweepSpec | None = None) -> tuple[str, list]:
    """Read one merge source: a results directory, a run table, or a folder of run-table chunks.

    Returns
    -------
    (kind, runs): "directory" or "table", and one record per finished run (failed runs are left out): a dict
    with ``params`` (every model parameter), ``seed``, ``prep_id``, ``result`` (a row of the store's results
    table) and ``prep`` (its preparation's row, or None).

    Raises
    ------
    MergeError : missing, truncated, corrupt or foreign, or rows that do not match their parameters.
    """
    path = os.fspath(path)
    if os.path.isdir(path) and os.path.isfile(layout.db_path(path)):
        kind, runs = "directory", _directory_runs(path)
    else:
        kind, runs = "table", [r for f in _table_files(path) for r in _table_runs(f, study)]
    return kind, [r for r in runs if r["result"]["status"] != RunStatus.FAILED.value]
