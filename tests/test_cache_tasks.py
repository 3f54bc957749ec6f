"""Cache entries written by parallel tasks: read or written where the task runs, never a folder created on a worker,
and concurrent writers of one key never leave a torn entry."""

import multiprocessing
import time

import numpy as np

from stgmm_lib.cache import cached_task, folder_visible, read_entry, write_entry


def test_statuses_of_a_task_entry(tmp_path):
    path = tmp_path / "entry.npz"
    calls = []

    def compute():
        calls.append(1)
        return {"x": np.arange(5.0)}

    value, status = cached_task(path, compute)
    assert status == "written" and path.is_file() and len(calls) == 1
    again, status = cached_task(path, compute)
    assert status == "cached" and len(calls) == 1
    np.testing.assert_array_equal(again["x"], value["x"])
    assert cached_task(None, compute)[1] == "computed"


def test_a_worker_that_does_not_see_the_folder_computes_without_creating_it(tmp_path):
    path = tmp_path / "not" / "here" / "entry.json"
    assert not folder_visible(path)
    value, status = cached_task(path, lambda: {"v": 1.5})
    assert (value, status) == ({"v": 1.5}, "computed")
    assert not (tmp_path / "not").exists()


def test_an_unreadable_entry_is_recomputed(tmp_path):
    path = tmp_path / "entry.json"
    path.write_text("{half")
    value, status = cached_task(path, lambda: {"v": 2})
    assert status == "written" and read_entry(path) == {"v": 2}


def _write_many(path, n, seed):
    rng = np.random.default_rng(seed)
    value = {"x": np.full(300_000, 7.25), "noise": np.zeros(1)}
    for _ in range(n):
        write_entry(path, value)
        time.sleep(float(rng.uniform(0, 0.002)))


def test_two_processes_writing_one_key_never_leave_a_torn_entry(tmp_path):
    path = tmp_path / "same_key.npz"
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    writers = [ctx.Process(target=_write_many, args=(path, 25, seed)) for seed in (1, 2)]
    for w in writers:
        w.start()
    reads = 0
    while any(w.is_alive() for w in writers):
        entry = read_entry(path)
        if entry is not None:
            assert entry["x"].shape == (300_000,) and np.all(entry["x"] == 7.25)
            reads += 1
    for w in writers:
        w.join()
        assert w.exitcode == 0
    assert reads > 0
    assert np.all(read_entry(path)["x"] == 7.25)
    assert [p.name for p in tmp_path.iterdir()] == ["same_key.npz"]  # no temporary file left
