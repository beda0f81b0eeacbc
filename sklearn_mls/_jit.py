"""``njit`` whose on-disk cache is kept outside the installed package.

numba's own ``cache=True`` writes index (``*.nbi``) and data (``*.nbc``) files
into the ``__pycache__`` folder beside each source file. For an installed
package that folder is inside ``site-packages``; pip does not record those
files, so uninstalling the package leaves the folder behind, where it later
shadows another install (an editable one, say) as an empty namespace package.

:func:`njit` is :func:`numba.njit`, except that ``cache=True`` stores the
cache in

1. ``NUMBA_CACHE_DIR`` (``numba.config.CACHE_DIR``) when that is set, else
2. the per-user cache folder, :func:`user_cache_dir`
   (``$XDG_CACHE_HOME/sklearn_mls/numba`` or ``~/.cache/sklearn_mls/numba``;
   ``~/Library/Caches/sklearn_mls/numba`` on macOS,
   ``%LOCALAPPDATA%\\sklearn_mls\\numba`` on Windows),

and never in the package folder. When that folder cannot be created or
written, the kernel compiles without a cache. The folder is looked up on the
first compilation, not at import, and nothing global (environment, numba
configuration, numba's locator list) is changed: the locator is given to this
package's kernels alone.
"""

from __future__ import annotations

import os
import sys
import types

import numba
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    NullCache,
    _Cache,
    _CacheLocator,
    _SourceFileBackedLocatorMixin,
)
from numba.core.dispatcher import Dispatcher

__all__ = ["njit", "parallel_kernel", "user_cache_dir", "cache_root"]


def user_cache_dir():
    """The per-user folder for this package's numba cache (not created here)."""
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or os.path.expanduser("~\\AppData\\Local")
    elif sys.platform == "darwin":
        base = os.path.expanduser("~/Library/Caches")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    if base.startswith("~"):  # no home folder to expand to
        return None
    return os.path.join(base, "sklearn_mls", "numba")


def cache_root():
    """The cache folder now: ``NUMBA_CACHE_DIR``, else :func:`user_cache_dir`."""
    return numba.config.CACHE_DIR or user_cache_dir()


class _OutOfTreeLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """Cache path under :func:`cache_root`, one sub-folder per source folder.

    The sub-folder name is numba's (source folder name and a hash of its full
    path), so a site-packages install and a checkout never share entries; the
    source stamp (a hash of the file) invalidates entries of an edited file.
    """

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = os.path.join(
            cache_root(), self.get_suitable_cache_subpath(py_file)
        )

    def get_cache_path(self):
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file):
        if not cache_root():
            return None
        return super().from_function(py_func, py_file)


class _OutOfTreeImpl(CompileResultCacheImpl):
    _locator_classes = [_OutOfTreeLocator]


class _OutOfTreeCache(FunctionCache):
    _impl_class = _OutOfTreeImpl


class _LazyCache(_Cache):
    """Finds the cache folder on first use; without one, caching is off."""

    def __init__(self, py_func):
        self._py_func = py_func
        self._cache = None

    def _get(self):
        if self._cache is None:
            try:
                self._cache = _OutOfTreeCache(self._py_func)
            except RuntimeError:  # numba: no locator could write its folder
                self._cache = NullCache()
        return self._cache

    @property
    def cache_path(self):
        return self._get().cache_path

    def load_overload(self, sig, target_context):
        return self._get().load_overload(sig, target_context)

    def save_overload(self, sig, data):
        return self._get().save_overload(sig, data)

    def enable(self):
        self._get().enable()

    def disable(self):
        self._get().disable()

    def flush(self):
        self._get().flush()


def njit(*args, cache=False, **options):
    """:func:`numba.njit`; ``cache=True`` caches outside the package folder.

    Used like ``numba.njit``: ``@njit``, ``@njit(cache=True, nogil=True)`` or
    ``njit(cache=True)(func)``. See the module docstring for where the cache
    goes.

    Examples
    --------
    >>> from sklearn_mls._jit import njit
    >>> @njit(cache=True)
    ... def add(a, b):
    ...     return a + b
    >>> add(1, 2)
    3
    """
    if args and callable(args[0]):
        return njit(cache=cache, **options)(args[0])

    def decorate(func):
        dispatcher = numba.njit(*args, **options)(func)
        if cache and isinstance(dispatcher, Dispatcher):
            # what ``Dispatcher.enable_caching`` does, with our cache class
            dispatcher._cache = _LazyCache(dispatcher.py_func)
        return dispatcher

    return decorate


PARALLEL_BLOCK = 512  # rows per parallel task of a parallel_kernel's loops
# below this many rows a kernel runs its serial build: waking the thread
# pool costs more than it saves (tens of ms on a loaded machine)
PARALLEL_MIN_ROWS = 20_000


class parallel_kernel:
    """A kernel compiled twice by :func:`njit`: parallel (prange) and serial.

    Used as a decorator. Calls go to the serial build when the first argument
    has fewer than ``PARALLEL_MIN_ROWS`` rows or numba runs one thread. Both
    builds are cached on disk (distinct names, so their cache entries do not
    collide).
    """

    def __init__(self, py):
        self.py_func = py
        self.parallel = njit(parallel=True, cache=True)(py)
        ser = types.FunctionType(
            py.__code__,
            py.__globals__,
            py.__name__ + "_serial",
            py.__defaults__,
            py.__closure__,
        )
        ser.__qualname__ = py.__qualname__ + "_serial"
        ser.__module__ = py.__module__
        self.serial = njit(cache=True)(ser)
        self.__doc__ = py.__doc__
        self.__name__ = py.__name__

    def __call__(self, *args):
        if args[0].shape[0] >= PARALLEL_MIN_ROWS and numba.get_num_threads() > 1:
            return self.parallel(*args)
        return self.serial(*args)
