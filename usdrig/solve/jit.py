"""numba set-up of the compiled evaluator: one decorator, and an on-disk cache that is
invalidated by a change to any kernel source, not only to the file of the function.

numba stamps a cached function with its own file only, so editing a primitive in
linalg.py would leave vm.run's cached machine code stale; here every kernel is stamped
with one fingerprint of all kernel sources. Kernels run without numba's reference
counting (_nrt=False): they only view arrays their caller allocated, and counting every
view's references cost half of the run time.
"""
from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from numba import njit
from numba.core import caching

KERNEL_SOURCES = ("jit.py", "linalg.py", "program.py", "frame_controls.py", "frame_joints.py", "vm.py")
_HERE = Path(__file__).resolve().parent
FINGERPRINT = hashlib.sha256(b"".join((_HERE / name).read_bytes() for name in KERNEL_SOURCES)).digest()


class _Fingerprinted:
    def get_source_stamp(self):
        return FINGERPRINT


class _UserProvided(_Fingerprinted, caching.UserProvidedCacheLocator):
    pass


class _InTree(_Fingerprinted, caching.InTreeCacheLocator):
    pass


class _UserWide(_Fingerprinted, caching.UserWideCacheLocator):
    pass


class _Impl(caching.CompileResultCacheImpl):
    _locator_classes = (_UserProvided, _InTree, _UserWide)


class _Cache(caching.FunctionCache):
    _impl_class = _Impl


def kernel(fn=None, **options):
    """@kernel or @kernel(nogil=True): compiled in nopython mode, cached on disk."""
    if fn is None:
        return functools.partial(kernel, **options)
    dispatcher = njit(_nrt=False, error_model="numpy", **options)(fn)
    try:
        dispatcher._cache = _Cache(fn)
    except RuntimeError:  # no writable cache folder anywhere: compile in every process
        pass
    return dispatcher


def needs_compiling(*dispatchers) -> bool:
    """Whether any of these kernels has no machine code cached for the current sources
    (the first use on a machine, or after an upgrade), so its first call will compile."""
    try:
        return any(not d._cache._cache_file._load_index() for d in dispatchers)
    except Exception:  # noqa: BLE001 (numba internals changed: just do not announce)
        return False
