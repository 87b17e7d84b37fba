"""The one consistency rule: does this study's (Sigma_c, nu, beta/nu) agree with a published one?

Both uncertainties count. Ours comes from the fit: each parameter's 95 % interval (profile chi^2, united with
the bootstrap's percentiles when there is one) read as a standard deviation on each side, sigma_- = (best -
low) / 1.96 and sigma_+ = (high - best) / 1.96, the side facing the published value used, and the correlations
of the three from the fit's covariance. The published one comes from its quoted errors, taken as independent
standard deviations (the paper gives no covariance). With d = ours - published,

    chi^2 = d^T (D R D + diag(err_paper^2))^-1 d,    D = diag(sigma_side), R the fit's correlation matrix,

with k degrees of freedom, k the parameters this study measures, and one p-value, chi^2_k's survival function.
The verdict is "consistent" when p >= 0.05.

Per parameter, the same numbers alone: z = d / sqrt(sigma_side^2 + err_paper^2), "inside" when |z| <= 1.96 (the
published value lies inside our 95 % interval widened by the paper's error), "outside" otherwise. A parameter
whose 95 % interval reaches the search box (or is unbounded) on the side facing the published value is "not a
measurement" there: it gets no z and is left out
of the joint test (k counts the others; with k = 0 there is no verdict). When the per-parameter verdicts and the
joint one read differently (each inside but the three together not consistent, or one outside but the three
together consistent), :attr:`Agreement.sentence` says so in one sentence.

Dimensionless throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError

__all__ = [
    "INSIDE",
    "LEVEL",
    "NOT_A_MEASUREMENT",
    "OUTSIDE",
    "PARAMETERS",
    "Agreement",
    "agreement",
    "check_published",
]

#: the critical values a comparison names
PARAMETERS = ("sigma_c", "nu", "beta_over_nu")
#: the test's size: "not consistent" when p < LEVEL
LEVEL = 0.05
#: the 97.5 % point of the standard normal: a 95 % interval is +- Z95 standard deviations
Z95 = 1.959963984540054
#: the per-parameter verdicts, one vocabulary in every geometry
INSIDE, OUTSIDE, NOT_A_MEASUREMENT = (
    "inside",
    "outside",
    "the interval reaches the box: not a measurement",
)
_SYMBOL = {"sigma_c": "Sigma_c", "nu": "nu", "beta_over_nu": "beta/nu"}


@dataclass(frozen=True)
class Agreement:
    """The verdict of :func:`agreement`.

    Attributes
    ----------
    chi2 : float
        The joint chi^2 (nan when no parameter is measured).
    dof : int
        Its degrees of freedom: the parameters measured (0: no verdict).
    p_value : float
        chi^2_dof's survival function at ``chi2`` (nan when dof = 0).
    consistent : bool or None
        ``p_value >= LEVEL``; None when dof = 0.
    parameters : dict
        Per parameter: ``ours``, ``ours_ci95``, ``published``, ``published_err``, ``sigma`` (our standard
        deviation on the side facing the published value; None when not a measurement), ``z`` and
        ``verdict`` (:data:`INSIDE`, :data:`OUTSIDE` or :data:`NOT_A_MEASUREMENT`).
    sentence : str
        The verdict in one sentence, saying when the per-parameter and joint verdicts read differently.
    level : float
    """

    chi2: float
    dof: int
    p_value: float
    consistent: bool | None
    parameters: dict = field(default_factory=dict)
    sentence: str = ""
    level: float = LEVEL

    @property
    def verdict(self) -> str:
        """ "consistent", "not consistent" or "no verdict"."""
        if self.consistent is None:
            return "no verdict"
        return "consistent" if self.consistent else "not consistent"

    def to_dict(self) -> dict:
        """JSON-ready."""

        def f(v):
            return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None

        return {
            "rule": "joint chi^2 of ours - published with both uncertainties (see grainshear.analysis.agreement)",
            "verdict": self.verdict,
            "consistent": self.consistent,
            "p_value": f(self.p_value),
            "chi2": f(self.chi2),
            "dof": int(self.dof),
            "level": self.level,
            "sentence": self.sentence,
            "parameters": {
                n: {k: (f(v) if isinstance(v, float) else v) for k, v in p.items()}
                for n, p in self.parameters.items()
            },
        }


def check_published(published) -> dict:
    """``{name: (value, err)}`` for the three parameters, from a dict of ``(value, err)`` pairs, of
    ``{"value": ..., "err": ...}`` dicts (a paper-values.toml section), or of bare values (err 0).

    A ParameterError names a missing, unknown or bad entry.
    """
    if not isinstance(published, dict):
        raise ParameterError(f"published values must be a dict of {', '.join(PARAMETERS)}")
    missing = [p for p in PARAMETERS if p not in published]
    if missing:
        raise ParameterError(f"published value(s) missing for {', '.join(missing)}")
    out = {}
    for name in PARAMETERS:
        v = published[name]
        if isinstance(v, dict):
            v = (v.get("value"), v.get("err", 0.0))
        elif not isinstance(v, (tuple, list)):
            v = (v, 0.0)
        try:
            val, err = float(v[0]), float(0.0 if v[1] is None else v[1])
        except (TypeError, ValueError, IndexError) as exc:
            raise ParameterError(f"published {name} must be a number with an error (got {v!r})") from exc
        if not (math.isfinite(val) and math.isfinite(err) and err >= 0):
            raise ParameterError(f"published {name} must be finite with err >= 0 (got {val}, {err})")
        out[name] = (val, err)
    return out  # other keys of a paper section (L, phi_J, ...) are not compared


def _interval(fit, name: str) -> tuple[float | None, float | None, bool, bool]:
    """(low, high, open low, open high) of the fit's 95 % interval of ``name``: open where it reaches the
    search box or is unbounded."""
    ci = _get(fit, "ci95") or {}
    iv = ci.get(name) if isinstance(ci, dict) else None
    if iv is None:
        iv = _get(fit, f"{name}_ci95")
    if iv is None:
        return None, None, True, True
    lo, hi = iv
    ol, oh = lo is None, hi is None
    opened = _get(fit, "open_intervals")
    if isinstance(opened, dict) and name in opened:
        ol, oh = ol or bool(opened[name][0]), oh or bool(opened[name][1])
    prof = _get(fit, "profile_ci")
    if opened is None and isinstance(prof, dict) and "95" in prof and prof["95"].get(name) is not None:
        p = prof["95"][name]
        ol, oh = ol or bool(getattr(p, "open_low", False)), oh or bool(getattr(p, "open_high", False))
    return lo, hi, ol, oh


def _get(obj, name, default=None):
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def agreement(
    fit, published, *, symbols: dict | None = None, name: str = "the published values"
) -> Agreement:
    """This study's critical values against published ones, both uncertainties counted (module docstring).

    Parameters
    ----------
    fit : FitResult (or a fit's JSON dict with the same keys)
        Needs its 95 % intervals (``ci95``) and ``covariance`` (a dict without one: no correlations).
    published : dict
        ``{"sigma_c": (value, err), "nu": ..., "beta_over_nu": ...}`` or a paper-values.toml section.
    symbols : dict, optional
        How the sentence writes each parameter (default Sigma_c, nu, beta/nu).
    name : str, optional
        How the sentence names the published values.

    Returns
    -------
    Agreement
    """
    pub = check_published(published)
    best = {n: float(_get(fit, n)) for n in PARAMETERS}
    cov = _get(fit, "covariance")
    cov = None if cov is None else np.asarray(cov, dtype=float)
    if cov is not None and cov.shape[0] >= 3:
        c3 = cov[:3, :3]
        sd = np.sqrt(np.clip(np.diag(c3), 1e-300, None))
        R = c3 / np.outer(sd, sd)
        R = np.where(np.isfinite(R), R, 0.0)
        np.fill_diagonal(R, 1.0)
    else:
        R = np.eye(3)
    params: dict = {}
    used: list[int] = []
    sig_side: list[float] = []
    for i, n in enumerate(PARAMETERS):
        lo, hi, ol, oh = _interval(fit, n)
        pv, pe = pub[n]
        row: dict = {
            "ours": best[n],
            "ours_ci95": None if lo is None and hi is None else [lo, hi],
            "published": pv,
            "published_err": pe,
            "sigma": None,
            "z": None,
        }
        below = pv < best[n]  # the side of our interval that faces the published value
        end = lo if below else hi
        if (ol if below else oh) or end is None:
            row["verdict"] = NOT_A_MEASUREMENT
        else:
            s = max(abs(best[n] - float(end)) / Z95, 0.0)
            tot = math.hypot(s, pe)
            z = (best[n] - pv) / tot if tot > 0 else (0.0 if best[n] == pv else math.inf)
            row.update(sigma=s, z=float(z), verdict=INSIDE if abs(z) <= Z95 else OUTSIDE)
            used.append(i)
            sig_side.append(s)
        params[n] = row
    k = len(used)
    if k == 0:
        return Agreement(
            math.nan,
            0,
            math.nan,
            None,
            params,
            "No verdict: no critical value is measured (each 95 % interval reaches the search box).",
        )
    D = np.diag(sig_side)
    Rk = R[np.ix_(used, used)]
    C = D @ Rk @ D + np.diag([pub[PARAMETERS[i]][1] ** 2 for i in used])
    d = np.array([best[PARAMETERS[i]] - pub[PARAMETERS[i]][0] for i in used])
    try:
        chi2 = float(d @ np.linalg.solve(C, d))
    except np.linalg.LinAlgError:
        chi2 = float(d @ np.linalg.pinv(C) @ d)
    from scipy import stats  # here: scipy.stats costs 0.7 s to import

    p = float(stats.chi2.sf(chi2, k))
    ok = p >= LEVEL
    return Agreement(
        chi2, k, p, ok, params, _sentence(params, ok, p, k, {**_SYMBOL, **(symbols or {})}, name)
    )


def _sentence(params: dict, ok: bool, p: float, k: int, sym: dict, who: str) -> str:
    names = [n for n in PARAMETERS if params[n]["verdict"] != NOT_A_MEASUREMENT]
    outside = [sym[n] for n in names if params[n]["verdict"] == OUTSIDE]
    unmeasured = [sym[n] for n in PARAMETERS if params[n]["verdict"] == NOT_A_MEASUREMENT]
    which = ", ".join(sym[n] for n in names)
    head = f"{'Consistent' if ok else 'Not consistent'} with {who} (p = {p:.2g}, {which} together, both uncertainties counted)"
    if not ok and not outside and k > 1:
        head += (
            ": each value alone lies within its band, but not the "
            f"{k} together (their correlations and combined distance reject them)"
        )
    elif ok and outside:
        head += (
            f": {', '.join(outside)} alone lies outside its 95 % band, which one value in "
            f"{k} does by chance often enough that the {k} together still agree"
        )
    elif not ok and outside:
        head += f": {', '.join(outside)} outside " + (
            "its 95 % band" if len(outside) == 1 else "their 95 % bands"
        )
    if unmeasured:
        its = "its 95 % interval reaches" if len(unmeasured) == 1 else "their 95 % intervals reach"
        head += f"; {', '.join(unmeasured)} not measured ({its} the search box)"
    return head + "."
