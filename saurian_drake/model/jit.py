"""The project's compiled functions, and a numba cache that cannot go stale.

numba stamps a cached function with its own source file only, so editing a
function it calls from another file would leave the old machine code in the
cache. Every compiled function of the package is therefore declared with
`jit` and cached under one stamp, a hash of all the files that hold compiled
code (`COMPILED_SOURCES`): a change to any of them recompiles them all. The
cache lives beside the generated kernels (`cache_dir()`), not in the package.
"""

import functools
import hashlib
import os
from pathlib import Path

import numba
from numba.core import caching

_PACKAGE = Path(__file__).resolve().parents[1]
COMPILED_SOURCES = (
    "model/jit.py",
    "model/kernels.py",
    "model/falls.py",
    "model/pinned.py",
    "systems/control/compound.py",
    "systems/control/gpi.py",
    "systems/control/impact.py",
    "systems/control/trajectory.py",
)


def cache_dir() -> Path:
    """The project's cache: $SAURIAN_CACHE_DIR, else the user's cache folder."""
    explicit = os.environ.get("SAURIAN_CACHE_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "saurian_drake"


@functools.lru_cache(maxsize=None)
def sources_hash() -> str:
    """Hash of the compiled sources and of the robot's kernels (the control
    tick has them compiled in: a URDF change must recompile it too)."""
    from saurian_drake.model.kernels import kernel_key

    digest = hashlib.sha256()
    for name in COMPILED_SOURCES:
        digest.update((_PACKAGE / name).read_bytes())
    digest.update(kernel_key().encode())
    return digest.hexdigest()


class _PackageLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """Caches the package's functions under `cache_dir()/numba`, one stamp."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        relative = Path(py_file).resolve().relative_to(_PACKAGE)
        self._cache_path = str(cache_dir() / "numba" / relative.parent)

    def get_cache_path(self):
        return self._cache_path

    def get_source_stamp(self):
        return sources_hash()

    @classmethod
    def from_function(cls, py_func, py_file):
        if not Path(py_file).resolve().is_relative_to(_PACKAGE):
            return None
        return super().from_function(py_func, py_file)


if _PackageLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, _PackageLocator)

# Compiled, cached, with numpy's floating-point semantics (no exceptions on
# a division by zero: a NaN torque is caught and zeroed by the GPI).
jit = numba.njit(cache=True, error_model="numpy")
