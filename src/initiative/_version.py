"""The package version, in a module of its own so that any layer can read it without importing the package
front (``initiative/__init__.py`` imports the API, which imports the runner: importing the front from the
runner closed an import circle)."""

__version__ = "0.2.0"
