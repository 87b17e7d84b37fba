"""The paper's whole study at a chosen scale: the sweeps, the fits and measurements, and one report.

``reproduce(scale, out)`` runs the shipped study of each geometry (3D and 2D simple shear, the 2D riverbed)
at the scale ``smoke``, ``small`` or ``paper`` with :func:`grainshear.sweep.run_sweep` (resumable: a second
call runs only what is missing), analyses each with :func:`grainshear.analysis.fit_critical` and the
microstructure fits of :mod:`grainshear.measure.ensemble_views`, and writes ``out/report/index.html`` and
``report.md``: every figure of the paper drawn from these data, and each published number of
``paper-values.toml`` beside the measured one.

The study files are package data (``grainshear/data/studies/<geometry>-<scale>.toml``); :func:`study_path`
gives their paths, to read or to copy as templates for ``grainshear sweep``.

    out/studies/<geometry>.toml     the study files used (copies)
    out/sweeps/<geometry>/          each geometry's sweep results directory (SQLite store, packings)
    out/report/                     index.html, report.md, figures/ (PNG and PDF), tables/ (CSV, JSON)
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
import tomllib
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
import pandas as pd

from ._version import __version__
from .analysis.scaling import DEFAULT_X_MAX
from .errors import ParameterError

logger = logging.getLogger(__name__)

#: the scales of the shipped studies
SCALES = ("smoke", "small", "paper")
#: the geometries, in the paper's order (Fig. 2: 3D shear, Fig. 3: 2D shear, Fig. 4: riverbed)
GEOMETRIES = ("shear3d", "shear2d", "riverbed")
#: the section of paper-values.toml that holds each geometry's published numbers
PAPER_SECTIONS = {"shear3d": "simple_shear_3d", "shear2d": "simple_shear_2d", "riverbed": "riverbed_2d"}
#: run statuses that carry a value of the observable (the run ended at MS or was censored by a cap)
VALUE_STATUSES = ("ms", "strain_cap", "step_cap")
#: the window scan tried when none of the paper's windows (:data:`DEFAULT_X_MAX`) holds enough points
EXTENDED_X_MAX = (*DEFAULT_X_MAX, 0.5, 1.0)
#: bootstrap resamplings of the critical fit at each scale (fewer at the smoke scale, to keep it quick)
BOOTSTRAP = {"smoke": 40, "small": 200, "paper": 200}


# ----------------------------------------------------------------------------------------------------------
# package data


def _data_dir():
    return resources.files("grainshear") / "data"


def study_path(scale: str, geometry: str) -> str:
    """Path of the shipped study file of ``geometry`` at ``scale`` (package data; read or copy it).

    Parameters
    ----------
    scale : "smoke", "small" or "paper".
    geometry : "shear3d", "shear2d" or "riverbed".

    Raises
    ------
    ParameterError
        For an unknown scale or geometry.

    Examples
    --------
    >>> os.path.basename(study_path("smoke", "shear2d"))
    'shear2d-smoke.toml'
    """
    check_scale(scale)
    check_geometries([geometry])
    return os.fspath(_data_dir() / "studies" / f"{geometry}-{scale}.toml")


def load_study(scale: str, geometry: str, fast: bool = False):
    """The shipped study of ``geometry`` at ``scale`` as a checked :class:`~grainshear.sweep.SweepSpec`.

    With ``fast``, :func:`~grainshear.params.fast_settings` are added to its ``[params]`` (a key the study
    sets itself is kept); the spec's ``text`` is then the study file as run.
    """
    from .sweep import SweepSpec

    path = study_path(scale, geometry)
    if not fast:
        return SweepSpec.from_toml(path)
    with open(path, encoding="utf-8") as fh:
        text = fast_study_text(fh.read())
    return SweepSpec.from_dict(tomllib.loads(text), source=f"{path} (with fast_settings)", text=text)


def fast_study_text(text: str) -> str:
    """A study file's text with :func:`~grainshear.params.fast_settings` added to its ``[params]`` table."""
    from .params import fast_settings

    data = tomllib.loads(text)
    geometry = data.get("geometry", "shear")
    fast = fast_settings(geometry, 2 if geometry == "riverbed" else int(data.get("dim", 2)))
    given = data.get("params", {})
    lines = [f"{k} = {json.dumps(v)}" for k, v in fast.items() if k not in given]
    head = "# fast_settings added by grainshear reproduce --fast\n"
    if "[params]" in text:
        return head + text.replace("[params]", "[params]\n" + "\n".join(lines), 1)
    return head + text.rstrip("\n") + "\n\n[params]\n" + "\n".join(lines) + "\n"


def paper_values_path() -> str:
    """Path of the published numbers of Clark et al. (2018) shipped with the package (TOML)."""
    return os.fspath(_data_dir() / "paper-values.toml")


def paper_values() -> dict:
    """The published numbers of Clark et al. (2018), as printed (a dict of sections, from TOML)."""
    with open(paper_values_path(), "rb") as fh:
        return tomllib.load(fh)


def check_scale(scale) -> str:
    """``scale`` if it is one of :data:`SCALES`, else ParameterError."""
    if scale not in SCALES:
        raise ParameterError(f"scale must be one of {', '.join(SCALES)} (got {scale!r})")
    return scale


def check_geometries(geometries) -> tuple:
    """The geometries as a tuple in the paper's order, each checked against :data:`GEOMETRIES`."""
    geometries = tuple(geometries)
    if not geometries:
        raise ParameterError("at least one geometry is needed (got none)")
    for g in geometries:
        if g not in GEOMETRIES:
            raise ParameterError(f"geometry must be one of {', '.join(GEOMETRIES)} (got {g!r})")
    return tuple(g for g in GEOMETRIES if g in geometries)


def check_workers(workers) -> int | None:
    """``workers`` as an int >= 1 (or None), else ParameterError."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1 (got {workers!r})")
    return int(workers)


# ----------------------------------------------------------------------------------------------------------
# analysis of one geometry


@dataclass(frozen=True, eq=False)
class StudyAnalysis:
    """What one geometry's study gave: its runs, the per-point statistics, the critical fit and the
    microstructure fits, with every failure kept as a message.

    Attributes
    ----------
    geometry : "shear3d", "shear2d" or "riverbed".
    spec : SweepSpec, the study.
    table : DataFrame, the study's rows of the sweep's run table (:func:`grainshear.sweep.load_results`,
        pending runs included with status "pending").
    runs : DataFrame, the runs with a value: columns L, sigma, the observable (gamma_ms or delta_ms),
        censored (bool).
    value : str, the observable's column.
    points : DataFrame or None, :func:`~grainshear.analysis.ensemble_stats` of ``runs``.
    fit : FitResult or None; fit_error : str or None, why there is no fit.
    fit_note : str or None, set when the paper's windows could not be fitted and ``fit`` comes from the
        wider scan :data:`EXTENDED_X_MAX` (outside the paper's method).
    micro : dict name -> SlopeFit / JammingFit or str (the error): "stress_slope" (Eq. 8, grain-grain
        contacts), "stress_slope_boundary" (the boundary-included stress), "fabric_slope", "jamming" (simple
        shear only).
    counts : dict, runs named by the study, finished, ms, censored (strain or step cap), prepare_cap (the
        Sigma = 0 preparation never reached MS: no value), failed, pending, negative (a value below zero:
        left out of the statistics, see :func:`value_runs`).
    negative : DataFrame, those runs (L, sigma, seed, value, status).
    sessions : DataFrame or None, the sweep sessions on the study's directory (:func:`sweep_sessions`).
    run_core_seconds, prep_core_seconds : float, task time of the runs and of their preparations.
    sweep_wall_seconds : float, wall time of every sweep session on the study's directory.
    errors : tuple of str, the messages of failed runs (first few distinct ones).
    """

    geometry: str
    spec: object = field(repr=False)
    table: pd.DataFrame = field(repr=False)
    runs: pd.DataFrame = field(repr=False)
    value: str
    points: pd.DataFrame | None = field(repr=False)
    fit: object | None = field(repr=False)
    fit_error: str | None
    micro: dict = field(repr=False)
    counts: dict
    run_core_seconds: float
    prep_core_seconds: float
    sweep_wall_seconds: float
    errors: tuple = ()
    negative: pd.DataFrame = field(default=None, repr=False)
    fit_note: str | None = None
    sessions: pd.DataFrame = field(default=None, repr=False)

    @property
    def complete(self) -> bool:
        """True when every run of the study has finished (ms, censored or failed)."""
        return self.counts["pending"] == 0

    @property
    def finite_points(self) -> pd.DataFrame | None:
        """``points`` without those whose Y or its error is not finite and positive (every run censored, or
        a single completed run): the points a fit or a collapse can use."""
        if self.points is None:
            return None
        p = self.points
        y, e = p["y"].astype(float), p["y_err"].astype(float)
        return p[np.isfinite(y) & (y > 0) & np.isfinite(e) & (e > 0)].reset_index(drop=True)

    @property
    def censored_fraction(self) -> float:
        """Censored runs over runs with a value (nan when none)."""
        n = self.counts["ms"] + self.counts["censored"]
        return self.counts["censored"] / n if n else math.nan

    @property
    def max_point_censored_fraction(self) -> float:
        """The largest censored fraction of one (Sigma, L) point (nan without points)."""
        if self.points is None or self.points.empty:
            return math.nan
        return float(self.points["censored_fraction"].max())


def study_table(spec, sweep_dir) -> pd.DataFrame:
    """The rows of ``spec``'s runs in the run table of ``sweep_dir`` (a directory may hold other studies)."""
    from .sweep import load_results

    ids = {p.task_id for p in spec.statepoints()}
    if not os.path.exists(os.path.join(os.fspath(sweep_dir), "sweep.sqlite")):
        return pd.DataFrame(columns=["task_id", "L", "sigma", "status"])
    df = load_results(sweep_dir, include_pending=True, params=False)
    return df[df["task_id"].isin(ids)].reset_index(drop=True)


def value_runs(table: pd.DataFrame, value: str) -> pd.DataFrame:
    """The runs of a run table that carry a value of the observable, as the analysis takes them.

    Parameters
    ----------
    table : run table (:func:`grainshear.sweep.load_results`).
    value : "gamma_ms" or "delta_ms".

    Returns
    -------
    DataFrame with columns L (int), sigma (float), ``value`` (float), censored (bool): the runs whose status
    is one of :data:`VALUE_STATUSES` and whose value is finite (failed, pending and prepare_cap runs have
    none) and >= 0. A run can end with the plate behind where it started (gamma_ms < 0: the packing
    rearranged and the plate slid back against tau); the exponential statistics of the analysis need values
    >= 0, so such runs are left out here and counted by :func:`negative_runs`.
    """
    if table.empty or value not in table.columns:
        return pd.DataFrame(
            {
                "L": pd.Series(dtype=int),
                "sigma": pd.Series(dtype=float),
                value: pd.Series(dtype=float),
                "censored": pd.Series(dtype=bool),
            }
        )
    t = table[table["status"].isin(VALUE_STATUSES)]
    vals = pd.to_numeric(t[value], errors="coerce").to_numpy(dtype=float)
    t = t[np.isfinite(vals) & (vals >= 0)]
    return pd.DataFrame(
        {
            "L": t["L"].astype(int).to_numpy(),
            "sigma": t["sigma"].astype(float).to_numpy(),
            value: t[value].astype(float).to_numpy(),
            "censored": t["censored"].astype(bool).to_numpy(),
        }
    )


def negative_runs(table: pd.DataFrame, value: str) -> pd.DataFrame:
    """The runs with a value below zero (left out of the statistics by :func:`value_runs`): columns L,
    sigma, seed, ``value``, status."""
    if table.empty or value not in table.columns:
        return pd.DataFrame(columns=["L", "sigma", "seed", value, "status"])
    t = table[table["status"].isin(VALUE_STATUSES)]
    vals = pd.to_numeric(t[value], errors="coerce").to_numpy(dtype=float)
    return t.loc[np.isfinite(vals) & (vals < 0), ["L", "sigma", "seed", value, "status"]].reset_index(
        drop=True
    )


def _counts(table: pd.DataFrame, n_named: int) -> dict:
    status = table["status"] if "status" in table else pd.Series(dtype=str)
    c = {
        "named": int(n_named),
        "ms": int((status == "ms").sum()),
        "censored": int(status.isin(("strain_cap", "step_cap")).sum()),
        "prepare_cap": int((status == "prepare_cap").sum()),
        "failed": int((status == "failed").sum()),
    }
    c["finished"] = c["ms"] + c["censored"] + c["prepare_cap"] + c["failed"]
    c["pending"] = c["named"] - c["finished"]
    return c


def sweep_sessions(sweep_dir) -> pd.DataFrame:
    """One row per sweep session on ``sweep_dir`` (every invocation, resumed ones included): session,
    started_at, ended_at (Unix seconds), wall_seconds, n_tasks, n_skipped, n_submitted, n_threads, version,
    outcome. Empty when nothing has run there."""
    from .sweep import load_sessions

    cols = [
        "session",
        "started_at",
        "ended_at",
        "wall_seconds",
        "n_tasks",
        "n_skipped",
        "n_submitted",
        "n_threads",
        "version",
        "outcome",
    ]
    if not os.path.exists(os.path.join(os.fspath(sweep_dir), "sweep.sqlite")):
        return pd.DataFrame(columns=cols)
    s = load_sessions(sweep_dir)
    if s.empty:
        return pd.DataFrame(columns=cols)
    start = pd.to_numeric(s["started_at"], errors="coerce")
    end = pd.to_numeric(s["ended_at"], errors="coerce")
    s = s.assign(wall_seconds=(end - start).where(end.notna()))
    return s[[c for c in cols if c in s.columns]].reset_index(drop=True)


def _costs(spec, sweep_dir) -> tuple[float, float]:
    """(core-seconds of the study's Sigma = 0 preparations, wall seconds of the sweep sessions)."""
    from .sweep import load_preps

    prep_s = wall = 0.0
    if os.path.exists(os.path.join(os.fspath(sweep_dir), "sweep.sqlite")):
        preps = load_preps(sweep_dir)
        ids = {p.prep_id for p in spec.statepoints()}
        if len(preps):
            mine = preps[preps["prep_id"].isin(ids)]
            prep_s = float(pd.to_numeric(mine["task_seconds"], errors="coerce").fillna(0.0).sum())
        sessions = sweep_sessions(sweep_dir)
        if len(sessions):
            wall = float(sessions["wall_seconds"].fillna(0.0).clip(lower=0.0).sum())
    return prep_s, wall


def _micro(table: pd.DataFrame, dim: int) -> dict:
    """The microstructure fits of Sec. III B on the MS runs of a simple-shear table."""
    from .measure.ensemble_views import jamming_fit, ratio_slope

    ms = table[table["status"] == "ms"]
    if {"sigma_bnd_yx", "sigma_bnd_yy"} <= set(ms.columns):
        # the boundary-included stress, which force balance fixes at -Sigma exactly (a check of the
        # grain-grain stress of Eq. 8, which leaves out the plate and floor contacts)
        ms = ms.assign(
            stress_bnd_ratio_xy=ms["sigma_bnd_yx"].astype(float) / ms["sigma_bnd_yy"].astype(float)
        )
    out = {}
    for name, call in (
        ("stress_slope", lambda: ratio_slope(ms, "stress_ratio_xy", dim=dim)),
        ("stress_slope_boundary", lambda: ratio_slope(ms, "stress_bnd_ratio_xy", dim=dim)),
        ("fabric_slope", lambda: ratio_slope(ms, "fabric_ratio_xy", dim=dim)),
        ("jamming", lambda: jamming_fit(ms, dim=dim)),
    ):
        try:
            if ms.empty:
                raise ParameterError("no run ended at an MS packing")
            out[name] = call()
        except (ParameterError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
            out[name] = f"{type(exc).__name__}: {exc}" if not isinstance(exc, ParameterError) else str(exc)
    return out


def _fit(runs, value, x_max, n_bootstrap, seed):
    """(FitResult, None) or (None, why)."""
    from .analysis import fit_critical

    try:
        return fit_critical(runs, value=value, X_max=x_max, n_bootstrap=int(n_bootstrap), seed=seed), None
    except (ParameterError, ValueError, RuntimeError, np.linalg.LinAlgError, FloatingPointError) as exc:
        return None, str(exc) if isinstance(exc, ParameterError) else f"{type(exc).__name__}: {exc}"


def analyse_study(spec, sweep_dir, geometry: str, *, n_bootstrap: int = 200, seed: int = 0) -> StudyAnalysis:
    """Analyse one geometry's study from its sweep directory (what is there; pending runs are counted).

    Parameters
    ----------
    spec : SweepSpec, the study.
    sweep_dir : its sweep results directory (need not exist yet: then nothing is finished).
    geometry : "shear3d", "shear2d" or "riverbed".
    n_bootstrap : int >= 0, bootstrap resamplings of the critical fit.
    seed : int, seed of the bootstrap.

    Returns
    -------
    StudyAnalysis. A fit that cannot be made (too few points, every run censored, ...) leaves ``fit`` None
    and says why in ``fit_error``; nothing is raised for it.
    """
    table = study_table(spec, sweep_dir)
    prep_s, wall = _costs(spec, sweep_dir)
    a = analyse_table(
        spec,
        table,
        geometry,
        n_bootstrap=n_bootstrap,
        seed=seed,
        prep_core_seconds=prep_s,
        sweep_wall_seconds=wall,
    )
    return dataclasses.replace(a, sessions=sweep_sessions(sweep_dir))


def analyse_table(
    spec,
    table: pd.DataFrame,
    geometry: str,
    *,
    n_bootstrap: int = 200,
    seed: int = 0,
    prep_core_seconds: float = 0.0,
    sweep_wall_seconds: float = 0.0,
) -> StudyAnalysis:
    """Analyse one geometry's run table (pure over the table; :func:`analyse_study` reads it from a sweep).

    Parameters
    ----------
    spec : SweepSpec, the study (its n_runs counts the pending runs; its dim and geometry pick the views).
    table : run table with the columns of :func:`grainshear.sweep.load_results` that are used: L, sigma,
        seed, status, censored, the observable (gamma_ms or delta_ms), and for simple shear the microstructure
        columns (phi_ms, stress_ratio_xy, fabric_ratio_xy, ...); optionally task_seconds and error.
    geometry : "shear3d", "shear2d" or "riverbed".
    n_bootstrap, seed : as for :func:`analyse_study`.
    prep_core_seconds, sweep_wall_seconds : costs to carry into the StudyAnalysis.

    Returns
    -------
    StudyAnalysis.
    """
    from .analysis import ensemble_stats

    check_geometries([geometry])
    value = "delta_ms" if spec.geometry == "riverbed" else "gamma_ms"
    runs = value_runs(table, value)
    counts = _counts(table, spec.n_runs)
    negative = negative_runs(table, value)
    counts["negative"] = len(negative)
    points = fit = None
    fit_error = None
    if runs.empty:
        fit_error = "no run has finished with a value yet"
    else:
        try:
            points = ensemble_stats(runs, value)
        except ParameterError as exc:
            fit_error = f"no ensemble statistics: {exc}"
    fit_note = None
    if points is not None:
        fit, fit_error = _fit(runs, value, DEFAULT_X_MAX, n_bootstrap, seed)
        if fit is None:
            # the paper's windows (X < 0.3 about Sigma_c) hold too few points, typically because Sigma_c
            # lands near the edge of a coarse Sigma grid: try wider windows, and say so wherever it is shown
            wide, wide_error = _fit(runs, value, EXTENDED_X_MAX, n_bootstrap, seed)
            if wide is not None:
                fit_note = (
                    f"the paper's windows (X_max = {', '.join(f'{x:g}' for x in DEFAULT_X_MAX)}) could "
                    f"not be fitted ({fit_error}); these values come from the wider scan X_max = "
                    f"{', '.join(f'{x:g}' for x in EXTENDED_X_MAX)}, outside the paper's method"
                )
                fit, fit_error = wide, None
            else:
                fit_error = f"{fit_error}; with X_max up to {EXTENDED_X_MAX[-1]:g}: {wide_error}"
        if fit_error:
            logger.warning("%s: critical fit failed: %s", geometry, fit_error)
    micro = _micro(table, spec.dim) if spec.geometry == "shear" and not table.empty else {}
    errors = ()
    if "error" in table and counts["failed"]:
        msgs = table.loc[table["status"] == "failed", "error"].dropna().astype(str)
        errors = tuple(dict.fromkeys(msgs))[:5]
    run_s = (
        float(pd.to_numeric(table["task_seconds"], errors="coerce").fillna(0.0).sum())
        if "task_seconds" in table
        else 0.0
    )
    return StudyAnalysis(
        geometry=geometry,
        spec=spec,
        table=table,
        runs=runs,
        value=value,
        points=points,
        fit=fit,
        fit_error=fit_error,
        micro=micro,
        counts=counts,
        run_core_seconds=run_s,
        prep_core_seconds=float(prep_core_seconds),
        sweep_wall_seconds=float(sweep_wall_seconds),
        errors=errors,
        negative=negative,
        fit_note=fit_note,
    )


# ----------------------------------------------------------------------------------------------------------
# the whole study


@dataclass(frozen=True, eq=False)
class ReproduceResult:
    """What :func:`reproduce` did.

    Attributes
    ----------
    scale : str; out : str; report_dir : str; index_html, report_md : str, the report's paths.
    analyses : dict geometry -> StudyAnalysis.
    figures : list of FigureEntry (drawn or skipped, with the reason).
    comparison : DataFrame, the published numbers beside the measured ones.
    wall_seconds : float, this call's wall time; sweep_seconds : float, of which running the sweeps.
    complete : bool, every run of every study finished.
    failed : int, runs recorded as failed.
    """

    scale: str
    out: str
    report_dir: str
    index_html: str
    report_md: str
    analyses: dict = field(repr=False)
    figures: list = field(repr=False)
    comparison: pd.DataFrame = field(repr=False)
    wall_seconds: float = 0.0
    sweep_seconds: float = 0.0
    complete: bool = True
    failed: int = 0


def source_revision() -> str:
    """The git commit of the grainshear source that runs (with "+ uncommitted changes in: ..." when its
    tracked files differ from it), or "not a git checkout". Best effort: any failure says so."""
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        head = subprocess.run(
            ["git", "-C", root, "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", root, "status", "--porcelain", "--untracked-files=no", "--", "grainshear"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout"
    files = [line[3:] for line in dirty.splitlines() if line.strip()]
    if files:
        shown = ", ".join(files[:6]) + (f" and {len(files) - 6} more" if len(files) > 6 else "")
        return f"{head} + uncommitted changes in: {shown}"
    return head


def sweep_dir(out, geometry: str) -> str:
    """The sweep results directory of ``geometry`` under a reproduce directory ``out``."""
    return os.path.join(os.fspath(out), "sweeps", geometry)


def check_out(out) -> str:
    """``out`` as a str path, refusing an existing path that is not a directory (ParameterError)."""
    if out is None or (isinstance(out, str) and not out.strip()):
        raise ParameterError("out must name a directory (got an empty path)")
    out = os.fspath(out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise ParameterError(f"out {out!r} exists and is not a directory")
    return out


def reproduce(
    scale: str,
    out,
    *,
    workers: int | None = None,
    scheduler=None,
    geometries=GEOMETRIES,
    run: bool = True,
    progress=None,
    log=None,
    command: str | None = None,
    retries: int = 2,
    retry_failed: bool = False,
    fast: bool = False,
) -> ReproduceResult:
    """Run the paper's study at ``scale`` into ``out`` and write the report (resumable).

    Parameters
    ----------
    scale : "smoke" (minutes on 2 cores; the pipeline's check), "small" (about an hour on 2 cores) or
        "paper" (the paper's design: cluster work).
    out : path of the directory to write (created; re-running continues the sweeps there).
    workers : int >= 1 or None, worker processes of the embedded Dask cluster (default one per core).
    scheduler : None, the address of a running Dask scheduler, or a ``distributed.Client``.
    geometries : which of "shear3d", "shear2d", "riverbed" to run (default all three).
    run : False skips the sweeps and reports on what ``out`` holds (a partial report when runs are missing).
    progress : callable(SweepProgress) or None, given each sweep's progress.
    log : callable(str) or None, told each stage ("sweep shear2d: 288 runs", "fit shear2d", ...).
    command : str or None, the command line to state in the report (default: this Python call).
    retries : int >= 0, resubmissions of a task whose worker died (see :func:`~grainshear.sweep.run_sweep`).
    retry_failed : bool, run again the runs recorded as failed (by default a failed run counts as finished).
    fast : bool, run with :func:`~grainshear.params.fast_settings` (the FIRE finish, a denser random start
        in 2D shear): gamma_ms unchanged run by run, about half the steps. Other runs than the plain study's,
        so give it an ``out`` of its own.

    Returns
    -------
    ReproduceResult.

    Raises
    ------
    ParameterError, SweepSpecError
        Bad input, before anything is written.
    SweepLockedError
        Another sweep holds one of the sweep directories.
    """
    from .report import build_report

    t0 = time.perf_counter()
    check_scale(scale)
    geometries = check_geometries(geometries)
    workers = check_workers(workers)
    if workers is not None and scheduler is not None:
        raise ParameterError("give workers (an embedded cluster) or scheduler (a running one), not both")
    out = check_out(out)
    specs = {g: load_study(scale, g, fast) for g in geometries}  # checked before anything is written
    say = log or (lambda msg: None)
    revision = source_revision()
    if command is None:
        command = f"grainshear.reproduce.reproduce({scale!r}, {out!r})"

    os.makedirs(os.path.join(out, "studies"), exist_ok=True)
    for g in geometries:
        with open(os.path.join(out, "studies", f"{g}.toml"), "w", encoding="utf-8") as fh:
            fh.write(specs[g].text)

    sweep_seconds = 0.0
    if run:
        from .sweep import run_sweep
        from .sweep.cluster import connected

        ts = time.perf_counter()
        with connected(workers, scheduler) as client:
            for g in geometries:
                spec = specs[g]
                say(f"sweep {g}: {spec.n_runs} runs ({spec.source})")
                s = run_sweep(
                    spec,
                    sweep_dir(out, g),
                    scheduler=client,
                    progress=progress,
                    retries=retries,
                    retry_failed=retry_failed,
                )
                say(
                    f"sweep {g}: {s.done} done ({s.censored} censored), {s.failed} failed, "
                    f"{s.executed} run now, {s.wall_seconds:.0f} s"
                )
        sweep_seconds = time.perf_counter() - ts

    analyses = {}
    for g in geometries:
        say(f"analyse {g}")
        analyses[g] = analyse_study(specs[g], sweep_dir(out, g), g, n_bootstrap=BOOTSTRAP[scale])
    say("figures and report")
    rep = build_report(
        analyses,
        os.path.join(out, "report"),
        scale=scale,
        command=command,
        version=__version__,
        revision=revision,
        paper=paper_values(),
        started=t0,
        sweep_seconds=sweep_seconds,
        workers=workers,
        scheduler=scheduler if isinstance(scheduler, str) else None,
    )
    return ReproduceResult(
        scale=scale,
        out=out,
        report_dir=rep.report_dir,
        index_html=rep.index_html,
        report_md=rep.report_md,
        analyses=analyses,
        figures=rep.figures,
        comparison=rep.comparison,
        wall_seconds=time.perf_counter() - t0,
        sweep_seconds=sweep_seconds,
        complete=all(a.complete for a in analyses.values()),
        failed=sum(a.counts["failed"] for a in analyses.values()),
    )


__all__ = [
    "BOOTSTRAP",
    "EXTENDED_X_MAX",
    "GEOMETRIES",
    "PAPER_SECTIONS",
    "SCALES",
    "ReproduceResult",
    "StudyAnalysis",
    "analyse_study",
    "analyse_table",
    "check_geometries",
    "check_scale",
    "load_study",
    "negative_runs",
    "paper_values",
    "paper_values_path",
    "reproduce",
    "study_path",
    "study_table",
    "sweep_dir",
    "value_runs",
]
