"""The package's public face: every name of ``grainshear.__all__`` resolves, and importing it stays cheap."""

import subprocess
import sys

import pytest

import grainshear


@pytest.mark.parametrize("name", grainshear.__all__)
def test_every_public_name_resolves(name):
    assert getattr(grainshear, name) is not None
    assert name in dir(grainshear)


def test_public_names_are_the_real_objects():
    from grainshear.params import ShearParams
    from grainshear.protocols import shear_to_ms
    from grainshear.status import RunStatus
    from grainshear.sweep import load_results

    assert grainshear.ShearParams is ShearParams and grainshear.shear_to_ms is shear_to_ms
    assert grainshear.RunStatus is RunStatus and grainshear.load_results is load_results
    with pytest.raises(AttributeError):
        grainshear.no_such_name  # noqa: B018


def _modules_after(statement: str) -> set:
    code = f"import sys; {statement}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_import_grainshear_loads_neither_numba_nor_dask():
    mods = _modules_after("import grainshear")
    assert not {"numba", "dask", "distributed", "pandas", "matplotlib"} & mods


def test_measure_and_params_do_not_load_numba():
    # the model layer builds EngineConfig (grainshear.engine.config) without the kernels
    mods = _modules_after("import grainshear.measure, grainshear.params, grainshear.model.geometry.riverbed")
    assert "numba" not in mods


def test_one_version_source():
    from grainshear import _version
    from grainshear.model.state import __version__ as used_by_packings

    assert grainshear.__version__ == _version.__version__ == used_by_packings
    with open(grainshear.__file__) as fh:
        src = fh.read()
    assert _version.__version__ not in src  # __init__ does not write the version literally
