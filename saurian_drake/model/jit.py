"""The project's compiled functions, and a numba cache that cannot go stale.

numba stamps a cached function with its own source file only, so editing a
function it calls from another file would leave the old machine code in the
cache. Every compiled function of the package is therefore declared with
`jit` and cached under one stamp, a hash of all the files that hold compiled
code (`COMPILED_SOURCES`): a change to any of them recompiles them all. The
cache lives beside the generated kernels (`cache_dir()`), not in the package.

A compiled function that closes over another robot's compiled functions (a
control tick over one robot's kernels, `jit_keyed`) is cached under a key
that names what it closes over: numba's own key hashes the closure's cells
by pickle, and a compiled function pickles with a random per-process id, so
it would never be found again.

The compiled functions take their configs as numpy records (`record_dtype`,
`fill_record`), the fields named as the config dataclasses name them.
"""

import dataclasses
import functools
import hashlib
import os
from pathlib import Path

import numba
import numpy as np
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
    """Hash of the compiled sources. (A robot's kernels enter only the
    functions compiled over them, cached by their key: `jit_keyed`.)"""
    digest = hashlib.sha256()
    for name in COMPILED_SOURCES:
        digest.update((_PACKAGE / name).read_bytes())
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


class _KeyedCache(caching.FunctionCache):
    """A function's cache whose index names its closure by `key` (stable
    across processes) instead of numba's pickle of the closure's cells."""

    def __init__(self, py_func, key: str):
        super().__init__(py_func)
        self._key = key

    def _index_key(self, sig, codegen):
        code = hashlib.sha256(self._py_func.__code__.co_code).hexdigest()
        return (sig, codegen.magic_tuple(), (code, self._key))


def jit_keyed(py_func, key: str):
    """`jit` for a closure over compiled functions that `key` names (for
    example a robot's kernels, by their `kernel_key`): each closure compiles
    on its own, numba freezing what it closes over, and is cached under the
    key. (Replaces the dispatcher's cache: numba has no public hook for it.)"""
    dispatcher = jit(py_func)
    dispatcher._cache = _KeyedCache(py_func, key)
    return dispatcher


def record_dtype(config_class, *, align: bool = True) -> np.dtype:
    """A numpy record of a config dataclass's fields, by name: float64, or
    bool for a field annotated `bool`."""
    fields = []
    for field in dataclasses.fields(config_class):
        kind = "?" if field.type in (bool, "bool") else "f8"
        fields.append((field.name, kind))
    return np.dtype(fields, align=align)


def fill_record(record, config) -> None:
    """Sets each field of the numpy record `record` from the attribute of
    `config` of the same name."""
    for name in record.dtype.names:
        record[name] = getattr(config, name)


def as_record(config, dtype: np.dtype | None = None):
    """A config dataclass as a numpy record (a structured scalar) by name."""
    record = np.zeros((), dtype or record_dtype(type(config)))
    fill_record(record, config)
    return record[()]
