"""The package version, in a module of its own so that any module can read it without importing
the package's ``__init__`` (which loads the API lazily: importing it from below would close a cycle)."""

__version__ = "0.1.0"
