"""One cache for every step: entries keyed by the content of their inputs, written atomically, data formats only.

An entry is a file named by a content key (:func:`content_key`): the hash of every input that decides the result
(arrays, tables, settings, the bytes of input files). A changed input gives a new key, so a stale entry is never
found. An entry is written to a temporary file in the same folder and renamed into place (:func:`atomic_write`),
so a reader sees either nothing or the whole file; two processes writing the same key write the same bytes, and
the last rename wins. Entries are data (``.npz``, ``.csv``, ``.json``), never pickles; an entry that cannot be
read is recomputed.

    >>> from stgmm_lib.cache import cached, content_key
    >>> key = content_key(points, {"k_range": [2, 30]})                      # doctest: +SKIP
    >>> fit = cached(cache_dir / f"gmm_{key}.npz", lambda: fit_arrays(points))  # doctest: +SKIP
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd

__all__ = ["content_key", "file_digest", "atomic_write", "cached", "read_entry", "write_entry"]

T = TypeVar("T")
_CHUNK = 1 << 20


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(_CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


def _feed(digest: "hashlib._Hash", part: Any) -> None:
    """Add one input to the digest, tagged by its kind so that different kinds never collide."""
    if isinstance(part, np.ndarray):
        array = np.ascontiguousarray(part)
        digest.update(f"array:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.tobytes())
    elif isinstance(part, pd.DataFrame):
        digest.update(f"frame:{list(map(str, part.columns))}".encode())
        digest.update(pd.util.hash_pandas_object(part, index=False).to_numpy().tobytes())
    elif isinstance(part, Path):
        digest.update(f"file:{part.name}:".encode())
        digest.update(file_digest(part).encode())
    else:
        digest.update(b"json:")
        digest.update(json.dumps(part, sort_keys=True, default=str).encode())


def content_key(*parts: Any, length: int = 32) -> str:
    """Hash of the inputs that decide a result.

    Parameters
    ----------
    *parts
        numpy arrays (dtype, shape and bytes), pandas DataFrames (columns and values), :class:`pathlib.Path`
        objects (the file's bytes, not its name's location or time stamp), or anything JSON can write (settings;
        keys are sorted).
    length : int
        Number of hex digits returned.

    Returns
    -------
    str
    """
    digest = hashlib.sha256()
    for part in parts:
        _feed(digest, part)
    return digest.hexdigest()[:length]


@contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``, on failure removed.

    The temporary name keeps the suffix (so ``np.savez`` and ``to_csv`` see the right extension) and is unique per
    process and call, so concurrent writers never share one.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{target.suffix}")
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def write_entry(path: str | os.PathLike, value: Any) -> None:
    """Write a cache entry atomically; the format follows the suffix.

    ``.npz``: a dict of arrays; ``.csv``: a DataFrame (index not written); ``.json``: JSON-serialisable data.
    """
    path = Path(path)
    with atomic_write(path) as tmp:
        if path.suffix == ".npz":
            np.savez(tmp, **{k: np.asarray(v) for k, v in value.items()})
        elif path.suffix == ".csv":
            value.to_csv(tmp, index=False)
        elif path.suffix == ".json":
            tmp.write_text(json.dumps(value, sort_keys=True))
        else:
            raise ValueError(f"cache entry {path}: unsupported suffix {path.suffix!r} (use .npz, .csv or .json)")


def read_entry(path: str | os.PathLike) -> Any | None:
    """Read a cache entry written by :func:`write_entry`; None if it is missing or cannot be read."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as archive:
                return {k: archive[k] for k in archive.files}
        if path.suffix == ".csv":
            return pd.read_csv(path)
        if path.suffix == ".json":
            return json.loads(path.read_text())
    except (OSError, ValueError, EOFError, KeyError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None
    raise ValueError(f"cache entry {path}: unsupported suffix {path.suffix!r} (use .npz, .csv or .json)")


def cached(path: str | os.PathLike | None, compute: Callable[[], T], *,
           encode: Callable[[T], Any] | None = None, decode: Callable[[Any], T] | None = None) -> T:
    """Return the entry at ``path`` if it can be read, else ``compute()``, written atomically to ``path``.

    Parameters
    ----------
    path : path-like or None
        The entry; its name should carry a :func:`content_key` of the inputs. None disables caching.
    compute : callable
        Produces the value when there is no readable entry.
    encode, decode : callable, optional
        Convert the value to and from what :func:`write_entry` stores (a dict of arrays, a DataFrame or JSON
        data); identity by default. ``decode`` may raise ``KeyError`` or ``ValueError`` for an entry of an old
        layout, which is then recomputed.

    Returns
    -------
    The value (decoded from the entry, or computed).
    """
    if path is None:
        return compute()
    stored = read_entry(path)
    if stored is not None:
        try:
            return decode(stored) if decode is not None else stored
        except (KeyError, ValueError):
            pass  # an entry of another layout: recompute
    value = compute()
    write_entry(path, encode(value) if encode is not None else value)
    return value
