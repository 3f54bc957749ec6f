"""Compilation of the reinforcement-learning kernels with numba, and the plain-Python path without it.

Every loop of :mod:`~stgmm_lib.rl.kernel`, :mod:`~stgmm_lib.rl.mountain_car` and :mod:`~stgmm_lib.rl.lattice` is
decorated with :func:`njit`. With numba installed (a dependency of the kit) the functions are compiled to machine
code on first use and the machine code is kept on disk, so later processes (notebooks, joblib workers) load it
instead of compiling again. Without numba, or with the environment variable ``STGMM_JIT=0``, the very same Python
functions run uncompiled: the results are identical, only slower, and a one-line notice says so when a kernel is
first used.

Where the machine code is kept
------------------------------
``$NUMBA_CACHE_DIR/stgmm-kit/<key>`` when ``NUMBA_CACHE_DIR`` is set, else the kit's user cache folder
(:func:`stgmm_lib.robot.urdf.default_cache_dir`, then ``numba/<key>``), else the system temporary folder; never the
package folder, which may be read-only in a user installation and is the source tree in a development one. ``<key>``
is a digest of the numba version and of the sources of this package: numba checks only the file that defines a
function, not the files of the functions it calls, so a key over all of them keeps a changed kernel from being
linked into stale machine code.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

__all__ = ["JIT_ENABLED", "PLAIN_REASON", "njit", "kernel_cache_dir", "notice_if_plain"]

_F = TypeVar("_F", bound=Callable)
_OFF = {"0", "false", "no", "off"}

try:
    if os.environ.get("STGMM_JIT", "1").strip().lower() in _OFF:
        raise ImportError("STGMM_JIT=0")
    import numba
except ImportError as error:
    numba = None
    PLAIN_REASON = ("STGMM_JIT=0 is set" if str(error) == "STGMM_JIT=0" else "numba is not installed")
else:
    PLAIN_REASON = "NUMBA_DISABLE_JIT=1 is set" if numba.config.DISABLE_JIT else ""

JIT_ENABLED = not PLAIN_REASON
"""True when the kernels are compiled; False on the plain-Python path (reason in :data:`PLAIN_REASON`)."""

_logger = logging.getLogger("stgmm_lib.rl")
_noticed = False


def _source_key() -> str:
    digest = hashlib.sha256(f"numba {numba.__version__ if numba else '-'}".encode())
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def _choose_cache_dir() -> Path | None:
    from stgmm_lib.robot.urdf import default_cache_dir

    key = _source_key()
    user = os.environ.get("NUMBA_CACHE_DIR")
    candidates = [Path(user) / "stgmm-kit" / key] if user else []
    candidates += [default_cache_dir() / "numba" / key, Path(tempfile.gettempdir()) / "stgmm-kit-numba" / key]
    return next((folder for folder in candidates if _writable(folder)), None)


_CACHE_DIR = _choose_cache_dir() if JIT_ENABLED else None


def kernel_cache_dir() -> Path | None:
    """Folder holding the compiled kernels (None on the plain path or when no folder is writable)."""
    return _CACHE_DIR


def njit(function: _F | None = None, *, inline: bool = False) -> _F | Callable[[_F], _F]:
    """Compile ``function`` with numba (nopython mode, machine code cached in :func:`kernel_cache_dir`), or return it.

    With ``inline`` (used as ``@njit(inline=True)``) numba inlines the function into every compiled caller
    (``inline="always"``): the small functions of one SARSA step then cost no call, and no reference counting of the
    arrays they are passed. The cache folder is handed to numba only while the function is registered, so the kit
    does not change where other numba users' functions are cached.
    """
    if function is None:
        return lambda f: njit(f, inline=inline)
    if not JIT_ENABLED:
        return function
    options = {"inline": "always"} if inline else {}
    if _CACHE_DIR is None:
        return numba.njit(cache=False, **options)(function)
    previous = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(_CACHE_DIR)
    try:
        return numba.njit(cache=True, **options)(function)
    finally:
        numba.config.CACHE_DIR = previous


def notice_if_plain() -> None:
    """Say once per process, in one line, that the kernels run as plain Python (nothing when they are compiled)."""
    global _noticed
    if JIT_ENABLED or _noticed:
        return
    _noticed = True
    _logger.warning("stgmm_lib.rl: %s, so SARSA(lambda) runs as plain Python (same results, hundreds of times slower); "
                    "install numba for compiled speed", PLAIN_REASON)
