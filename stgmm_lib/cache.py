"""One cache for every step: entries keyed by the content of their inputs, written atomically, data formats only.

An entry is a file named by a content key (:func:`content_key`): the hash of every input that decides the result
(arrays, tables, settings, the bytes of input files). A changed input gives a new key, so a stale entry is never
found. An entry is written to a temporary file in the same folder and renamed into place (:func:`atomic_write`),
so a reader sees either nothing or the whole file; two processes writing the same key write the same bytes, and
the last rename wins. Entries are data (``.npz``, ``.csv``, ``.json``), never pickles; an entry that cannot be
read is recomputed.

A parallel step (joblib workers, or the processes of a Dask cluster) reads and writes its entries where it runs,
with :func:`cached_task`: any worker that sees the cache folder (the same machine, or a folder shared between the
machines) writes its results there, atomically, so a rerun finds them whichever process computed them; a worker on
a machine that does not see the folder computes without writing, and the caller writes what came back.

    >>> from stgmm_lib.cache import cached, content_key
    >>> key = content_key(points, {"k_range": [2, 30]})                      # doctest: +SKIP
    >>> fit = cached(cache_dir / f"gmm_{key}.npz", lambda: fit_arrays(points))  # doctest: +SKIP

Steps whose results are several files under fixed names (the chapter-3 batch writes ``ch3_*.csv`` for the user to
read) use an *output set* instead: :func:`write_outputs` removes the set's manifest, writes every file atomically
and writes the manifest last, holding the key and each file's SHA-256; :func:`read_outputs` accepts the set only
when the manifest exists, its key is the current one and every file still has its recorded hash. An interrupted
write therefore leaves no manifest, and a file edited or replaced afterwards fails its hash: neither is read.

Inputs that are files are fingerprinted by :func:`file_fingerprints`: the SHA-256 of every file, computed every
time (an edit that keeps the size and restores the modification time, as ``cp -p`` or ``rsync -t`` do, changes the
key like any other), with an unreadable file recorded as such instead of stopping the run. The code that computes a
step is one of its inputs too (:func:`source_digest`), so a changed algorithm never reads the results of the old
one. :func:`folder_lock` keeps two runs out of the same output folder. A write that fails (a read-only folder, a
full disk) raises an ``OSError`` naming the file (:func:`atomic_write`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd

__all__ = [
    "content_key",
    "file_digest",
    "source_digest",
    "file_fingerprints",
    "atomic_write",
    "naming_failed_writes",
    "remove_stale_temporaries",
    "process_alive",
    "cached",
    "read_entry",
    "write_entry",
    "write_outputs",
    "read_outputs",
    "FolderBusy",
    "folder_lock",
    "LOCK_FILE",
    "cached_task",
    "folder_visible",
]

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
def naming_failed_writes(path: str | os.PathLike) -> Iterator[None]:
    """Re-raise an ``OSError`` of the ``with`` block as the same error naming ``path`` and the reason.

    ``write()`` on a full disk raises ``OSError: [Errno 28] No space left on device`` without the file; the message
    becomes ``"<path>: cannot write (No space left on device)"`` (the errno is kept, the original error chained).
    """
    try:
        yield
    except OSError as err:
        raise type(err)(err.errno, f"{path}: cannot write ({err.strerror or err})") from err


@contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``, on failure removed.

    The temporary name keeps the suffix (so ``np.savez`` and ``to_csv`` see the right extension) and is unique per
    process and call, so concurrent writers never share one.

    Raises
    ------
    OSError
        When the folder cannot be created or written (read-only, full disk, ...): the message names ``path`` and the
        operating system's reason, e.g. ``".../ch3_skipped.csv: cannot write (No space left on device)"``; the
        original error is chained.
    """
    target = Path(path)
    tmp = target.with_name(f".{target.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{target.suffix}")
    try:
        with naming_failed_writes(target):
            target.parent.mkdir(parents=True, exist_ok=True)
            yield tmp
            os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def process_alive(pid: int) -> bool:
    """Whether a process with this id runs (or cannot be told apart from one that does: another user's)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (another user's) or cannot tell: keep its files
    return True


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Delete the temporary files :func:`atomic_write` left beside ``path`` in processes that no longer run.

    A process killed while writing leaves its ``.<stem>.<pid>.<id>.tmp<suffix>`` file behind; it is never read (its
    name is not the entry's) and is removed here once its process has ended. Returns the files removed.
    """
    target = Path(path)
    removed = []
    for tmp in target.parent.glob(f".{target.stem}.*.tmp{target.suffix}"):
        parts = tmp.name[len(target.stem) + 2:].split(".")
        if parts and parts[0].isdigit() and not process_alive(int(parts[0])):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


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


# --------------------------------------------------------------------------- inputs: code and files


def source_digest(*modules: str) -> str:
    """SHA-256 of the source of the named modules or packages (every ``.py`` file of a package), hex.

    The code that computes a step decides its result as much as its data does: putting this digest into a
    :func:`content_key` makes a cache entry of an older version of the algorithm unreachable.

    Parameters
    ----------
    *modules : str
        Importable names, e.g. ``"stgmm_lib.stroke.pipeline"`` or ``"data_synth"``.
    """
    digest = hashlib.sha256()
    for name in modules:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            raise ValueError(f"source_digest: module {name!r} not found")
        if spec.submodule_search_locations:
            root = Path(spec.origin).parent
            files = sorted(root.rglob("*.py"))
        else:
            root, files = Path(spec.origin).parent, [Path(spec.origin)]
        for path in files:
            digest.update(f"{name}:{path.relative_to(root).as_posix()}:".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def file_fingerprints(root: str | os.PathLike, names: Iterable[str]) -> dict[str, dict]:
    """Size, modification time and SHA-256 of files under ``root``, every file hashed.

    The hash is computed every time: a file edited in place with its size kept and its modification time restored
    (``cp -p``, ``rsync -t``, ``touch -r``) gets a new hash like any other edit. A file that cannot be read (e.g.
    ``PermissionError``) is recorded with ``sha256`` None and ``error`` the reason, so that the step that reads it
    reports it in its own way (the chapter-3 batch skips it) instead of the fingerprint stopping the run.

    Parameters
    ----------
    root : path-like
        Folder the names are relative to.
    names : iterable of str
        Relative paths (``/``-separated) of existing files.

    Returns
    -------
    dict
        ``{name: {"size": int, "mtime_ns": int, "sha256": str | None[, "error": str]}}``, sorted by name. Two
        fingerprints with equal hashes describe the same content, whatever the time stamps.
    """
    root = Path(root)
    out = {}
    for name in sorted(names):
        path = root / name
        try:
            stat = path.stat()
            out[name] = {"size": stat.st_size, "mtime_ns": stat.st_mtime_ns, "sha256": file_digest(path)}
        except OSError as err:
            out[name] = {"size": None, "mtime_ns": None, "sha256": None,
                         "error": f"{type(err).__name__}: {err.strerror or err}"}
    return out


# --------------------------------------------------------------------------- output sets


def _read_manifest(path: Path) -> dict | None:
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


def write_outputs(folder: str | os.PathLike, manifest: str, key: str,
                  writers: dict[str, Callable[[Path], None]], *, info: dict | None = None) -> dict[str, Path]:
    """Write a set of files under fixed names, each atomically, with their manifest written last.

    Parameters
    ----------
    folder : path-like
        Where the files go (created).
    manifest : str
        File name of the manifest (JSON) in ``folder``.
    key : str
        Content key of the inputs the files answer (see :func:`content_key`).
    writers : dict
        ``{file name: write(path)}``; each writer writes its file to the temporary path it is given.
    info : dict, optional
        JSON data kept in the manifest (e.g. the fingerprints of the inputs), returned by :func:`read_outputs`.

    Returns
    -------
    dict
        ``{file name: path}``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / manifest).unlink(missing_ok=True)  # from here on the old set is invalid, whatever happens
    paths, hashes = {}, {}
    for name, write in writers.items():
        path = folder / name
        remove_stale_temporaries(path)
        with atomic_write(path) as tmp:
            write(tmp)
        paths[name], hashes[name] = path, file_digest(path)
    record = {"key": key, "files": hashes, "info": info or {}, "written": time.strftime("%Y-%m-%d %H:%M:%S")}
    with atomic_write(folder / manifest) as tmp:
        tmp.write_text(json.dumps(record, indent=1, sort_keys=True))
    return paths


def read_outputs(folder: str | os.PathLike, manifest: str, key: str | None) -> dict | None:
    """The manifest of an output set written by :func:`write_outputs`, if the set is valid for ``key``.

    Parameters
    ----------
    folder, manifest
        As for :func:`write_outputs`.
    key : str or None
        The current content key; None returns the manifest without checking the key or the files (to read the
        ``info`` of an earlier run, e.g. its input fingerprints).

    Returns
    -------
    dict or None
        ``{"key", "files", "info", "written"}``; None when the manifest is missing or unreadable, its key differs,
        or a listed file is missing or no longer has its recorded SHA-256.
    """
    folder = Path(folder)
    record = _read_manifest(folder / manifest)
    if record is None or key is None:
        return record
    if record.get("key") != key or not isinstance(record.get("files"), dict):
        return None
    for name, sha in record["files"].items():
        path = folder / name
        if not path.is_file() or file_digest(path) != sha:
            return None
    return record


# --------------------------------------------------------------------------- one run per folder

LOCK_FILE = ".stgmm.lock"
"""Name of the lock file :func:`folder_lock` keeps in a folder (it is never deleted; the lock is the OS's)."""


class FolderBusy(RuntimeError):
    """Another process holds the folder's lock; the message names the folder and the holder."""


def _try_lock(handle) -> bool:
    if os.name == "nt":  # pragma: no cover - exercised on Windows only
        import msvcrt

        try:
            msvcrt.locking(handle.fileno(), msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
    import fcntl

    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


@contextmanager
def folder_lock(folder: str | os.PathLike, *, wait: bool = False, poll_s: float = 1.0,
                what: str = "run") -> Iterator[Path]:
    """Hold an exclusive lock on a folder for the duration of a ``with`` block.

    The lock is an operating-system lock on ``folder/.stgmm.lock`` (``flock``; on Windows ``msvcrt.locking``), so it
    is released when the holder ends, also when it is killed; the file records who holds it, for the message.

    Parameters
    ----------
    folder : path-like
        The folder (created).
    wait : bool
        Wait until the lock is free instead of raising.
    poll_s : float
        Seconds between attempts while waiting.
    what : str
        What the holder is doing, recorded in the lock file (e.g. ``"stgmm reproduce"``).

    Raises
    ------
    FolderBusy
        If another process holds the lock and ``wait`` is False.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    handle = open(path, "a+")
    try:
        while not _try_lock(handle):
            if not wait:
                handle.seek(0)
                holder = handle.read().strip() or "another process"
                raise FolderBusy(f"{folder} is in use by {holder}; wait until it has finished, or choose another "
                                 "output folder")
            time.sleep(poll_s)
        handle.seek(0)
        handle.truncate()
        handle.write(f"{what} (pid {os.getpid()}, started {time.strftime('%Y-%m-%d %H:%M:%S')})\n")
        handle.flush()
        yield path
    finally:
        handle.close()  # closing the file releases the lock


def folder_visible(path: str | os.PathLike) -> bool:
    """Whether the folder of the entry ``path`` exists where this process runs (it is never created here)."""
    return Path(path).parent.is_dir()


def cached_task(path: str | os.PathLike | None, compute: Callable[[], T], *,
                encode: Callable[[T], Any] | None = None,
                decode: Callable[[Any], T] | None = None) -> tuple[T, str]:
    """:func:`cached` for a task that may run in a worker process, possibly on another machine.

    The entry is read if it is readable where the task runs; otherwise the value is computed and written there
    atomically, but only into a folder that already exists (:func:`folder_visible`: the caller's cache folder seen
    from the same machine or on a shared file system), so a worker never creates folders of its own.

    Parameters
    ----------
    path : path-like or None
        The entry (None: compute, no cache).
    compute, encode, decode
        As for :func:`cached`.

    Returns
    -------
    value
    status : {"cached", "written", "computed"}
        Read from the entry; computed and written; computed but not written (no path, or the folder is not visible
        here: the caller writes the entry with :func:`write_entry` if it wants it).
    """
    if path is not None:
        stored = read_entry(path)
        if stored is not None:
            try:
                return (decode(stored) if decode is not None else stored), "cached"
            except (KeyError, ValueError):
                pass  # an entry of another layout: recompute
    value = compute()
    if path is None or not folder_visible(path):
        return value, "computed"
    write_entry(path, encode(value) if encode is not None else value)
    return value, "written"
