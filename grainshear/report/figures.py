"""Every figure of the report, drawn from the analyses of a study, with its caption; or why it is missing.

Figures the paper has carry its numbering (``fig2a`` ... ``fig10``); the views the paper describes but does
not show (P(gamma_ms) in 2D, the 2D window scan, microstructure in 2D, ...) are named ``extra_<geometry>_*``.
Each is written as PNG and PDF.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..status import RunStatus
from ..study.paper import PAPER_SECTIONS

logger = logging.getLogger(__name__)

#: relative position of the two Sigma of Fig. 2(a, b): |Sigma - Sigma_c|/Sigma_c as near to this as the
#: study allows, one below and one above Sigma_c
DISTRIBUTION_X = 0.25


@dataclass(frozen=True)
class FigureEntry:
    """One figure of the report.

    name : file stem (e.g. "fig2d"); geometry : its geometry; paper_ref : "Fig. 2(d)" or "" (not in the
    paper); title : a short title; caption : what it shows, with the values used; files : paths relative to
    the report directory (PNG first), empty when skipped; skipped : None, or why it could not be drawn.
    """

    name: str
    geometry: str
    paper_ref: str
    title: str
    caption: str
    files: tuple = field(default=())
    skipped: str | None = None


def _num(v, e=None) -> str:
    from .comparison import format_value

    return format_value(v, e)


def _fit_caption(a) -> str:
    f = a.fit
    sym = "Σ'" if a.geometry == "riverbed" else "Σ"
    beta = "β'" if a.geometry == "riverbed" else "β"
    return (
        f"{sym}_c = {_num(f.sigma_c, f.sigma_c_err)}, ν = {_num(f.nu, f.nu_err)}, "
        f"{beta}/ν = {_num(f.beta_over_nu, f.beta_over_nu_err)} (this study's fit, window X_max = "
        f"{f.X_max:g}, L_min = {f.L_min:g}, χ²/n = {f.chi2_per_dof:.3g})"
    )


def _paper_collapse(a, paper: dict) -> str:
    """The paper's own collapse values beside its fitted ones, both from the one paper-values table (they
    differ in the paper itself: its figure captions round differently from its fit)."""
    sec = paper.get(PAPER_SECTIONS[a.geometry], {})
    names = ("sigma_c", "nu", "beta_over_nu")
    fitted = ", ".join(
        f"{n} = {sec[n]['value']:g} ± {sec[n]['err']:g}" for n in names if isinstance(sec.get(n), dict)
    )
    for k, v in sec.items():
        if k.startswith("collapse_used_in_fig") and isinstance(v, dict):
            return (
                f" The paper's collapse (its Fig. {k.removeprefix('collapse_used_in_fig')}) used "
                + ", ".join(f"{n} = {v[n]:g}" for n in names if n in v)
                + (f"; its fit gives {fitted} (the values the comparison uses)" if fitted else "")
                + "."
            )
    return ""


def pick_sigmas(sigmas, sigma_c: float, x: float = DISTRIBUTION_X) -> tuple[float | None, float | None]:
    """The measured Sigma below and above ``sigma_c`` nearest to sigma_c (1 -+ x) (None when a side is
    empty)."""
    s = np.unique(np.asarray(sigmas, dtype=float))
    below, above = s[s < sigma_c], s[s > sigma_c]
    lo = float(below[np.argmin(np.abs(below - sigma_c * (1 - x)))]) if below.size else None
    hi = float(above[np.argmin(np.abs(above - sigma_c * (1 + x)))]) if above.size else None
    return lo, hi


def _refs(geometry: str) -> dict:
    """Paper figure numbers of each view of ``geometry`` ("" where the paper has none)."""
    if geometry == "shear3d":
        return {
            "dist_below": "Fig. 2(a)",
            "dist_above": "Fig. 2(b)",
            "mean": "Fig. 2(c)",
            "collapse": "Fig. 2(d)",
            "phi": "Fig. 5",
            "aniso": "Fig. 6(b-d, f-h)",
            "single": "Fig. 7(a)",
            "scan": "Fig. 8",
            "ltilde": "Fig. 10",
        }
    if geometry == "shear2d":
        return {"mean": "Fig. 3(a)", "collapse": "Fig. 3(b)"}
    return {"mean": "Fig. 4(a)", "collapse": "Fig. 4(b)", "single": "Fig. 7(b)", "scan": "Fig. 9"}


_PAPER_NAMES = {
    "Fig. 2(a)": "fig2a",
    "Fig. 2(b)": "fig2b",
    "Fig. 2(c)": "fig2c",
    "Fig. 2(d)": "fig2d",
    "Fig. 3(a)": "fig3a",
    "Fig. 3(b)": "fig3b",
    "Fig. 4(a)": "fig4a",
    "Fig. 4(b)": "fig4b",
    "Fig. 5": "fig5",
    "Fig. 6(b-d, f-h)": "fig6",
    "Fig. 7(a)": "fig7a",
    "Fig. 7(b)": "fig7b",
    "Fig. 8": "fig8",
    "Fig. 9": "fig9",
    "Fig. 10": "fig10",
}


def headline_names(geometry: str) -> tuple[str, str]:
    """The file stems of the two figures that carry a geometry's result: the mean against N and the
    two-branch collapse (``("fig2c", "fig2d")`` in 3D shear)."""
    refs = _refs(geometry)
    return _PAPER_NAMES[refs["mean"]], _PAPER_NAMES[refs["collapse"]]


def figure_plan(a, paper: dict) -> list[tuple[str, str, str, str, object]]:
    """The figures of one geometry: (name, paper_ref, title, caption, draw), ``draw()`` returning a Figure.

    Raises nothing: a view that needs what is missing (the fit, MS runs) is planned with a draw that raises
    ParameterError, so that the report says why it is missing.
    """
    from ..plots import figures as F
    from ..plots import microstructure as M

    g = a.geometry
    lab = F.labels(g)
    refs = _refs(g)
    obs = "δ_ms" if g == "riverbed" else "γ_ms"
    sym = "Σ'" if g == "riverbed" else "Σ"
    dev = f"|{sym} − {sym}_c|"
    fit = a.fit
    plan = []

    def add(view, title, caption, draw):
        ref = refs.get(view, "")
        name = _PAPER_NAMES[ref] if ref else f"extra_{g}_{view}"
        plan.append((name, ref, f"{lab.title}: {title}", caption, draw))

    def need_fit():
        if fit is None:
            # the fit's error is said once, in the report's fit section and the run's log, not per figure
            raise ParameterError("no critical fit (the report's fit section says why)")
        return fit

    def need_points():
        if a.points is None:
            raise ParameterError(a.fit_error or "no ensemble statistics")
        return a.points

    def finite_points():
        need_points()
        if a.finite_points.empty:
            raise ParameterError(f"no point has a finite, positive ⟨{obs}⟩⁻¹ and error")
        return a.finite_points

    # Fig. 2(a, b): P(gamma_ms) at one Sigma below and one above Sigma_c
    sc = fit.sigma_c if fit is not None else None
    if sc is None and a.points is not None:
        sc = float(np.median(np.unique(a.points["sigma"])))
    lo, hi = pick_sigmas(a.runs["sigma"], sc) if sc is not None and not a.runs.empty else (None, None)
    where = "the fitted" if fit is not None else "the median Σ standing in for (no fit)"
    for view, s, side in (("dist_below", lo, "below"), ("dist_above", hi, "above")):

        def draw(s=s, side=side):
            if s is None:
                raise ParameterError(f"no measured {sym} {side} {sym}_c")
            return F.fig2ab_distribution(a.runs, s, geometry=g).figure

        at = f"{s:g}" if s is not None else "—"
        add(
            view,
            f"P({obs}) {side} {sym}_c",
            (
                f"Distribution P({obs}) at {sym} = {at} ({side} {where} {sym}_c) for each L, normalised by every run "
                f"(censored ones included); dashed: the exponential ⟨{obs}⟩⁻¹ exp(−{obs}/⟨{obs}⟩) with the "
                "censored-exponential mean."
            ),
            draw,
        )

    # Fig. 2(c), 3(a), 4(a)
    split = (
        f", with the fitted {sym}_c = {fit.sigma_c:.4g}."
        if fit is not None
        else "; no fit, so every line is solid."
    )
    add(
        "mean",
        f"⟨{obs}⟩ against N",
        (
            f"Mean ⟨{obs}⟩ against {lab.n_label.replace(' ', '')} for each {sym}; error bars: standard error of the "
            f"mean (censored points: exponential maximum-likelihood mean and its error). Solid (dashed): "
            f"{dev}/{sym}_c below (above) 0.5{split}"
        ),
        lambda: (
            F.fig2c_mean_strain(need_points(), geometry=g, sigma_c=sc if fit is not None else None).figure
        ),
    )

    # Fig. 2(d), 3(b), 4(b); Fig. 7; Figs. 8, 9; Fig. 10
    cap = f" {_fit_caption(a)}." if fit is not None else ""
    add(
        "collapse",
        "two-branch collapse (Eq. 7)",
        (
            f"⟨{obs}⟩⁻¹/{dev}^β against L⁻¹/{dev}^ν, one colour per L; filled: {sym} < {sym}_c (f−), open: "
            f"{sym} > {sym}_c (f+).{cap}{_paper_collapse(a, paper)} Inset: ⟨{obs}⟩⁻¹ against {sym} per L with the "
            f"large-system limit A{dev}^β (dashed), A the mean of f− over the lower third of its L⁻¹/{dev}^ν."
        ),
        lambda: F.fig2d_collapse(finite_points(), need_fit(), geometry=g).figure,
    )
    add(
        "single",
        "single-branch collapse (Eq. B1)",
        (
            f"⟨{obs}⟩⁻¹ L^(β/ν) against u = ({sym} − {sym}_c) L^(1/ν), one colour per L, with the fitted cubic "
            f"ln g(u) (line) over the fitted window; open symbols lie outside that window.{cap}"
        ),
        lambda: F.fig7_single_branch(finite_points(), need_fit(), geometry=g).figure,
    )
    add(
        "scan",
        "critical values against L_min (App. B)",
        (
            f"LM fits of each window X = {dev}/{sym}_c < X_max, L ≥ L_min: (a) ν, (b) {sym}_c, (c) β/ν with "
            "one-standard-deviation error bars, (d) χ²/n; star: the window whose values are reported. Windows "
            "with fewer than 14 points are not fitted and not drawn."
        ),
        lambda: F.fig8_window_scan(need_fit().windows, geometry=g, primary=(fit.X_max, fit.L_min)),
    )
    add(
        "ltilde",
        f"⟨{obs}⟩⁻¹ at constant L̃⁻¹ (App. C)",
        (
            f"⟨{obs}⟩⁻¹ against {sym} at constant L̃⁻¹ = L⁻¹/{dev}^ν (data interpolated in ln L between the "
            f"measured sizes), with the curves A{dev}^β, A = f±(L̃⁻¹) from the fitted g (drawn only where g is not "
            f"extrapolated); dashed: the large-system limit.{cap}"
        ),
        lambda: F.fig10_constant_ltilde(finite_points(), need_fit(), geometry=g).figure,
    )

    if getattr(a, "increments", None) is not None and len(a.increments):

        def draw_incremental():
            from ..analysis import ensemble_stats
            from ..analysis.incremental import path_observations
            from ..plots.incremental import fig_incremental

            v = a.value
            paths = path_observations(a.increments, sigma=a.spec.sigma, value=v)
            cumulative = ensemble_stats(paths.drop(columns=f"delta_{v}"), value=v)
            increments = ensemble_stats(paths.drop(columns=v), value=f"delta_{v}")
            symbol = r"\delta_{\rm ms}" if g == "riverbed" else r"\gamma_{\rm ms}"
            return fig_incremental(
                increments, cumulative, None, obs=symbol, sigma_step=a.spec.params.get("sigma_step")
            )

        add(
            "incremental",
            f"the incremental protocol: per-step and cumulative ⟨{obs}⟩",
            (
                f"{sym} raised in steps of {a.spec.params.get('sigma_step')} on each packing, each step run to "
                f"MS: (a) the per-step increment ⟨Δ{obs}⟩ against {sym} per L; (b) the cumulative ⟨{obs}⟩ "
                f"from the {sym} = 0 packing. A path that flowed stays in as a censored observation."
            ),
            draw_incremental,
        )

    def draw_regions():
        from ..plots.confidence import fig_confidence_regions

        section = paper.get(PAPER_SECTIONS[g], {})
        point = {k: section[k]["value"] for k in ("sigma_c", "nu", "beta_over_nu") if k in section}
        return fig_confidence_regions(need_fit(), point if len(point) == 3 else None, geometry=g)

    add(
        "regions",
        "joint confidence regions, the paper's point marked",
        (
            f"Joint 68 % and 95 % regions of ({sym}_c, ν) and ({sym}_c, β/ν) from the profile of χ² on the "
            "fitted window (the third value profiled out); star: the paper's values."
        ),
        draw_regions,
    )

    # Figs. 5, 6: simple shear only
    if a.spec.geometry == "shear":
        ms = a.table[a.table["status"] == RunStatus.MS] if "status" in a.table else a.table

        def need_ms():
            if ms.empty or "phi_ms" not in ms:
                raise ParameterError("no run ended at an MS packing")
            return ms

        jam = a.micro.get("jamming")
        jam_text = (
            f"fitted φ_J = {_num(jam.phi_J, jam.phi_J_err)}, ν_J = {_num(jam.nu_J, jam.nu_J_err)}"
            if jam is not None and not isinstance(jam, str)
            else f"jamming fit not possible: {jam}"
        )
        add(
            "phi",
            "packing fraction of MS packings",
            (
                "(a) φ_ms against Σ per L; (b) φ_ms against L per Σ with φ_J dashed; (b, inset, here its own panel) "
                f"φ_J − φ_ms against L on log axes with slope −1/ν_J; {jam_text}. Means over MS runs, error bars "
                "SEM."
            ),
            lambda: M.figure5(need_ms(), dim=a.spec.dim),
        )
        fab = a.micro.get("fabric_slope")
        fab_text = (
            f"fitted a = {_num(fab.a, fab.a_err)}"
            if fab is not None and not isinstance(fab, str)
            else f"fabric slope fit not possible: {fab}"
        )
        z = "; (d, h) λ_z, ρ_z" if a.spec.dim == 3 else ""
        add(
            "aniso",
            "stress and fabric anisotropy of MS packings",
            (
                f"(b) σ_xy/σ_yy and (f) R_xy/R_yy against Σ per L with the fitted −aΣ; (c, g) λ_x, ρ_x{z}. "
                f"{fab_text}. Means over MS runs, error bars SEM."
            ),
            lambda: M.figure6(need_ms(), dim=a.spec.dim),
        )
    return plan


def draw_figures(analyses: dict, fig_dir: str, paper: dict, rel: str = "figures") -> list[FigureEntry]:
    """Draw every planned figure of every geometry into ``fig_dir`` as PNG and PDF.

    Parameters
    ----------
    analyses : dict geometry -> StudyAnalysis.
    fig_dir : directory to write (created).
    paper : the parsed paper-values.toml (for the captions' published collapse values).
    rel : the path of ``fig_dir`` relative to the report, used in FigureEntry.files.

    Returns
    -------
    list of FigureEntry, paper figures first in the paper's order, then the extra ones. A figure that cannot
    be drawn (no fit, too few runs) is an entry with ``skipped`` set to the reason, never an exception.
    """
    from ..plots.style import save

    os.makedirs(fig_dir, exist_ok=True)
    entries = []
    for g, a in analyses.items():
        for name, ref, title, caption, draw in figure_plan(a, paper):
            try:
                fig = _styled(draw)
                paths = save(fig, os.path.join(fig_dir, name))
                files = tuple(f"{rel}/{os.path.basename(p)}" for p in paths)
                entries.append(FigureEntry(name, g, ref, title, caption, files))
            except (ParameterError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
                why = str(exc) if isinstance(exc, ParameterError) else f"{type(exc).__name__}: {exc}"
                logger.warning("figure %s not drawn: %s", name, why)
                entries.append(FigureEntry(name, g, ref, title, caption, (), why))
    order = list(_PAPER_NAMES.values())
    return sorted(entries, key=lambda e: (0, order.index(e.name)) if e.name in order else (1, 0))


def _styled(draw):
    from ..plots.style import figure_style

    with figure_style():
        return draw()


__all__ = ["DISTRIBUTION_X", "FigureEntry", "draw_figures", "figure_plan", "headline_names", "pick_sigmas"]
