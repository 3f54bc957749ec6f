"""The one cache: content keys (data, files and code), output sets with the manifest last, and the folder lock."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.cache import (
    FolderBusy,
    atomic_write,
    cached,
    content_key,
    file_digest,
    file_fingerprints,
    folder_lock,
    read_outputs,
    remove_stale_temporaries,
    source_digest,
    write_outputs,
)

ROOT = Path(__file__).resolve().parents[1]


def test_content_key_follows_the_content_not_the_path(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "sub" / "a.csv"
    b.parent.mkdir()
    a.write_text("x\n1\n")
    b.write_text("x\n1\n")
    assert content_key(a) == content_key(b)
    b.write_text("x\n2\n")
    assert content_key(a) != content_key(b)
    assert content_key(np.zeros(3)) != content_key(np.zeros(3, dtype=np.float32))
    assert content_key(pd.DataFrame({"x": [1]})) != content_key(pd.DataFrame({"y": [1]}))


def test_source_digest_changes_with_the_code(tmp_path, monkeypatch):
    package = tmp_path / "pkg_digest"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "step.py").write_text("A = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = source_digest("pkg_digest")
    (package / "step.py").write_text("A = 2\n")
    assert source_digest("pkg_digest") != first
    assert source_digest("pkg_digest.step") != source_digest("pkg_digest")
    with pytest.raises(ValueError, match="module 'no_such_module_here' not found"):
        source_digest("no_such_module_here")


def test_fingerprints_hash_every_file_every_time(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text("time_s\n0\n")
    first = file_fingerprints(tmp_path, ["rec.csv"])
    assert first["rec.csv"]["sha256"] == file_digest(path)
    os.utime(path, ns=(first["rec.csv"]["mtime_ns"] + 10**9,) * 2)  # touched, same content: same hash
    touched = file_fingerprints(tmp_path, ["rec.csv"])["rec.csv"]
    assert touched["sha256"] == first["rec.csv"]["sha256"] and touched["mtime_ns"] != first["rec.csv"]["mtime_ns"]
    path.write_text("time_s\n1\n")  # edited, same size, time stamps restored (cp -p, rsync -t): another hash
    os.utime(path, ns=(first["rec.csv"]["mtime_ns"],) * 2)
    edited = file_fingerprints(tmp_path, ["rec.csv"])["rec.csv"]
    assert (edited["size"], edited["mtime_ns"]) == (first["rec.csv"]["size"], first["rec.csv"]["mtime_ns"])
    assert edited["sha256"] != first["rec.csv"]["sha256"]


def test_an_unreadable_file_is_fingerprinted_by_its_error(tmp_path, monkeypatch):
    import stgmm_lib.cache as cache

    (tmp_path / "a.csv").write_text("a")
    (tmp_path / "b.csv").write_text("b")
    real = cache.file_digest

    def refuse(path):
        if Path(path).name == "b.csv":
            raise PermissionError(13, "Permission denied", str(path))
        return real(path)

    monkeypatch.setattr(cache, "file_digest", refuse)
    prints = file_fingerprints(tmp_path, ["a.csv", "b.csv"])
    assert prints["a.csv"]["sha256"] == real(tmp_path / "a.csv")
    assert prints["b.csv"]["sha256"] is None and prints["b.csv"]["error"] == "PermissionError: Permission denied"


@pytest.mark.parametrize("problem", [(errno.EROFS, "Read-only file system"), (errno.ENOSPC, "No space left on device")],
                         ids=["read-only", "disk-full"])
def test_a_write_that_fails_names_the_file(tmp_path, problem):
    target = tmp_path / "data" / "ch3_skipped.csv"
    with pytest.raises(OSError, match=rf"{target}: cannot write \({problem[1]}\)") as caught:
        with atomic_write(target) as tmp:
            tmp.write_text("partial")
            raise OSError(*problem)  # what write() raises on a read-only folder or a full disk
    assert caught.value.errno == problem[0]
    assert not target.exists() and not list(target.parent.iterdir())  # nothing half-written is left


def _writers(values: dict[str, str]):
    return {name: (lambda text: (lambda tmp: Path(tmp).write_text(text)))(text) for name, text in values.items()}


def test_an_output_set_is_read_only_with_its_key_and_untouched_files(tmp_path):
    write_outputs(tmp_path, "set.json", "key1", _writers({"a.csv": "1", "b.csv": "2"}), info={"inputs": 3})
    record = read_outputs(tmp_path, "set.json", "key1")
    assert record["info"] == {"inputs": 3} and set(record["files"]) == {"a.csv", "b.csv"}
    assert read_outputs(tmp_path, "set.json", "key2") is None
    (tmp_path / "b.csv").write_text("edited")
    assert read_outputs(tmp_path, "set.json", "key1") is None
    assert read_outputs(tmp_path, "set.json", None)["key"] == "key1"  # the earlier run's info stays readable


def test_an_interrupted_output_set_has_no_manifest(tmp_path):
    write_outputs(tmp_path, "set.json", "old", _writers({"a.csv": "1", "b.csv": "2"}))

    def fail(tmp):
        Path(tmp).write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_outputs(tmp_path, "set.json", "new", {"a.csv": lambda tmp: Path(tmp).write_text("3"), "b.csv": fail})
    assert read_outputs(tmp_path, "set.json", "old") is None and read_outputs(tmp_path, "set.json", "new") is None
    assert (tmp_path / "b.csv").read_text() == "2"  # the half-written file never took the entry's name
    assert not list(tmp_path.glob(".*.tmp*"))


def test_temporaries_of_dead_processes_are_removed_and_live_ones_kept(tmp_path):
    target = tmp_path / "table.csv"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".table.{int(dead.stdout)}.abcd1234.tmp.csv"
    live = tmp_path / f".table.{os.getpid()}.abcd1234.tmp.csv"
    for path in (stale, live):
        path.write_text("x")
    assert remove_stale_temporaries(target) == [stale]
    assert live.exists() and not stale.exists()


def test_cached_entry_of_another_layout_is_recomputed(tmp_path):
    path = tmp_path / "entry.json"
    assert cached(path, lambda: {"v": 1}) == {"v": 1}
    assert cached(path, lambda: {"v": 2}) == {"v": 1}
    assert cached(path, lambda: {"v": 3}, decode=lambda stored: stored["w"]) == {"v": 3}


HOLD = textwrap.dedent("""
    import sys, time
    from stgmm_lib.cache import folder_lock
    with folder_lock(sys.argv[1], what="test holder"):
        print("locked", flush=True)
        time.sleep(60)
""")


def test_the_folder_lock_refuses_a_second_holder_and_dies_with_its_process(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(FolderBusy, match=rf"{tmp_path} is in use by test holder \(pid {holder.pid}, started"):
            with folder_lock(tmp_path):
                pass
    finally:
        holder.kill()
        holder.wait()
    with folder_lock(tmp_path, what="next run"):  # a killed holder releases the lock
        assert "next run" in (tmp_path / ".stgmm.lock").read_text()


def test_waiting_for_the_lock(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", HOLD.replace("time.sleep(60)", "time.sleep(1.5)"), str(tmp_path)],
                              cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    start = time.perf_counter()
    with folder_lock(tmp_path, wait=True, poll_s=0.1):
        waited = time.perf_counter() - start
    holder.wait()
    assert waited > 0.5
