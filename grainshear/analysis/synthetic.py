"""Synthetic ensembles with a known scaling form, to check a finite-size-scaling analysis end to end.

Runs are drawn as exponentials with mean 1/Y, Y = L^(-beta/nu) g((Sigma - Sigma_c) L^(1/nu)) and a g of known
shape, so that a fit's output can be compared with the truth. All quantities are dimensionless; L in D.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import ParameterError

__all__ = [
    "PAPER_2D",
    "PAPER_2D_PUBLISHED",
    "crossover_g",
    "realistic_runs",
    "synthetic_points",
    "synthetic_runs",
    "synthetic_y",
]


def _paper_2d() -> dict:
    """The paper's 2D simple-shear (Sigma_c, nu, beta/nu) with their errors, from the one table of published
    values shipped with the package (grainshear/data/paper-values.toml, section simple_shear_2d)."""
    import tomllib
    from importlib import resources

    with (resources.files("grainshear") / "data" / "paper-values.toml").open("rb") as fh:
        sec = tomllib.load(fh)["simple_shear_2d"]
    return {n: (float(sec[n]["value"]), float(sec[n]["err"])) for n in ("sigma_c", "nu", "beta_over_nu")}


#: critical values of 2D simple shear (Clark et al. 2018, Sec. III A) with their quoted errors
PAPER_2D_PUBLISHED = _paper_2d()
#: the same values alone, used as defaults of the synthetic studies
PAPER_2D = {n: v for n, (v, _) in PAPER_2D_PUBLISHED.items()}
#: the paper's 2D sizes (L from 7 to 40) and a Sigma grid from 0.05 to 0.2 in steps of 0.005
DEFAULT_L = (7, 10, 14, 20, 28, 40)
DEFAULT_SIGMA = tuple(np.round(np.arange(0.05, 0.2 + 1e-9, 0.005), 4))


def crossover_g(u, beta: float, amplitude: float = 30.0, width: float = 0.1) -> np.ndarray:
    """A single-branch scaling function with the asymptotics Eq. (7) requires.

    Parameters
    ----------
    u : array_like of float, dimensionless
        (Sigma - Sigma_c) L^(1/nu).
    beta : float, dimensionless
        The exponent beta = (beta/nu) nu.
    amplitude : float, optional
        A in g = A (sqrt(u^2 + w^2) - u)^beta.
    width : float, optional, > 0
        w, the crossover scale in u.

    Returns
    -------
    g : ndarray, dimensionless

    Notes
    -----
    g(u) = A (sqrt(u^2 + w^2) - u)^beta. For u -> -inf, g ~ A (2|u|)^beta, so
    Y -> 2^beta A |Sigma - Sigma_c|^beta independent of L (f- tends to the constant 2^beta A); for u -> +inf,
    g ~ A (w^2 / 2u)^beta -> 0, so Y -> 0 as L grows above Sigma_c (f+ -> 0). ln g is smooth but not a
    polynomial, so a cubic fit is only an approximation, as with real data.
    """
    if not width > 0:
        raise ParameterError(f"width must be > 0 (got {width})")
    u = np.asarray(u, dtype=float)
    return amplitude * (np.sqrt(u**2 + width**2) - u) ** beta


def synthetic_y(
    sigma, L, sigma_c: float, nu: float, beta_over_nu: float, *, amplitude: float = 30.0, width: float = 0.1
) -> np.ndarray:
    """Exact Y = L^(-beta/nu) g(u) for :func:`crossover_g`; ``sigma`` and ``L`` broadcast."""
    if not nu > 0:
        raise ParameterError(f"nu must be > 0 (got {nu})")
    sigma = np.asarray(sigma, dtype=float)
    L = np.asarray(L, dtype=float)
    u = (sigma - sigma_c) * L ** (1.0 / nu)
    return L ** (-beta_over_nu) * crossover_g(u, beta_over_nu * nu, amplitude, width)


def _design(sigma, L):
    sig = np.asarray(DEFAULT_SIGMA if sigma is None else sigma, dtype=float)
    Ls = np.asarray(DEFAULT_L if L is None else L, dtype=float)
    S, LL = np.meshgrid(sig, Ls, indexing="ij")
    return S.ravel(), LL.ravel()


def _exponential_runs(sigma_c, nu, beta_over_nu, L, sigma, n_runs, seed, amplitude, width):
    """(Sigma, L, Y, values) of every point of the design: the exact Y of the scaling form and ``n_runs``
    exponential values of mean 1/Y at each point, one row per point (ParameterError for n_runs < 2)."""
    if int(n_runs) < 2:
        raise ParameterError(f"n_runs must be >= 2 (got {n_runs})")
    S, LL = _design(sigma, L)
    Y = synthetic_y(S, LL, sigma_c, nu, beta_over_nu, amplitude=amplitude, width=width)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    return S, LL, Y, rng.exponential(1.0, size=(S.size, int(n_runs))) / Y[:, None]


def synthetic_runs(
    *,
    sigma_c: float = PAPER_2D["sigma_c"],
    nu: float = PAPER_2D["nu"],
    beta_over_nu: float = PAPER_2D["beta_over_nu"],
    L=None,
    sigma=None,
    n_runs: int = 200,
    strain_cap: float | None = None,
    seed: int = 0,
    amplitude: float = 30.0,
    width: float = 0.1,
) -> pd.DataFrame:
    """A run table (one row per run) drawn from the known scaling form.

    Parameters
    ----------
    sigma_c, nu, beta_over_nu : float, dimensionless
        The truth (default: the paper's 2D simple-shear values).
    L : sequence of int, optional, in D
        Box edges (default 7, 10, 14, 20, 28, 40).
    sigma : sequence of float, optional, dimensionless
        Stress ratios (default 0.05 to 0.2 in steps of 0.005).
    n_runs : int, optional
        Runs per (sigma, L) point (the paper: 200).
    strain_cap : float, optional, dimensionless
        Runs whose gamma_ms exceeds it are recorded as censored at the cap (the spec's gamma_cap is 10).
    seed : int, optional
    amplitude, width : float, optional
        Shape of g (:func:`crossover_g`).

    Returns
    -------
    pandas.DataFrame
        Columns L (int), sigma, gamma_ms, censored (bool); gamma_ms of each run is exponential with mean 1/Y.
    """
    S, LL, _, g = _exponential_runs(sigma_c, nu, beta_over_nu, L, sigma, n_runs, seed, amplitude, width)
    if strain_cap is not None and not strain_cap > 0:
        raise ParameterError(f"strain_cap must be > 0 (got {strain_cap})")
    cens = np.zeros(g.shape, dtype=bool)
    if strain_cap is not None:
        cens = g >= strain_cap
        g = np.where(cens, strain_cap, g)
    return pd.DataFrame(
        {
            "L": np.repeat(LL.astype(int), n_runs),
            "sigma": np.repeat(S, n_runs),
            "gamma_ms": g.ravel(),
            "censored": cens.ravel(),
        }
    )


def synthetic_points(
    *,
    sigma_c: float = PAPER_2D["sigma_c"],
    nu: float = PAPER_2D["nu"],
    beta_over_nu: float = PAPER_2D["beta_over_nu"],
    L=None,
    sigma=None,
    n_runs: int = 200,
    seed: int = 0,
    amplitude: float = 30.0,
    width: float = 0.1,
) -> pd.DataFrame:
    """A point table (L, sigma, y, y_err) from ``n_runs`` uncensored exponential runs per point.

    Y = 1/mean and e_Y = SEM/mean^2 exactly as :func:`~grainshear.analysis.ensemble_stats` computes them
    without censoring; drawing the runs as one array keeps this fast. Parameters as :func:`synthetic_runs`.

    Returns
    -------
    pandas.DataFrame
        Columns L, sigma, y, y_err, y_true (the exact Y).
    """
    S, LL, Y, g = _exponential_runs(sigma_c, nu, beta_over_nu, L, sigma, n_runs, seed, amplitude, width)
    mean = g.mean(axis=1)
    sem = g.std(axis=1, ddof=1) / np.sqrt(n_runs)
    return pd.DataFrame(
        {"L": LL.astype(int), "sigma": S, "y": 1.0 / mean, "y_err": sem / mean**2, "y_true": Y}
    )


def realistic_runs(
    *,
    sigma_c: float = PAPER_2D["sigma_c"],
    nu: float = PAPER_2D["nu"],
    beta_over_nu: float = PAPER_2D["beta_over_nu"],
    L=(7, 10, 14, 20),
    sigma=None,
    n_runs=60,
    strain_cap: float | None = 10.0,
    correction_b: float = 0.3,
    correction_omega: float = 1.0,
    n_non_exponential: int = 3,
    shape: float = 0.35,
    seed: int = 0,
    amplitude: float = 30.0,
    width: float = 0.1,
) -> pd.DataFrame:
    """A run table with the features of real studies: censoring, non-exponential points, a 1/L correction.

    Y = L^(-beta/nu) (1 + b L^(-omega)) g(u) with :func:`crossover_g`; each run exponential with mean 1/Y,
    except at ``n_non_exponential`` points drawn at random, whose runs are Gamma-distributed with the same
    mean and shape ``shape`` < 1 (over-dispersed, SD/mean = shape^-1/2, as the small-L points of real 2D
    studies); runs beyond ``strain_cap`` are censored there. ``n_runs`` is one count, or one per L.
    ``sigma`` defaults to 0.08-0.15 in steps of 0.005. Columns as :func:`synthetic_runs` plus ``shape``
    (1 for exponential points).
    """
    sig = np.round(np.arange(0.08, 0.15 + 1e-9, 0.005), 4) if sigma is None else np.asarray(sigma, float)
    S, LL = _design(sig, L)
    Y = synthetic_y(S, LL, sigma_c, nu, beta_over_nu, amplitude=amplitude, width=width)
    Y = Y * (1.0 + correction_b * LL ** (-correction_omega))
    counts = np.broadcast_to(np.asarray(n_runs, dtype=int), (len(np.atleast_1d(L)),))
    per_L = dict(zip(np.asarray(L, dtype=float), counts))
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    bad = set(rng.choice(S.size, size=min(int(n_non_exponential), S.size), replace=False).tolist())
    cols: dict[str, list[np.ndarray]] = {"L": [], "sigma": [], "gamma_ms": [], "censored": [], "shape": []}
    for i, (s_, L_, y) in enumerate(zip(S, LL, Y)):
        n = int(per_L[float(L_)])
        k = shape if i in bad else 1.0
        g = rng.gamma(k, 1.0 / (k * y), size=n)
        c = np.zeros(n, dtype=bool)
        if strain_cap is not None:
            c = g >= strain_cap
            g = np.where(c, strain_cap, g)
        cols["L"].append(np.full(n, int(L_)))
        cols["sigma"].append(np.full(n, s_))
        cols["gamma_ms"].append(g)
        cols["censored"].append(c)
        cols["shape"].append(np.full(n, k))
    return pd.DataFrame({k: np.concatenate(v) for k, v in cols.items()})
