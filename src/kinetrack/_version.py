"""The one home of kinetrack's version: pyproject reads it, the CLI and
``kinetrack.__version__`` show it."""

__version__ = "0.1.0"
