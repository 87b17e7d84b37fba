"""The one source of grainshear's version: ``grainshear.__version__``, packings' meta and the build
(pyproject.toml reads it dynamically) all take it from here."""

__version__ = "0.1.0"
