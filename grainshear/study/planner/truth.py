"""The scaling function a planner draws synthetic studies from: critical values and the shape of g.

Y(Sigma, L) = <value>^-1 = L^(-beta/nu) g(u), u = (Sigma - Sigma_c) L^(1/nu), with g the single-branch
:func:`~grainshear.analysis.crossover_g`, g = A (sqrt(u^2 + w^2) - u)^beta. Every quantity is dimensionless
(Sigma = tau/p, or Sigma' in the riverbed; Y in 1/strain, or 1/D for the riverbed's delta_ms); L is in D.

Two sources:

- :func:`paper_truth`: the paper's (Sigma_c, nu, beta/nu) of the geometry (``data/paper-values.toml``) and
  (A, w) *calibrated*: fitted by :func:`calibrate_crossover_g` to the committed small-study points with the
  paper's exponents held fixed (``data/planner-g.toml``, made by :func:`calibration_from_points`). The
  library's default g (A = 30, w = 0.1) is a shape for testing fits, not the data: the small study's 2D means
  need A ~ 550, i.e. strains 20 times smaller, which changes both the censoring and the cost of a study.
- :func:`pilot_truth`: the critical values fitted to a pilot study's runs by
  :func:`~grainshear.analysis.fit_critical` and (A, w) calibrated on the same points.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import optimize

from ...analysis import ensemble_stats, fit_critical, synthetic_y
from ...analysis.checks import MAX_DRIFT_Z, lmin_drift
from ...errors import ParameterError

__all__ = [
    "GEOMETRY_KEYS",
    "PAPER_SECTIONS",
    "ScalingTruth",
    "calibrate_crossover_g",
    "calibration_from_points",
    "geometry_key",
    "paper_errors",
    "paper_truth",
    "pilot_truth",
    "primary_at_bound",
]

#: (geometry, dim) -> the short name used by the shipped studies and reports
GEOMETRY_KEYS = {("shear", 3): "shear3d", ("shear", 2): "shear2d", ("riverbed", 2): "riverbed"}
#: short name -> section of paper-values.toml
PAPER_SECTIONS = {"shear3d": "simple_shear_3d", "shear2d": "simple_shear_2d", "riverbed": "riverbed_2d"}
#: the three critical parameters a study measures, in this order everywhere in the planner
PARAMS = ("sigma_c", "nu", "beta_over_nu")
#: the calibration's choices: smallest L per geometry (2D L = 5 sits 3-4x below L = 7 at every Sigma <= 0.12
#: and is left out, issue 13), the X = |Sigma - Sigma_c|/Sigma_c range, and censored points left out
CALIBRATION_L_MIN = {"shear2d": 7, "shear3d": 3, "riverbed": 5}
CALIBRATION_X_MAX = 0.5

_DATA = Path(__file__).resolve().parents[2] / "data"


def geometry_key(geometry: str, dim: int) -> str:
    """``"shear2d"``, ``"shear3d"`` or ``"riverbed"`` for (geometry, dim); ParameterError otherwise."""
    try:
        return GEOMETRY_KEYS[(geometry, int(dim))]
    except (KeyError, TypeError, ValueError):
        raise ParameterError(
            f"geometry/dim must be one of {', '.join(f'{g} {d}D' for g, d in GEOMETRY_KEYS)} "
            f"(got {geometry!r}, dim={dim!r})"
        ) from None


@dataclass(frozen=True)
class ScalingTruth:
    """The scaling form synthetic studies are drawn from.

    Attributes
    ----------
    sigma_c, nu, beta_over_nu : float, dimensionless
        Critical stress ratio, correlation-length exponent, and beta/nu.
    amplitude, width : float, dimensionless
        A and w of g(u) = A (sqrt(u^2 + w^2) - u)^beta (:func:`~grainshear.analysis.crossover_g`).
    source : str
        Where the values come from, in words.
    b, omega : float, dimensionless
        A leading correction to scaling, Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) (b = 0: none), as
        ``grainshear fit --omega`` fits it: a design over small L is then not promised a precision the
        correction takes away. b_err: the data's standard error of b (0: not measured), reported; the
        planner's look-ahead allows a correction of the size expected (``B_PRIOR_SD``) or of b, the larger.
    L_min : float, in D
        The smallest size the values hold at (0: every size). A pilot whose fit drifts with L_min (the
        smallest sizes not yet in the scaling regime, :func:`pilot_truth`) is fitted without them, and the
        look-ahead counts only L >= L_min, as that fit does.
    """

    sigma_c: float
    nu: float
    beta_over_nu: float
    amplitude: float
    width: float
    source: str = ""
    b: float = 0.0
    omega: float = 1.0
    b_err: float = 0.0
    L_min: float = 0.0

    def __post_init__(self):
        for name in ("sigma_c", "nu", "beta_over_nu", "amplitude", "width", "b", "omega"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ParameterError(f"{name} must be a finite number (got {v!r})")
        for name in ("sigma_c", "nu", "amplitude", "width"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name} must be > 0 (got {getattr(self, name)!r})")

    @property
    def values(self) -> dict:
        """{sigma_c, nu, beta_over_nu}: the truth a fit of a synthetic study is compared with."""
        return {k: float(getattr(self, k)) for k in PARAMS}

    def y(self, sigma, L) -> np.ndarray:
        """Y = <value>^-1 at (sigma, L) (broadcast), dimensionless (1/D for the riverbed)."""
        y = synthetic_y(
            sigma, L, self.sigma_c, self.nu, self.beta_over_nu, amplitude=self.amplitude, width=self.width
        )
        if self.b:
            y = y * (1.0 + self.b * np.asarray(L, float) ** (-self.omega))
        return y

    def mean(self, sigma, L) -> np.ndarray:
        """The mean value of a run, 1/Y (gamma_ms, dimensionless; riverbed delta_ms in D)."""
        return 1.0 / self.y(sigma, L)

    def to_dict(self) -> dict:
        return {
            **self.values,
            "amplitude": self.amplitude,
            "width": self.width,
            "b": self.b,
            "omega": self.omega,
            "source": self.source,
        }


def calibrate_crossover_g(
    points: pd.DataFrame,
    sigma_c: float,
    nu: float,
    beta_over_nu: float,
    *,
    L_min: float | None = None,
    X_max: float = CALIBRATION_X_MAX,
    uncensored_only: bool = True,
) -> tuple[float, float, float, int]:
    """A and w of :func:`~grainshear.analysis.crossover_g` that fit measured points, exponents held fixed.

    Parameters
    ----------
    points : pandas.DataFrame
        Columns L, sigma, y, y_err (Y = <value>^-1 and its error, as
        :func:`~grainshear.analysis.ensemble_stats` gives them), optionally censored_fraction.
    sigma_c, nu, beta_over_nu : float, dimensionless
        The critical values held fixed.
    L_min : float, optional, in D
        Smallest L used (default: every L).
    X_max : float, optional
        Points with |Sigma - Sigma_c|/Sigma_c <= X_max are used (default 0.5).
    uncensored_only : bool, optional
        Leave out points with any censored run (their Y rests on the exponential MLE).

    Returns
    -------
    amplitude, width, chi2_per_dof, n_points
        Weighted least squares on ln Y with errors e_Y/Y; chi2_per_dof with n_points - 2 degrees of freedom.

    Raises
    ------
    ParameterError
        Fewer than 3 usable points, or a missing column.
    """
    need = {"L", "sigma", "y", "y_err"}
    if not need <= set(points.columns):
        raise ParameterError(f"points need columns {sorted(need)} (got {sorted(points.columns)})")
    p = points[np.isfinite(points["y"]) & (points["y"] > 0) & (points["y_err"] > 0)]
    if L_min is not None:
        p = p[p["L"] >= L_min]
    if uncensored_only and "censored_fraction" in p.columns:
        p = p[p["censored_fraction"] <= 0]
    p = p[np.abs(p["sigma"] - sigma_c) / sigma_c <= X_max]
    if len(p) < 3:
        raise ParameterError(
            f"calibrating g needs >= 3 points with L >= {L_min}, X <= {X_max:g} and no censored run "
            f"(got {len(p)})"
        )
    S, L = p["sigma"].to_numpy(float), p["L"].to_numpy(float)
    lny, s = np.log(p["y"].to_numpy(float)), (p["y_err"] / p["y"]).to_numpy(float)
    u = (S - sigma_c) * L ** (1.0 / nu)
    beta = beta_over_nu * nu

    def resid(x):
        lnA, lnw = x
        w = math.exp(lnw)
        return (lny - (-beta_over_nu * np.log(L) + lnA + beta * np.log(np.sqrt(u**2 + w**2) - u))) / s

    best = None
    for w0 in (0.03, 0.1, 0.3, 1.0):
        # for a given w, ln A enters linearly: start from its weighted mean
        r0 = resid([0.0, math.log(w0)])
        lnA0 = float(np.sum(r0 / s) / np.sum(1 / s**2))
        r = optimize.least_squares(resid, [lnA0, math.log(w0)], method="lm")
        if best is None or r.cost < best.cost:
            best = r
    A, w = (float(math.exp(v)) for v in best.x)
    dof = max(len(p) - 2, 1)
    return A, w, float(2 * best.cost / dof), len(p)


def primary_at_bound(fit) -> str:
    """The parameters at a bound of the search box in a FitResult's primary window ("" when none)."""
    w = fit.windows
    if "at_bound" not in w.columns:
        return ""
    row = w[np.isclose(w["X_max"], fit.X_max) & np.isclose(w["L_min"], fit.L_min)]
    if row.empty:
        return ""
    v = row["at_bound"].iloc[0]
    return v if isinstance(v, str) else ""


def paper_errors(geometry: str, dim: int) -> dict:
    """The paper's quoted uncertainty of (sigma_c, nu, beta_over_nu) for the geometry (paper-values.toml)."""
    sec = _paper_section(geometry, dim)
    return {k: float(sec[k]["err"]) for k in PARAMS}


def _paper_section(geometry: str, dim: int) -> dict:
    key = geometry_key(geometry, dim)
    with open(_DATA / "paper-values.toml", "rb") as fh:
        return tomllib.load(fh)[PAPER_SECTIONS[key]]


def paper_truth(geometry: str, dim: int) -> ScalingTruth:
    """The paper's critical values of the geometry with the calibrated g (``data/planner-g.toml``)."""
    key = geometry_key(geometry, dim)
    sec = _paper_section(geometry, dim)
    with open(_DATA / "planner-g.toml", "rb") as fh:
        cal = tomllib.load(fh)[key]
    return ScalingTruth(
        sigma_c=float(sec["sigma_c"]["value"]),
        nu=float(sec["nu"]["value"]),
        beta_over_nu=float(sec["beta_over_nu"]["value"]),
        amplitude=float(cal["amplitude"]),
        width=float(cal["width"]),
        source=(
            f"the paper's values ({PAPER_SECTIONS[key]} of paper-values.toml) with g calibrated on "
            f"{cal['n_points']} points of {cal['source']} (A = {cal['amplitude']:.4g}, w = {cal['width']:.3g}, "
            f"chi2/n = {cal['chi2_per_dof']:.2f})"
        ),
    )


def calibration_from_points(points: pd.DataFrame, geometry: str, dim: int) -> dict:
    """The ``planner-g.toml`` entry of a geometry: :func:`calibrate_crossover_g` on ``points`` at the paper's
    exponents, with the shipped choices (L >= :data:`CALIBRATION_L_MIN`, X <= 0.5, uncensored points)."""
    key = geometry_key(geometry, dim)
    sec = _paper_section(geometry, dim)
    A, w, chi2n, n = calibrate_crossover_g(
        points,
        float(sec["sigma_c"]["value"]),
        float(sec["nu"]["value"]),
        float(sec["beta_over_nu"]["value"]),
        L_min=CALIBRATION_L_MIN[key],
    )
    return {"amplitude": A, "width": w, "chi2_per_dof": chi2n, "n_points": n}


def pilot_truth(runs: pd.DataFrame, geometry: str, dim: int) -> tuple[ScalingTruth, list[str]]:
    """The scaling form of a pilot study: critical values by ``fit_critical`` on its runs, g calibrated.

    Parameters
    ----------
    runs : pandas.DataFrame
        The pilot's run table (:func:`grainshear.sweep.load_results`), of this geometry.
    geometry, dim
        The geometry planned.

    Returns
    -------
    truth, notes
        ``notes`` says what was done; when the pilot cannot be fitted (too few points, a fit at a bound of the
        search box) the paper's values are used instead and the notes say why.
    """
    notes = []
    try:
        fit = fit_critical(runs, grid=False, n_bootstrap=0)
    except ParameterError as exc:
        reason = str(exc).split(": ")[0]
        notes.append(f"the pilot could not be fitted ({reason}); the paper's values are used instead")
        return paper_truth(geometry, dim), notes
    fit, L_min, drift_note = _without_drifting_sizes(runs, fit)
    if drift_note:
        notes.append(drift_note)
    bound = primary_at_bound(fit)
    if bound:
        notes.append(
            f"the pilot's fit ended at a bound of the search box ({bound}); the paper's values are used instead"
        )
        return paper_truth(geometry, dim), notes
    pts = ensemble_stats(runs)
    if L_min > 0:
        pts = pts[pts["L"] >= L_min - 1e-9]
    b, omega, b_err, values = 0.0, 1.0, 0.0, (fit.sigma_c, fit.nu, fit.beta_over_nu)
    corr = fit.correction or {}
    if corr and not corr.get("error"):
        b_err = float(corr.get("b_err") or 0.0) if math.isfinite(corr.get("b_err") or math.nan) else 0.0
        decision = corr.get("decision") or {}
        if decision.get("kept"):  # the fit's own test (grainshear fit's): its values are the corrected fit's
            b, omega = float(corr["b"]), float(corr.get("omega") or 1.0)
            notes.append(
                f"the pilot's fit keeps a correction to scaling ({decision.get('criterion', 'its test')}): "
                f"b = {b:.3g} +- {b_err:.2g}, omega = {omega:g}"
            )
            scale = 1.0 + b * pts["L"] ** (-omega)
            pts = pts.assign(y=pts["y"] / scale, y_err=pts["y_err"] / scale)
        else:
            notes.append(f"the pilot's fit keeps no correction to scaling (b = {corr.get('b', math.nan):.3g} +- "
                         f"{b_err:.2g} not asked for by its test)")  # fmt: skip
    try:
        A, w, chi2n, n = calibrate_crossover_g(pts, *values)
    except ParameterError as exc:
        notes.append(f"g could not be calibrated on the pilot ({exc}); the paper's values are used instead")
        return paper_truth(geometry, dim), notes
    notes.append(
        f"truth from the pilot: fit_critical gives Sigma_c = {fit.sigma_c:.4g} +- {fit.sigma_c_err:.2g}, "
        f"nu = {fit.nu:.3g} +- {fit.nu_err:.2g}, beta/nu = {fit.beta_over_nu:.3g} +- {fit.beta_over_nu_err:.2g} "
        f"(window X_max = {fit.X_max:g}, L_min = {fit.L_min:g}); g calibrated on {n} uncensored points "
        f"(A = {A:.4g}, w = {w:.3g}, chi2/n = {chi2n:.2f})"
    )
    truth = ScalingTruth(
        sigma_c=float(values[0]),
        nu=float(values[1]),
        beta_over_nu=float(values[2]),
        amplitude=A,
        width=w,
        b=float(b),
        omega=float(omega),
        b_err=float(b_err),
        L_min=float(L_min),
        source="the pilot study's fit (fit_critical"
        + (f" at L >= {L_min:g}" if L_min > 0 else "")
        + (f", with a correction to scaling b = {b:.3g}, omega = {omega:g}" if b else "")
        + ") with g calibrated on its points",
    )
    return truth, notes


def drift_l_min(fit, sizes) -> tuple[float, str] | None:
    """The L_min a fit's own reliability rule sends it to: where the estimates drift with L_min by more than
    :data:`~grainshear.analysis.checks.MAX_DRIFT_Z` combined standard deviations from the fit's window to a
    clean one with a larger L_min (:func:`~grainshear.analysis.checks.lmin_drift`, without a kept correction),
    that larger L_min (in D) and a sentence saying so; else None. ``sizes``: the data's L values."""
    corr = fit.correction or {}
    if corr.get("decision", {}).get("kept") or fit.lmin_drift is None or fit.reliable:
        return None
    moved = lmin_drift(fit.lmin_drift, float(fit.L_min), sizes)
    if moved is None or not abs(moved[1]) > MAX_DRIFT_Z:
        return None
    name, z, L0, v0, L1, v1 = moved
    return float(L1), (
        f"the pilot's fit drifts with L_min ({name} {v0:.4g} at L >= {L0:g}, {v1:.4g} at L >= {L1:g}: "
        f"{abs(z):.2g} combined standard deviations), so the sizes below L = {L1:g} are not yet in the scaling "
        f"regime: the truth is the fit at L >= {L1:g}, and the look-ahead counts only those sizes"
    )


def _without_drifting_sizes(runs: pd.DataFrame, fit):
    """(fit, L_min, note): the pilot's fit again at the L_min its drift sends it to (:func:`drift_l_min`),
    where that fit can be made; else the fit as it was, L_min 0 and no note."""
    moved = drift_l_min(fit, runs["L"].to_numpy(dtype=float))
    if moved is None:
        return fit, 0.0, ""
    L1, note = moved
    try:
        refit = fit_critical(runs, grid=False, n_bootstrap=0, L_min=(L1,))
    except ParameterError as exc:
        return (
            fit,
            0.0,
            f"{note}; but that fit could not be made ({str(exc).split(': ')[0]}), so all sizes count",
        )
    return refit, L1, note
