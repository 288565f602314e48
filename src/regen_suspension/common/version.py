"""The installed package's version (``regen_suspension.__version__``)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("regen-suspension")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"
