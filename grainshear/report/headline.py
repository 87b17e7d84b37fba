"""The report's first screen: for each geometry, does this study reproduce the paper?

One dict per geometry (:func:`headline`): the three critical numbers (Σ_c, ν, β/ν) beside the paper's, with
the 95 % intervals and the consistency verdict where the analysis gives them (``sigma_c_ci95`` ... and
``points_excluded`` on the fit, a ``compare`` result; "not computed" plainly where it does not), the two
figures that carry the result (⟨γ_ms⟩ against N and the collapse), the cost, and one line of what more data
would buy (from a planner's prediction when one is given).
"""

from __future__ import annotations

import math

from ..analysis.agreement import agreement
from ..study.paper import PAPER_SECTIONS
from .comparison import AGREES, DISAGREES, NOT_A_MEASUREMENT, UNINFORMATIVE, format_value
from .figures import headline_names

NOT_COMPUTED = "not computed"
#: the three critical numbers, with their symbols for simple shear and for the riverbed
CRITICAL = (
    ("sigma_c", "Σ_c", "Σ'_c"),
    ("nu", "ν", "ν"),
    ("beta_over_nu", "β/ν", "β'/ν"),
)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def format_interval(ci) -> str:
    """``[low, high]`` as "[0.101, 0.119]", or "not computed" when absent or not finite."""
    try:
        lo, hi = (float(v) for v in ci)
    except (TypeError, ValueError):
        return NOT_COMPUTED
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return NOT_COMPUTED
    return f"[{lo:.3g}, {hi:.3g}]"


def fit_interval(fit, name: str, level: str = "95"):
    """The fit's reported ``level`` % interval of ``name``: from a FitResult's ``ci95``/``ci68`` dict, or a
    fit dict's ``<name>_ci95`` key; None when not computed."""
    ci = _get(fit, f"ci{level}")
    if isinstance(ci, dict) and ci.get(name) is not None:
        return ci[name]
    return _get(fit, f"{name}_ci{level}")


def _get(obj, name, default=None):
    """``obj.name`` or ``obj[name]`` (a result may be an object or a dict), else ``default``."""
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def published_values(comparison, geometry: str) -> dict | None:
    """The paper's (Σ_c, ν, β/ν) of ``geometry`` with their errors, read from the comparison table (so from
    the one paper-values table), as ``{name: (value, err)}``; None when a value is missing."""
    section = PAPER_SECTIONS.get(geometry)
    out = {}
    for name, _, _ in CRITICAL:
        r = _comparison_row(comparison, section, name)
        if r is None or not _finite(r["paper"]):
            return None
        err = r["paper_err"]
        out[name] = (float(r["paper"]), float(err) if _finite(err) else 0.0)
    return out


def verdict_of(a, comparison):
    """The one consistency rule (:func:`grainshear.analysis.agreement.agreement`) of geometry ``a``'s fit
    against the paper's values and errors, or None (no fit, or no published values)."""
    if a.fit is None:
        return None
    pub = published_values(comparison, a.geometry)
    if pub is None:
        return None
    sym = {name: (rb if a.geometry == "riverbed" else plain) for name, plain, rb in CRITICAL}
    return agreement(a.fit, pub, symbols=sym, name="the paper's values")


def consistency_text(agr) -> tuple[str, str]:
    """(css class, sentence) of an :class:`~grainshear.analysis.agreement.Agreement` (None: not computed)."""
    if agr is None:
        return "unknown", "Joint test against the paper's (Σ_c, ν, β/ν): not computed."
    text = agr.sentence
    if agr.consistent is None:
        return "unknown", text
    return ("agrees" if agr.consistent else "disagrees"), text


def _comparison_row(comparison, section: str, key: str):
    if comparison is None or comparison.empty:
        return None
    m = comparison[(comparison["section"] == section) & (comparison["key"] == key)]
    return None if m.empty else m.iloc[0]


def _numbers(a, comparison) -> list[dict]:
    section = PAPER_SECTIONS[a.geometry]
    rows = []
    for name, sym, sym_rb in CRITICAL:
        r = _comparison_row(comparison, section, name)
        f = a.fit
        ours = format_value(getattr(f, name), getattr(f, f"{name}_err")) if f is not None else "no fit"
        n_sigma = r["n_sigma"] if r is not None else math.nan
        rows.append(
            {
                "symbol": sym_rb if a.geometry == "riverbed" else sym,
                "ours": ours,
                "ci95": format_interval(fit_interval(f, name)) if f is not None else "—",
                "paper": format_value(r["paper"], r["paper_err"]) if r is not None else "—",
                "n_sigma": f"{n_sigma:.1f}" if _finite(n_sigma) else "—",
                "verdict": r["verdict"] if r is not None else "not measured",
            }
        )
    return rows


def _summary(a, numbers) -> tuple[str, str]:
    """(css class, one sentence) of the per-number verdicts."""
    if a.fit is None:
        return "disagrees", f"No critical fit: {a.fit_error}."
    kinds = (AGREES, DISAGREES, UNINFORMATIVE, NOT_A_MEASUREMENT)
    by = {v: [n["symbol"] for n in numbers if n["verdict"] == v] for v in kinds}
    parts = []
    if by[AGREES]:
        parts.append(f"within the paper's band: {', '.join(by[AGREES])}")
    if by[DISAGREES]:
        parts.append(f"outside it: {', '.join(by[DISAGREES])}")
    if by[UNINFORMATIVE]:
        parts.append(f"{', '.join(by[UNINFORMATIVE])} too uncertain to judge")
    if by[NOT_A_MEASUREMENT]:
        parts.append(
            f"not measured (95 % interval reaches the search box): {', '.join(by[NOT_A_MEASUREMENT])}"
        )
    text = "; ".join(parts) or "no number could be judged"
    unclear = by[UNINFORMATIVE] or by[NOT_A_MEASUREMENT]
    cls = "disagrees" if by[DISAGREES] else ("agrees" if by[AGREES] and not unclear else "unknown")
    return cls, text[:1].upper() + text[1:] + "."


def _fit_flags(a) -> list[str]:
    """Plain caveats of the reported fit: outside the paper's windows, at a bound, points left out."""
    f = a.fit
    if f is None:
        return []
    out = []
    if not getattr(f, "reliable", True):
        why = str(getattr(f, "reliability", "") or "").strip()
        why = why if not why or why.endswith((".", "!", "?")) else why + "."
        out.append(f"Not reliable: {why}" if why else "Not reliable (see Fit details).")
    out.append(
        f"Fit window X_max = {f.X_max:g}, L ≥ {f.L_min:g}: {f.n_points} points, χ²/n = {f.chi2_per_dof:.3g}."
    )
    if a.fit_note or f.X_max > 0.3 + 1e-12:
        out.append("Outside the paper's method: none of its windows (X_max ≤ 0.3) could be fitted.")
    w = f.windows
    at_bound = ""
    if w is not None and "at_bound" in w:
        prim = w[(w["X_max"] == f.X_max) & (w["L_min"] == f.L_min)]
        at_bound = str(prim["at_bound"].iloc[0]) if len(prim) else ""
    if at_bound and at_bound != "nan":
        names = {"sigma_c": "Σ_c", "nu": "ν", "beta_over_nu": "β/ν"}
        shown = ", ".join(names.get(x.strip(), x.strip()) for x in at_bound.split(","))
        out.append(
            f"The best {shown} sits at the edge of the search box: a bound there, so only the other end of its "
            "interval is measured."
        )
    excluded = getattr(f, "points_excluded", None)
    if excluded is None:
        out.append("Points left out by the fit's rules: not computed.")
    elif len(excluded):
        out.append(f"{len(excluded)} point(s) left out by the fit's rules (see Fit details).")
    return out


def _cost(a) -> str:
    c = a.counts
    valued = c["ms"] + c["censored"]
    core = (a.run_core_seconds + a.prep_core_seconds) / 3600
    text = f"{c['named']} runs"
    if c["pending"]:
        text += f" ({c['pending']} not run yet)"
    text += f", {c['censored']} of {valued} with a value censored"
    if c["failed"]:
        text += f", {c['failed']} failed"
    return text + f"; {core:.2g} core-hours"


def _more_data(geometry: str, plan) -> str:
    line = (plan or {}).get(geometry)
    if line:
        return f"What more data would buy: {line}"
    return "What more data would buy: not computed (no study planner has been run)."


def headline(a, comparison, figures, titles: dict, plan=None) -> dict:
    """The first-screen block of one geometry (see the module docstring).

    Parameters
    ----------
    a : StudyAnalysis.
    comparison : DataFrame of :func:`~grainshear.report.comparison.comparison_table`.
    figures : list of figure dicts of :func:`~grainshear.report.context.figure_rows`.
    titles : geometry -> its title ("3D simple shear").
    plan : dict geometry -> one line of a planner's prediction, or None.
    """
    numbers = _numbers(a, comparison)
    cls, summary = _summary(a, numbers)
    c = verdict_of(a, comparison)
    ccls, ctext = consistency_text(c)
    if a.fit is None:
        badge = ("disagrees", "no fit")
    elif c is not None:
        badge = (
            ccls,
            {"agrees": "consistent with the paper", "disagrees": "not consistent with the paper"}.get(
                ccls, "no verdict"
            ),
        )
    else:
        badge = (cls, {"agrees": "agrees", "disagrees": "disagrees"}.get(cls, "undecided"))
    if a.fit is not None and not getattr(a.fit, "reliable", True):
        # the verdict is read from a fit that says it cannot be trusted: the badge says so, not only the details
        badge = ("unknown", f"{badge[1]}, from a fit that is not reliable")
    by_name = {f["name"]: f for f in figures}
    return {
        "geometry": a.geometry,
        "title": titles.get(a.geometry, a.geometry),
        "numbers": numbers,
        "verdict_class": badge[0],
        "verdict_label": badge[1],
        "summary": summary,
        "consistency_class": ccls,
        "consistency": ctext,
        "agreement": None if c is None else c.to_dict(),
        "fit_flags": _fit_flags(a),
        "figures": [by_name[n] for n in headline_names(a.geometry) if n in by_name],
        "cost": _cost(a),
        "more_data": _more_data(a.geometry, plan),
    }


__all__ = [
    "CRITICAL",
    "NOT_COMPUTED",
    "consistency_text",
    "format_interval",
    "headline",
    "published_values",
    "verdict_of",
]
