"""The fit warnings of every geometry grouped by kind: each kind said once in plain words, with how many
windows or points it concerns per geometry, and the verbatim per-window detail kept for a folded view.

The warnings are the strings of :attr:`grainshear.analysis.FitResult.warnings`; a warning of a kind not
listed in :data:`KINDS` becomes its own kind, named by its first clause, so nothing is ever dropped.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

#: (key, pattern on the warning text, what the kind means in plain words), in the order they are shown
KINDS = (
    (
        "few_points",
        r"too few points",
        "windows with too few points to fit the 7 parameters (fewer than 14): not fitted",
    ),
    (
        "all_censored",
        r"every run censored",
        "points whose every run was censored: left out (a higher strain cap there would keep them)",
    ),
    (
        "censored",
        r"censored \(exponential MLE",
        "points more than 10 % censored: their mean is the exponential maximum-likelihood estimate",
    ),
    (
        "one_sided",
        r"no points on one side",
        "windows with no point on one side of the fitted critical stress: left out of the error's scatter",
    ),
    (
        "bound",
        r"at a parameter bound",
        "window fits that ended at a bound of the search box: left out of the error's scatter",
    ),
    (
        "unsettled",
        r"did not settle",
        "windows that never settled as the critical stress moved (they cycle between point sets)",
    ),
    (
        "outside_range",
        r"no window with 0\.1 <= X_max <= 0\.2",
        "none of the paper's windows (0.1 ≤ X_max ≤ 0.2) could be fitted: the values come from wider ones",
    ),
    (
        "poor_fit",
        r"no candidate window has chi2",
        "no window fits well (χ²/n above 2 in each): the scaling form does not describe the data within errors",
    ),
    (
        "no_scatter",
        r"only one window in the paper's range",
        "only one window in the paper's range fitted: the error has no scatter part",
    ),
    (
        "bootstrap",
        r"bootstrap",
        "few bootstrap resamplings gave a fit inside the bounds: the bootstrap error is unreliable",
    ),
    (
        "grid_edge",
        r"grid search: minimum on the edge",
        "the grid-search cross-check ended on the edge of its box",
    ),
    (
        "correction",
        r"the data ask for a correction to scaling",
        "the data ask for a correction to scaling (likelihood-ratio test at 5 %): the values are the corrected fit's",
    ),
    (
        "open_interval",
        r"reaches the search box on both sides",
        "a 95 % interval reaches the search box on both sides: the data do not bound that value",
    ),
    (
        "collapse",
        r"Houdayer-Hartmann collapse disagrees",
        "the model-light collapse (Houdayer-Hartmann) disagrees with the cubic fit by more than 2 σ",
    ),
    (
        "grid_lower",
        r"grid search found",
        "the grid search found a lower χ² than the fit: the fit may have stopped in a local minimum",
    ),
)


@dataclass
class WarningKind:
    """One kind of warning: ``key``, ``text`` (plain words), ``counts`` (geometry title -> how many windows,
    points or occurrences), ``details`` (list of (geometry title, the warning verbatim))."""

    key: str
    text: str
    counts: dict = field(default_factory=dict)
    details: list = field(default_factory=list)

    @property
    def total(self) -> int:
        return sum(self.counts.values())


def _count(warning: str) -> int:
    """How many windows or points a warning concerns: the windows it names, else its leading number, else 1."""
    windows = len(re.findall(r"\(X_max=", warning))
    if windows:
        return windows
    m = re.match(r"\D{0,40}?(\d+) (?:point|window)", warning)
    return int(m.group(1)) if m else 1


def kind_of(warning: str) -> tuple[str, str]:
    """(key, plain words) of a warning's kind; an unknown warning is its own kind, named by its first clause."""
    for key, pattern, text in KINDS:
        if re.search(pattern, warning):
            return key, text
    first = re.split(r"[:;(]", warning, maxsplit=1)[0].strip().rstrip(".")
    return f"other:{first}", first[:1].lower() + first[1:]


def group_warnings(warnings_by_geometry: dict) -> list[WarningKind]:
    """Group ``{geometry title: [warning, ...]}`` by kind, in the order of :data:`KINDS` (unknown kinds last).

    Examples
    --------
    >>> g = group_warnings({"2D": ["too few points (< 14) in 2 window(s), not fitted: (X_max=0.1, L_min=5): "
    ...                            "too few points (4 < 14); (X_max=0.1, L_min=6): too few points (3 < 14)"]})
    >>> [(k.key, k.counts) for k in g]
    [('few_points', {'2D': 2})]
    """
    kinds: dict[str, WarningKind] = {}
    for title, warnings in warnings_by_geometry.items():
        for w in warnings:
            key, text = kind_of(w)
            k = kinds.setdefault(key, WarningKind(key, text))
            k.counts[title] = k.counts.get(title, 0) + _count(w)
            k.details.append((title, w))
    order = [key for key, _, _ in KINDS]
    return sorted(kinds.values(), key=lambda k: (order.index(k.key) if k.key in order else len(order), k.key))


__all__ = ["KINDS", "WarningKind", "group_warnings", "kind_of"]
