"""regen-suspension: a regenerative shock absorber and quarter-car models for load control.

The package is arranged by role, each layer importing only those below it
(``docs/architecture.md``): the models (:mod:`.models`, SI units, float64) and the designs
(:mod:`.designs`), the compiled engine (:mod:`.engine`) and the simulator on it
(:mod:`.simulation`), the Gymnasium environments (:mod:`.envs`), the controllers
(:mod:`.control`), the learning stack (:mod:`.rl`) and the studies (:mod:`.studies`). See
``docs/physics.md`` for the derivations.
"""

from .common import numba_cache as _numba_cache
from .common.version import __version__

_numba_cache.configure()  # before any kernel is compiled

try:  # the Gymnasium environments, when the training extra is installed
    import gymnasium as _gymnasium  # noqa: F401
except ImportError:  # pragma: no cover - core install without gymnasium
    pass
else:
    from .envs import register_envs

    register_envs()

__all__ = ["__version__"]
