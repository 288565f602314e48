"""regen-suspension: a regenerative shock absorber and quarter-car models for load control.

Physics lives in :mod:`regen_suspension.physics` (numpy only, SI units, float64, batched on
axis 0). See ``docs/physics.md`` for the derivations.
"""

from importlib.metadata import PackageNotFoundError, version

from . import _numba_cache

_numba_cache.configure()  # before any kernel is compiled

try:
    __version__ = version("regen-suspension")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

try:  # the Gymnasium environments, when the training extra is installed
    import gymnasium as _gymnasium  # noqa: F401
except ImportError:  # pragma: no cover - core install without gymnasium
    pass
else:
    from .envs import register_envs

    register_envs()

__all__ = ["__version__"]
