"""Lazy loader of the compiled time-domain kernels (:mod:`._kernels_numba`).

``import ipmc_fin_ros.physics`` never imports numba: :func:`get` imports it the first time a
:class:`~ipmc_fin_ros.physics.simulator.FinSimulator` is stepped (or :func:`warm_up` is called).
The numpy implementation stays the reference and the fallback, used when

* the environment variable ``IPMC_FIN_NO_JIT`` is set to anything but ``""`` or ``0``, or
* numba cannot be imported (not installed, or broken).

Which one runs is said once, in :data:`JIT_STATUS` (``None`` until the first :func:`get`) and in
one log line of the ``ipmc_fin_ros.physics`` logger (INFO when numba is used or was switched off,
WARNING when it was wanted but is missing or cannot cache).

Compiled code is cached on disk (numba ``cache=True``): in ``__pycache__`` beside the module
when that directory is writable (an editable checkout, or a venv's site-packages), else in
numba's per-user cache directory (``~/.cache/numba``), or in ``NUMBA_CACHE_DIR`` when set. The
first process compiles (~5 s here) and writes the cache; later ones load it (~0.2 s, plus ~0.25 s
to import numba). Processes starting together with no cache each compile and write the same
files (numba replaces them atomically; tested with four). Where no cache directory is writable
at all the kernels are compiled in every process (and a WARNING says so), still used.
"""

from __future__ import annotations

import logging
import os
import sys
import warnings
from types import ModuleType

__all__ = ["CACHE", "JIT_ENV", "JIT_STATUS", "get", "jit_enabled", "warm_up"]

#: Environment variable that switches the compiled kernels off (``IPMC_FIN_NO_JIT=1``).
JIT_ENV = "IPMC_FIN_NO_JIT"

#: How the time-domain simulator is stepped: ``None`` before the first step, then e.g.
#: ``"numba 0.68.1"``, ``"numba 0.68.1 (no writable cache: compiled in this process)"``,
#: ``"numpy (IPMC_FIN_NO_JIT=1)"`` or ``"numpy (numba unavailable: ...)"``.
JIT_STATUS: str | None = None

#: Whether the kernels are compiled with numba's on-disk cache (read by the kernel modules at
#: their import; the loader turns it off when numba finds no writable cache directory).
CACHE = True

_log = logging.getLogger("ipmc_fin_ros.physics")
_KERNEL_MODULES = ("ipmc_fin_ros.physics._kernels_numba", "ipmc_fin_ros.physics._kernels_math")
_module: ModuleType | None = None
_tried = False


def jit_enabled() -> bool:
    """Whether the environment allows the compiled kernels (``IPMC_FIN_NO_JIT`` unset or 0)."""
    return os.environ.get(JIT_ENV, "").strip() in ("", "0")


def _import_kernels() -> ModuleType:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba's NumbaWarnings about its cache
        from ipmc_fin_ros.physics import _kernels_numba

    return _kernels_numba


def get() -> ModuleType | None:
    """The kernel module, or None for the numpy path (imports numba on the first call).

    Returns
    -------
    module or None
        :mod:`ipmc_fin_ros.physics._kernels_numba`, or None when switched off or unavailable.
    """
    global _module, _tried, JIT_STATUS, CACHE
    if _tried:
        return _module
    _tried = True
    if not jit_enabled():
        JIT_STATUS = f"numpy ({JIT_ENV}={os.environ.get(JIT_ENV)})"
        _log.info("fin simulator: compiled kernels switched off by %s; numpy path", JIT_ENV)
        return None
    try:
        import numba
    except Exception as exc:  # noqa: BLE001 - any failure of an optional accelerator
        JIT_STATUS = f"numpy (numba unavailable: {type(exc).__name__}: {exc})"
        _log.warning("fin simulator: numba unavailable (%s); numpy path (slower)", exc)
        return None
    note = ""
    try:
        mod = _import_kernels()
    except RuntimeError as exc:
        if "cannot cache" not in str(exc):
            JIT_STATUS = f"numpy (kernels failed: {type(exc).__name__}: {exc})"
            _log.warning("fin simulator: compiled kernels failed (%s); numpy path", exc)
            return None
        # no writable cache directory (read-only install, no usable HOME): compile per process
        for name in _KERNEL_MODULES:
            sys.modules.pop(name, None)
        CACHE = False
        mod = _import_kernels()
        note = " (no writable cache: compiled in this process)"
        _log.warning(
            "fin simulator: numba finds no writable cache directory for %s; the kernels are "
            "compiled in every process (a few seconds); set NUMBA_CACHE_DIR to a writable "
            "directory to avoid it",
            os.path.dirname(mod.__file__ or ""),
        )
    _module = mod
    JIT_STATUS = f"numba {numba.__version__}{note}"
    _log.info("fin simulator: compiled kernels (%s)", JIT_STATUS)
    return _module


def warm_up() -> str:
    """Import numba and load (or compile) the kernels now, not at the first step.

    A process that waits anyway at start-up (a node waiting for discovery) can call this early,
    so that its first tick is not ~0.5 s (cache loaded) or seconds (compiled) late.

    Returns
    -------
    str
        :data:`JIT_STATUS`.
    """
    mod = get()
    if mod is not None:
        import numpy as np

        bf = np.zeros(12, dtype=np.int64)  # blade off: the same signature, nothing computed
        e2 = np.zeros((0, 0))
        mod.sim_block(
            np.zeros(1), 0.0, 1.0, np.zeros((1, 1)), np.zeros(1), np.zeros((1, 4)),
            np.zeros((3, 4)), np.zeros(1), np.zeros(2), 1.0, e2, e2, np.zeros(0), np.zeros(21),
            bf, np.zeros(6), 1024, np.empty((10, 1)),
        )
    return str(JIT_STATUS)


def _reset_for_tests() -> None:
    """Forget the decision (tests switch the environment variable)."""
    global _module, _tried, JIT_STATUS
    _module, _tried, JIT_STATUS = None, False, None
