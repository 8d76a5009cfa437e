"""Where numba keeps this package's compiled kernels: one place per module, whichever checkout runs it.

numba's own locator for ``NUMBA_CACHE_DIR`` (``UserProvidedCacheLocator``) files a kernel under a hash of its source
file's directory, so every clone or temporary copy of the project (a test's, a benchmark's) compiles the kernels
again, though its source is the same. :class:`PackageCacheLocator` files a kernel of a ``uvfa`` module under that
module's dotted name instead. A cached kernel is still used only while its source file is unchanged: numba stamps
each index with the SHA-256 of the source and keys each entry by the function's bytecode, signature and CPU, so two
checkouts with different sources recompile (and overwrite each other's entry) rather than share a stale kernel.

stages/_common.py selects it through numba's ``NUMBA_CACHE_LOCATOR_CLASSES`` (with numba's own locators after it,
for every other module).
"""

from __future__ import annotations

import os

from numba.core import config
from numba.core.caching import UserProvidedCacheLocator

__all__ = ["PackageCacheLocator"]


class PackageCacheLocator(UserProvidedCacheLocator):
    """numba's NUMBA_CACHE_DIR locator with the cache path ``NUMBA_CACHE_DIR/<module's dotted name>`` for functions of
    the ``uvfa`` package (None for any other, so numba tries the next locator)."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = os.path.join(config.CACHE_DIR, py_func.__module__)

    @classmethod
    def from_function(cls, py_func, py_file):
        if not (getattr(py_func, "__module__", "") or "").startswith("uvfa."):
            return None
        return super().from_function(py_func, py_file)
