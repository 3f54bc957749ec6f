"""Compilation of the kit's kernels outside reinforcement learning (the 2-D EM, :mod:`stgmm_lib.compiled.em_2d`).

The policy is that of :mod:`stgmm_lib.rl.jit`, without importing the RL package: with numba installed (a
dependency of the kit) a function decorated with :func:`njit` is compiled to machine code on first use and the
machine code is kept on disk, so later processes (notebook kernels, joblib workers) load it instead of compiling
again. Without numba, or with the environment variable ``STGMM_JIT=0``, :data:`JIT_ENABLED` is False and the
decorated functions stay plain Python; callers then choose their numpy path (:func:`stgmm_lib.mixture.fit_gmm`
does).

Where the machine code is kept
------------------------------
``$NUMBA_CACHE_DIR/stgmm-kit/<key>`` when ``NUMBA_CACHE_DIR`` is set, else ``$XDG_CACHE_HOME/stgmm-kit/numba/<key>``
(``~/.cache`` when ``XDG_CACHE_HOME`` is unset), else the system temporary folder; never the package folder, which
may be read-only in a user installation and is the source tree in a development one. ``<key>`` is a digest of the
numba version and of the source file that defines the function, so a changed kernel is never linked into stale
machine code (numba itself checks only the file's time stamp and size). A compiled function may call only functions
of its own file.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import TypeVar

__all__ = ["JIT_ENABLED", "PLAIN_REASON", "njit", "kernel_cache_dir"]

_F = TypeVar("_F", bound=Callable)
_OFF = {"0", "false", "no", "off"}

try:
    if os.environ.get("STGMM_JIT", "1").strip().lower() in _OFF:
        raise ImportError("STGMM_JIT=0")
    import numba
except ImportError as error:
    numba = None
    PLAIN_REASON = "STGMM_JIT=0 is set" if str(error) == "STGMM_JIT=0" else "numba is not installed"
else:
    PLAIN_REASON = "NUMBA_DISABLE_JIT=1 is set" if numba.config.DISABLE_JIT else ""

JIT_ENABLED = not PLAIN_REASON
"""True when the kernels are compiled; False when they stay plain Python (reason in :data:`PLAIN_REASON`)."""


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


@lru_cache(maxsize=None)
def kernel_cache_dir(source: str) -> Path | None:
    """Folder of the machine code of the kernels defined in the file ``source`` (None: no writable folder).

    Parameters
    ----------
    source : str
        Path of the Python file that defines the kernels.
    """
    digest = hashlib.sha256(f"numba {numba.__version__ if numba else '-'}\0".encode())
    digest.update(Path(source).read_bytes())
    key = f"{Path(source).stem}-{digest.hexdigest()[:16]}"
    user = os.environ.get("NUMBA_CACHE_DIR")
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "stgmm-kit" / "numba"
    candidates = [Path(user) / "stgmm-kit" / key] if user else []
    candidates += [root / key, Path(tempfile.gettempdir()) / "stgmm-kit-numba" / key]
    return next((folder for folder in candidates if _writable(folder)), None)


def njit(function: _F | None = None, *, fastmath: bool | frozenset[str] = False) -> _F | Callable[[_F], _F]:
    """Compile ``function`` with numba (nopython mode, machine code cached in :func:`kernel_cache_dir`), or return it.

    Used bare (``@njit``) or with numba's ``fastmath`` flags (``@njit(fastmath={"reassoc"})``). The cache folder
    is handed to numba only while the function is registered, so the kit does not change where other numba users'
    functions are cached.
    """
    if function is None:
        return lambda f: njit(f, fastmath=fastmath)
    if not JIT_ENABLED:
        return function
    options = {"fastmath": set(fastmath) if isinstance(fastmath, (set, frozenset)) else fastmath}
    folder = kernel_cache_dir(sys.modules[function.__module__].__file__)
    if folder is None:
        return numba.njit(cache=False, **options)(function)
    previous = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(folder)
    try:
        return numba.njit(cache=True, **options)(function)
    finally:
        numba.config.CACHE_DIR = previous
