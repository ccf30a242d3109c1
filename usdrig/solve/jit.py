"""numba set-up of the compiled evaluator: one decorator, and an on-disk cache that is
invalidated by a change to any kernel source, not only to the file of the function.

numba stamps a cached function with its own file only, so editing a primitive in
linalg.py would leave vm.run's cached machine code stale; here every kernel is stamped
with one fingerprint of all kernel sources. Kernels run without numba's reference
counting (_nrt=False): they only view arrays their caller allocated, and counting every
view's references cost half of the run time.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import sys
from pathlib import Path


@contextlib.contextmanager
def _scipy_out_of_reach():
    """numba imports scipy when it loads (a version check) and scipy.linalg when it first
    loads its numpy support (a probe for BLAS, for np.dot and kin): together a third of a
    `usdrig bake` command's start-up. These kernels never call BLAS, so while numba
    loads, those imports fail at once (a None in sys.modules); afterwards scipy imports
    as usual, and numba code compiled later in the process that calls np.dot finds it
    (numba imports it again when compiling such a call); only np.convolve-style inner
    products use numba's own loop. A process that has loaded scipy.linalg is left as it is.
    """
    hidden = next((name for name in ("scipy", "scipy.linalg") if name not in sys.modules), None)
    if hidden is not None:
        sys.modules[hidden] = None
    try:
        yield
    finally:
        if hidden is not None and sys.modules.get(hidden, 0) is None:
            del sys.modules[hidden]


with _scipy_out_of_reach():
    from numba import njit
    from numba.core import caching
    import numba.np.arraymath  # noqa: F401  (numba's numpy support, loaded now rather than at the first call)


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
