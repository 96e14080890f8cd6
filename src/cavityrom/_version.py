"""The version of cavityrom: a leaf module (imports nothing), so that any module can read it
without importing the package ``__init__`` (re-exported there as ``cavityrom.__version__``)."""

__version__ = "0.1.0"
