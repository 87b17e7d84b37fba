"""grainshear: DEM of frictionless granular packings driven at fixed shear stress, their ensembles, and the
finite-size scaling of the yielding transition (Clark et al., PRE 97, 062901, 2018). Units: D = m = p = 1
(simple shear) or D = m = g' = 1 (riverbed); see :mod:`grainshear.units`.

What a notebook needs, loaded on first use (``import grainshear`` itself loads neither numba nor dask)::

    import grainshear as gs
    p = gs.ShearParams(dim=2, L=10, sigma=0.12, **gs.fast_settings("shear", 2))
    prep = gs.prepare_packing(p, seed=3)             # the Sigma = 0 MS packing
    run = gs.shear_to_ms(prep.packing, p, seed=3)    # run.gamma_ms, run.status (a gs.RunStatus)
    df = gs.load_results("runs/tiny-2d")             # the run table of a sweep directory
    stats = gs.ensemble_stats(df)                    # per-point ensemble statistics
    fits = gs.fit_source("runs/tiny-2d", compare="paper")  # what `grainshear fit DIR --compare paper` does
    rec = gs.run_to_dir(p, "runs/x", seed=3)         # what `grainshear run` does: files and result.json
    gs.merge("runs/big", ["runs/laptop", "runs/cluster"])  # what `grainshear merge` does
    batch = gs.plan_batch("study.toml", df, 2.0)      # `grainshear plan study.toml --from DIR --budget 2`
"""

from __future__ import annotations

import importlib

from ._version import __version__

#: public name -> the module that defines it (imported on first access, PEP 562)
_EXPORTS = {
    "ShearParams": ".params",
    "RiverbedParams": ".params",
    "fast_settings": ".params",
    "params_from_dict": ".params",
    "Packing": ".model.state",
    "prepare_packing": ".protocols",
    "iter_prepare": ".protocols",
    "shear_to_ms": ".protocols",
    "iter_shear": ".protocols",
    "measure_packing": ".measure",
    "run_sweep": ".sweep",
    "SweepSpec": ".sweep",
    "load_results": ".sweep",
    "ensemble_stats": ".analysis",
    "fit_critical": ".analysis",
    "FitOptions": ".analysis",
    "fit_source": ".study.source_fit",
    "RunStatus": ".status",
    "run_to_dir": ".rundir",
    "resume_run": ".rundir",
    "RunRecord": ".rundir",
    "export_runs": ".export",
    "merge": ".study.merge",
    "plan_batch": ".study.planner.lookahead",
}

__all__ = [  # grouped as _EXPORTS
    "__version__",
    "ShearParams",
    "RiverbedParams",
    "fast_settings",
    "params_from_dict",
    "Packing",
    "prepare_packing",
    "iter_prepare",
    "shear_to_ms",
    "iter_shear",
    "measure_packing",
    "run_sweep",
    "SweepSpec",
    "load_results",
    "ensemble_stats",
    "fit_critical",
    "FitOptions",
    "fit_source",
    "RunStatus",
    "run_to_dir",
    "resume_run",
    "RunRecord",
    "export_runs",
    "merge",
    "plan_batch",
]
assert set(__all__) == {"__version__", *_EXPORTS}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
