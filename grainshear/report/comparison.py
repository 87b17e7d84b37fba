"""The published numbers of Clark et al. (2018) beside the measured ones, one row per number.

Every leaf of ``paper-values.toml`` becomes a row (an inline table such as ``collapse_used_in_fig2`` gives
one row per entry), so that the table always has every published number; a number this package does not
measure, or could not measure in this study, gets a row that says so and why.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from ..analysis.agreement import INSIDE, NOT_A_MEASUREMENT, OUTSIDE, agreement
from ..study.paper import SECTION_GEOMETRY

#: what each key of a geometry's section is
DESCRIPTIONS = {
    "sigma_c": "critical stress ratio Σ_c (riverbed: Σ'_c), App. B fit",
    "nu": "correlation-length exponent ν, App. B fit",
    "beta_over_nu": "β/ν (riverbed: β'/ν), App. B fit",
    "L": "range of box edges L studied",
    "runs_per_point": "runs per (Σ, L) point",
    "phi_J": "large-L limit φ_J of φ_ms (Fig. 5), fit φ_ms = φ_J − A L^(−1/ν_J)",
    "nu_J": "jamming exponent ν_J from (φ_J − φ_ms) ~ L^(−1/ν_J) (Fig. 5)",
    "fabric_slope_a": "slope a of R_xy/R_yy = −a Σ (Fig. 6f)",
    "stress_ratio_slope": "slope of σ_xy/σ_yy against Σ (Fig. 6b; −1 by force balance)",
    "chi2_per_dof_good": "χ²/n of the reported fit window (a good fit has χ²/n ≈ 1)",
    "chi2_per_dof_3d_best": "3D: median χ²/n of the fits with 0.1 ≤ X_max ≤ 0.2 (paper ≈ 1.5)",
    "X_max_scanned": "window half-widths X_max scanned",
}
#: verdicts ("uninformative": within the combined errors only because ours is larger than the value itself;
#: used for the numbers other than the fit's critical values, which are judged by their 95 % intervals:
#: :data:`NOT_A_MEASUREMENT` when the interval reaches the search box)
AGREES, DISAGREES, DESIGN, NOT_MEASURED, NO_ERRORS, UNINFORMATIVE = (
    "agrees",
    "disagrees",
    "design",
    "not measured",
    "no uncertainty",
    "uninformative",
)
#: the fit's per-parameter verdicts (:mod:`grainshear.analysis.agreement`) as the comparison's words
FIT_VERDICTS = {INSIDE: AGREES, OUTSIDE: DISAGREES, NOT_A_MEASUREMENT: NOT_A_MEASUREMENT}


@dataclass(frozen=True)
class ComparisonRow:
    """One published number beside ours.

    section, key : where it is in paper-values.toml (key "collapse_used_in_fig2.nu" for an inline table);
    geometry : the geometry it belongs to ("" for fit_quality rows about every geometry);
    quantity : what it is; paper, paper_err : the published value and stated uncertainty (None when not
    stated; a design entry may be a list); ours, ours_err : ours (None when not measured);
    n_sigma : |ours - paper| / sqrt(paper_err^2 + ours_err^2) (nan when there is no uncertainty); for the
    fit's critical values |z| of the one consistency rule (:mod:`grainshear.analysis.agreement`: our 95 %
    interval's side facing the paper, as a standard deviation, with the paper's error);
    verdict : for the fit's critical values "agrees" (the paper's value inside our 95 % interval widened by its
    error), "disagrees", or "the interval reaches the box: not a measurement"; for the other numbers "agrees"
    (n_sigma <= 2: within twice the combined error), "uninformative" (n_sigma <= 2 only because
    our uncertainty exceeds our value), "disagrees", "design" (a choice of the study, not a result), "not
    measured" or "no uncertainty"; note : how ours was obtained, or why not.
    """

    section: str
    key: str
    geometry: str
    quantity: str
    paper: object
    paper_err: float | None
    ours: object
    ours_err: float | None
    n_sigma: float
    verdict: str
    note: str

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def not_measured(cls, section: str, key: str, geometry: str, quantity: str, paper, paper_err, why: str):
        """A published number that this study gives no value for, and ``why``."""
        return cls(
            section, key, geometry, quantity, paper, paper_err, None, None, math.nan, NOT_MEASURED, why
        )


def _leaves(section: dict):
    for key, v in section.items():
        if isinstance(v, dict) and not ({"value"} <= set(v)):
            for sub, sv in v.items():
                yield f"{key}.{sub}", sv
        else:
            yield key, v


def _paper(v):
    if isinstance(v, dict):
        return v.get("value"), v.get("err")
    return v, None


def _num(v) -> float | None:
    if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
        return float(v)
    return None


#: the largest |ours - paper| / combined error called agreement: two standard deviations, where 95 % of
#: differences fall when both errors are right (at one, a third of true agreements would read "disagrees")
AGREE_N_SIGMA = 2.0


def _verdict(paper, paper_err, ours, ours_err) -> tuple[float, str]:
    p, o = _num(paper), _num(ours)
    if p is None or o is None or not math.isfinite(o):
        return math.nan, NOT_MEASURED
    var = (paper_err or 0.0) ** 2 + (
        ours_err if ours_err is not None and math.isfinite(ours_err) else 0.0
    ) ** 2
    if var <= 0:
        return math.nan, NO_ERRORS
    n = abs(o - p) / math.sqrt(var)
    if n > AGREE_N_SIGMA:
        return n, DISAGREES
    if ours_err is not None and math.isfinite(ours_err) and ours_err >= abs(o) > 0:
        return n, UNINFORMATIVE
    return n, AGREES


def _fit_value(a, name: str):
    if a is None:
        return None, None, "geometry not run in this study"
    if a.fit is None:
        return None, None, f"no fit: {a.fit_error}"
    f = a.fit
    flags = []
    if getattr(a, "fit_note", None) or f.X_max > 0.3 + 1e-12:
        flags.append("from wider windows than the paper's")
    w = f.windows
    prim = w[(w["X_max"] == f.X_max) & (w["L_min"] == f.L_min)]
    at_bound = str(prim["at_bound"].iloc[0]) if len(prim) and "at_bound" in prim else ""
    if at_bound:
        flags.append(
            f"best value at the edge of the search box ({at_bound}): a bound there, only the interval's other end "
            "measured"
        )
    text = (
        f"App. B fit, window X_max = {f.X_max:g}, L_min = {f.L_min:g} ({f.n_points} points, "
        f"χ²/n = {f.chi2_per_dof:.3g})"
    )
    if f.warnings:
        text += f"; {len(f.warnings)} fit warning(s), see Fit details"
    return float(getattr(f, name)), float(getattr(f, f"{name}_err")), "; ".join([*flags, text])


def _micro_value(a, name: str, attr: str, sign: float = 1.0):
    if a is None:
        return None, None, "geometry not run in this study"
    m = a.micro.get(name)
    if m is None:
        return None, None, "not measured for this geometry"
    if isinstance(m, str):
        return None, None, f"fit failed: {m}"
    val = float(getattr(m, attr)) * sign
    err = float(getattr(m, f"{attr}_err"))
    return val, err, m


def fit_agreement(a, section: dict, key: str | None = None):
    """The one consistency rule (:func:`grainshear.analysis.agreement.agreement`) of geometry ``a``'s fit
    against a paper-values section (``key`` an inline table of it, e.g. ``collapse_used_in_fig2``, whose
    values carry no error); None without a fit or without the three values."""
    if a is None or a.fit is None:
        return None
    body = section if key is None else section.get(key, {})
    if not all(n in body for n in ("sigma_c", "nu", "beta_over_nu")):
        return None
    return agreement(a.fit, body)


def _fit_row(a, name: str, agr):
    """(ours, ours_err, note, (n_sigma, verdict) or None) of a fitted critical value under the rule."""
    v, e, note = _fit_value(a, name)
    if agr is None or v is None:
        return v, e, note, None
    p = agr.parameters[name]
    z = p["z"]
    note += f"; 95 % interval {_iv(p['ours_ci95'])}, judged with the paper's error (one rule, see README)"
    return v, e, note, (abs(z) if z is not None else math.nan, FIT_VERDICTS[p["verdict"]])


def _iv(ci) -> str:
    if ci is None:
        return "not computed"
    return "[" + ", ".join("open" if x is None else f"{x:.4g}" for x in ci) + "]"


def _our_value(section: str, key: str, a, analyses: dict, body: dict | None = None):
    """(ours, ours_err, note, verdict override or None) for one row; a fit row's override is the pair
    (n_sigma, verdict) of the one consistency rule."""
    base, _, sub = key.partition(".")
    if base in ("sigma_c", "nu", "beta_over_nu"):
        return _fit_row(a, base, fit_agreement(a, body or {}))
    if base.startswith("collapse_used_in_fig") and sub in ("sigma_c", "nu", "beta_over_nu"):
        v, e, note, ov = _fit_row(a, sub, fit_agreement(a, body or {}, base))
        return (
            v,
            e,
            "the paper's values for its collapse figure; ours: the fitted value, which our collapse "
            "uses. " + note,
            ov,
        )
    if base == "L":
        if a is None:
            return None, None, "geometry not run in this study", DESIGN
        Ls = sorted(a.spec.L)
        return [Ls[0], Ls[-1]], None, f"this study's sizes: L = {', '.join(map(str, Ls))}", DESIGN
    if base == "runs_per_point":
        if a is None:
            return None, None, "geometry not run in this study", DESIGN
        return a.spec.runs, None, "this study's runs per point", DESIGN
    if base in ("phi_J", "nu_J"):
        v, e, m = _micro_value(a, "jamming", base)
        if isinstance(m, str):
            return v, e, m, None
        return (
            v,
            e,
            (
                f"fit of the mean φ_ms per L (pooled over Σ, MS runs) to φ_J − A L^(−1/ν_J) over "
                f"{m.n} sizes, φ_J free; χ²/n = {m.chi2_per_dof:.3g}"
            ),
            None,
        )
    if base == "fabric_slope_a":
        v, e, m = _micro_value(a, "fabric_slope", "a")
        if isinstance(m, str):
            return v, e, m, None
        return v, e, f"weighted fit through the origin of the means per (Σ, L), {m.n} points", None
    if base == "stress_ratio_slope":
        v, e, m = _micro_value(a, "stress_slope", "a", sign=-1.0)
        if isinstance(m, str):
            return v, e, m, None
        note = f"−a of σ_xy/σ_yy = −a Σ (Eq. 8, grain–grain contacts), weighted fit through the origin, {m.n} points"
        b = a.micro.get("stress_slope_boundary")
        if b is not None and not isinstance(b, str):
            note += (
                f"; the boundary-included stress (plate and floor contacts too) gives "
                f"{format_value(-b.a, b.a_err)}"
            )
        return v, e, note, None
    return None, None, "no counterpart computed by grainshear", None


def _fit_quality_rows(key: str, v, analyses: dict) -> list[ComparisonRow]:
    paper, perr = _paper(v)
    rows = []
    if key == "X_max_scanned":
        from ..analysis import DEFAULT_X_MAX

        wide = [
            g
            for g, a in analyses.items()
            if getattr(a, "fit_note", None) or (a.fit is not None and a.fit.X_max > 0.3 + 1e-12)
        ]
        note = "the X_max scanned by every fit of this report"
        if wide:
            note = (
                f"the X_max scanned first; for {', '.join(wide)} none of these windows could be fitted and "
                "the wider scan up to X_max = 1 was used (see the fit notes)"
            )
        return [
            ComparisonRow(
                "fit_quality",
                key,
                "",
                DESCRIPTIONS[key],
                paper,
                None,
                list(DEFAULT_X_MAX),
                None,
                math.nan,
                DESIGN,
                note,
            )
        ]
    if key == "chi2_per_dof_good":
        for g, a in analyses.items():
            if a.fit is None:
                rows.append(
                    ComparisonRow.not_measured(
                        "fit_quality", key, g, DESCRIPTIONS[key], paper, perr, f"no fit: {a.fit_error}"
                    )
                )
                continue
            f = a.fit
            err = math.sqrt(2.0 / f.dof) if f.dof > 0 else math.nan
            n, verdict = _verdict(paper, perr, f.chi2_per_dof, err)
            rows.append(
                ComparisonRow(
                    "fit_quality",
                    key,
                    g,
                    DESCRIPTIONS[key],
                    paper,
                    perr,
                    f.chi2_per_dof,
                    err,
                    n,
                    verdict,
                    f"window X_max = {f.X_max:g}, L_min = {f.L_min:g}, n = {f.dof}; error "
                    "sqrt(2/n), the spread of χ²/n when the model is right",
                )
            )
        return rows
    if key == "chi2_per_dof_3d_best":
        head = ("fit_quality", key, "shear3d", DESCRIPTIONS[key], paper, perr)  # the row's first six fields
        a = analyses.get("shear3d")
        if a is None or a.fit is None:
            why = "3D shear not run in this study" if a is None else f"no fit: {a.fit_error}"
            return [ComparisonRow.not_measured(*head, why)]
        w = a.fit.windows
        w = w[(w["status"] == "ok") & (w["X_max"] >= 0.1 - 1e-12) & (w["X_max"] <= 0.2 + 1e-12)]
        if w.empty:
            why = "no window with 0.1 ≤ X_max ≤ 0.2 could be fitted (too few points in it)"
            return [ComparisonRow.not_measured(*head, why)]
        med = float(np.median(w["chi2_per_dof"]))
        dof = float(np.median(w["dof"]))
        err = math.sqrt(2.0 / dof) if dof > 0 else math.nan
        n, verdict = _verdict(paper, perr, med, err)
        return [
            ComparisonRow(
                *head,
                med,
                err,
                n,
                verdict,
                f"median over {len(w)} window(s); error sqrt(2/n) at the median n",
            )
        ]
    return [
        ComparisonRow.not_measured(
            "fit_quality",
            key,
            "",
            DESCRIPTIONS.get(key, key),
            paper,
            perr,
            "no counterpart computed by grainshear",
        )
    ]


def comparison_rows(paper: dict, analyses: dict) -> list[ComparisonRow]:
    """One :class:`ComparisonRow` per published number of ``paper`` (the parsed paper-values.toml).

    Parameters
    ----------
    paper : dict of sections (see :func:`grainshear.study.paper_values`).
    analyses : dict geometry -> StudyAnalysis (geometries not run give "not measured" rows).

    Returns
    -------
    list of ComparisonRow, in the file's order.
    """
    rows: list[ComparisonRow] = []
    for section, body in paper.items():
        if not isinstance(body, dict):
            rows.append(
                ComparisonRow.not_measured(
                    section, "", "", section, body, None, "no counterpart computed by grainshear"
                )
            )
            continue
        if section == "fit_quality":
            for key, v in _leaves(body):
                rows += _fit_quality_rows(key, v, analyses)
            continue
        geometry = SECTION_GEOMETRY.get(section, "")
        a = analyses.get(geometry)
        for key, v in _leaves(body):
            paper_v, perr = _paper(v)
            ours, oerr, note, override = _our_value(section, key, a, analyses, body)
            n, verdict = _verdict(paper_v, perr, ours, oerr)
            if isinstance(override, tuple):
                n, verdict = override
            elif override is not None:
                verdict, n = override, math.nan
            base = key.partition(".")[0]
            quantity = DESCRIPTIONS.get(base, DESCRIPTIONS.get(key.partition(".")[2], key))
            if base.startswith("collapse_used_in_fig"):
                quantity = (
                    f"collapse of Fig. {base.removeprefix('collapse_used_in_fig')}: "
                    + DESCRIPTIONS.get(key.partition(".")[2], key).split(",")[0]
                )
            rows.append(
                ComparisonRow(section, key, geometry, quantity, paper_v, perr, ours, oerr, n, verdict, note)
            )
    return rows


def comparison_table(paper: dict, analyses: dict) -> pd.DataFrame:
    """:func:`comparison_rows` as a DataFrame (one row per published number)."""
    return pd.DataFrame([r.to_dict() for r in comparison_rows(paper, analyses)])


def format_value(v, err=None) -> str:
    """A number with its uncertainty at matching precision (two significant figures of the error), a list
    as "a–b", or "—" for None."""
    if v is None:
        return "—"
    if isinstance(v, (list, tuple)):
        if len(v) == 2 and all(_num(x) is not None for x in v):
            return f"{v[0]:g}–{v[1]:g}"
        return ", ".join(f"{x:g}" if _num(x) is not None else str(x) for x in v)
    x = _num(v)
    if x is None:
        return str(v)
    if not math.isfinite(x):
        return str(x)
    e = _num(err)
    if e is None or not math.isfinite(e) or e <= 0:
        return f"{x:.4g}"
    digits = max(0, 1 - math.floor(math.log10(e)))
    return f"{x:.{digits}f} ± {e:.{digits}f}"


__all__ = [
    "AGREES",
    "DESIGN",
    "DISAGREES",
    "FIT_VERDICTS",
    "NOT_A_MEASUREMENT",
    "NOT_MEASURED",
    "NO_ERRORS",
    "UNINFORMATIVE",
    "ComparisonRow",
    "comparison_rows",
    "comparison_table",
    "fit_agreement",
    "format_value",
]
