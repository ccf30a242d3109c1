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
import sys
from pathlib import Path


def _import_numba_without_scipy():
    """numba's import checks scipy's version by importing it, and scipy was a tenth of a
    `usdrig bake` command's start-up; the kernels never use it. While numba imports,
    scipy is out of reach (a None in sys.modules: the import fails at once and numba skips
    the check), unless the process has imported it already; afterwards it imports as usual.
    """
    hidden = "scipy" not in sys.modules
    if hidden:
        sys.modules["scipy"] = None
    try:
        import numba  # noqa: F401
    finally:
        if hidden and sys.modules.get("scipy", 0) is None:
            del sys.modules["scipy"]


_import_numba_without_scipy()
from numba import njit  # noqa: E402
from numba.core import caching  # noqa: E402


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

    def load_overload(self, sig, target_context):
        """Machine code from the cache without refreshing numba's target context first.

        numba refreshes its context (every typing and lowering registry of its numpy
        support, and a BLAS probe that imports scipy.linalg) before it reads a cache file:
        most of the evaluator's start-up in a fresh process. Loaded kernels need none of
        it: they are typed and lowered already, use no NRT (_nrt=False), and the C helpers
        and math functions they call are in LLVM's symbol table from the context's
        creation. A cache miss compiles, and compiling refreshes the context itself; a load
        that fails here is retried numba's way.
        """
        try:
            with self._guard_against_spurious_io_errors():
                return self._load_overload(sig, target_context)
        except Exception:  # noqa: BLE001 (numba internals changed: load as numba does)
            return super().load_overload(sig, target_context)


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
