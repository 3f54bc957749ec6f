"""The parallel steps on a Dask LocalCluster of two worker processes: the tables of ``n_jobs=1`` bit for bit, tasks on
every worker (asked from the scheduler), the cache written by the workers and reused, and clear errors within
seconds for a wrong address, a scheduler without workers and a worker without the kit."""

import logging
import socket
import time

import distributed
import numpy as np
import pandas as pd
import pytest

from stgmm_lib.parallel import ClusterError, DaskCluster, dask_cluster, installation, installation_problems, \
    parse_address
from stgmm_lib.rl import THESIS_TABLE_2_MOC, ExperimentSetup, mountain_car_sweep, run_experiment
from stgmm_lib.stroke import READINGS, run_kld_analysis


QUIET = dict(dashboard_address=None, silence_logs=logging.ERROR, scheduler_kwargs={"dashboard_address": ":0"})


@pytest.fixture(scope="module")
def cluster():
    c = DaskCluster("local:2", timeout_s=30)
    yield c
    c.close()


@pytest.fixture
def on_cluster(cluster):
    cluster.activate()
    yield cluster
    cluster.deactivate()


def _trajectories(n_per_group=2, n_trials=6, n_t=40, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(-1, 1, n_t)
    rows = []
    for s in range(2 * n_per_group):
        group = "control" if s < n_per_group else "stroke"
        for target in ("NC", "FC"):
            for trial in range(1, n_trials + 1):
                for joint in ("EE", "SA"):
                    value = np.tanh((4 if group == "control" else 2.5) * (t - rng.normal(0, 0.1))) \
                        + rng.normal(0, 0.05, n_t)
                    rows.append(pd.DataFrame({"subject": f"P{s}", "group": group, "target": target, "trial": trial,
                                              "set": 1, "session": "PRE", "joint": joint, "t": (t + 1) / 2,
                                              "time": (t + 1) / 2, "value": value}))
    return pd.concat(rows, ignore_index=True)


def _analysis(traj, **kwargs):
    return run_kld_analysis(traj, reading=READINGS["previous"].replace(k_range=range(2, 5)), joints=("EE", "SA"),
                            mc_samples=300, floor_subjects=["P0", "P2"],
                            progress=False, **kwargs)


def _files(folder):
    return {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}


def test_ch3_fits_and_scores_on_the_cluster_equal_the_serial_run(on_cluster, tmp_path):
    traj = _trajectories()
    on_cluster.deactivate()
    serial = _analysis(traj, n_jobs=1)
    on_cluster.activate()
    before = on_cluster.tasks_per_worker()
    cache = tmp_path / "cache"
    first = _analysis(traj, cache_dir=cache)
    pd.testing.assert_frame_equal(first.scores, serial.scores, check_exact=True)
    pd.testing.assert_frame_equal(first.floor, serial.floor, check_exact=True)
    for key, model in serial.models.models.items():
        assert np.array_equal(first.models.models[key].gmm.means, model.gmm.means)
        assert np.array_equal(first.models.models[key].bic.to_numpy(), model.bic.to_numpy())
    for cell, matrix in serial.matrices.items():
        pd.testing.assert_frame_equal(first.matrices[cell], matrix, check_exact=True)
    tasks = on_cluster.tasks_per_worker()
    assert len(tasks) == 2 and all(tasks[w] > before[w] for w in tasks), (before, tasks)  # the run used both

    written = _files(cache)  # models, KL rows and Monte Carlo pairs, all written by the workers
    assert sum(n.endswith(".npz") for n in written) == 4 * 2 * 2 + 2 * 2 * 2 * 2 and any(n.startswith("klrow_") for n in written)
    again = _analysis(traj, cache_dir=cache)
    assert again.n_fitted == 0 and again.n_cached == first.n_fitted
    assert _files(cache) == written  # nothing recomputed or rewritten
    pd.testing.assert_frame_equal(again.scores, serial.scores, check_exact=True)


def test_rl_experiment_and_mountain_car_on_the_cluster_equal_the_serial_run(on_cluster, trajectory):
    setup = ExperimentSetup(trajectory, 0.05, np.array(THESIS_TABLE_2_MOC), (0, 3, 5))
    kwargs = dict(goals=("C1", "B1"), n_runs=2, seed=5, setup=setup, progress=False)
    on_cluster.deactivate()
    serial = run_experiment(n_jobs=1, **kwargs)
    serial_car = mountain_car_sweep([0.5, 1.0], [0.9], n_runs=2, n_episodes=5)
    on_cluster.activate()
    before = sum(on_cluster.tasks_per_worker().values())
    on = run_experiment(**kwargs)
    car = mountain_car_sweep([0.5, 1.0], [0.9], n_runs=2, n_episodes=5)
    assert sum(on_cluster.tasks_per_worker().values()) >= before + 2
    assert on.equals(serial) and on["pybullet_reached"].all()
    assert car.equals(serial_car)


def test_describe_names_the_scheduler_and_workers(cluster):
    info = cluster.describe()
    assert info["started_here"] and info["scheduler"].startswith("tcp://")
    assert len(info["workers"]) == 2 and all(w["threads"] == 1 for w in info["workers"])


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_no_scheduler_at_the_address_is_reported_within_seconds():
    address = f"tcp://127.0.0.1:{_free_port()}"
    start = time.perf_counter()
    with pytest.raises(ClusterError, match=f"no Dask scheduler answered at {address} within 2 s"):
        with dask_cluster(address, timeout_s=2):
            pass
    assert time.perf_counter() - start < 6


@pytest.mark.parametrize("address, problem", [("local:0", "at least 1 worker"), ("local:two", "local:N"),
                                              ("", "empty"), ("scheduler-without-port", "host:port")])
def test_malformed_addresses(address, problem):
    with pytest.raises(ValueError, match=problem):
        parse_address(address)


def test_addresses_that_are_accepted():
    assert parse_address("local:3") == ("local", 3)
    assert parse_address("localhost:8786") == ("scheduler", "localhost:8786")
    assert parse_address(" tcp://10.1.2.3:8786 ") == ("scheduler", "tcp://10.1.2.3:8786")
    assert parse_address("local")[0] == "local"


def test_a_scheduler_without_workers_is_reported():
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp", **QUIET) as empty:
        start = time.perf_counter()
        with pytest.raises(ClusterError, match="has no workers"):
            DaskCluster(empty.scheduler_address, timeout_s=1)
        assert time.perf_counter() - start < 5


def test_a_worker_without_the_kit_is_reported(tmp_path):
    hide = tmp_path / "hide_kit.py"
    hide.write_text("import sys\nsys.modules['stgmm_lib'] = None  # this worker cannot import the kit\n")
    with distributed.LocalCluster(n_workers=1, processes=True, preload=[str(hide)], **QUIET) as bare:
        start = time.perf_counter()
        with pytest.raises(ClusterError, match="cannot import stgmm_lib.*Install it on every worker"):
            DaskCluster(bare.scheduler_address, timeout_s=5)
        assert time.perf_counter() - start < 5


def test_installation_differences():
    here = installation()
    other_kit = dict(here, source="0" * 16)
    other_numpy = dict(here, packages={**here["packages"], "numpy": "1.0"})
    errors, notes = installation_problems(here, {"tcp://a:1": here, "tcp://b:1": other_kit,
                                                 "tcp://c:1": ImportError("no module"), "tcp://d:1": other_numpy})
    assert len(errors) == 2 and errors[0].startswith("tcp://b:1 runs stgmm-kit") and "tcp://c:1 cannot" in errors[1]
    assert notes == [f"tcp://d:1: numpy 1.0 (here {here['packages']['numpy']})"]


SUMS_ON_THE_CLUSTER = (
    "import pandas as pd\n"
    "from joblib import Parallel, delayed\n"
    "from stgmm_lib.notebook import setup_notebook\n"
    "from stgmm_lib.parallel import connect\n"
    "ctx = setup_notebook('01_sums', out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)\n"
    "cluster = connect(dask_address)\n"
    "sums = Parallel(n_jobs=-1)(delayed(sum)(range(n)) for n in range(20))\n"
    "ctx.save_table(pd.DataFrame({'sum': sums, 'cluster': [cluster is not None] * 20}), 'table_sums', caption='sums')\n"
)


def _sums_notebook(folder):
    import nbformat

    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell('out_dir = "../results"\nquick = False\nseed = 0\ndata_dir = None\n'
                                       "dask_address = None  # a scheduler or local:N")
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params, nbformat.v4.new_code_cell(SUMS_ON_THE_CLUSTER)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    folder.mkdir()
    nbformat.write(nb, folder / "01_sums.ipynb")
    return folder


def test_reproduce_sends_the_notebooks_to_the_cluster_and_reports_it(cluster, tmp_path, monkeypatch):
    from stgmm_lib.cli import main

    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    books, out = _sums_notebook(tmp_path / "nbs"), tmp_path / "out"
    before = cluster.tasks_per_worker()
    assert main(["reproduce", "--out", str(out), "--notebooks", str(books), "--dask", cluster.scheduler_address]) == 0
    table = pd.read_csv(out / "tables" / "table_sums.csv")
    assert table["sum"].tolist() == [sum(range(n)) for n in range(20)] and table["cluster"].all()
    assert sum(cluster.tasks_per_worker().values()) > sum(before.values())  # the notebook's tasks ran there
    report = (out / "report.md").read_text()
    line = next(line for line in report.splitlines() if line.startswith("- **dask**"))
    assert f"a running scheduler, scheduler {cluster.scheduler_address}" in line
    assert all(w.address in line for w in cluster.workers()) and "tasks)" in line


def test_reproduce_refuses_a_wrong_address_within_seconds(tmp_path, capsys):
    from stgmm_lib.cli import main

    books = _sums_notebook(tmp_path / "nbs")
    assert main(["reproduce", "--out", str(tmp_path / "a"), "--notebooks", str(books), "--dask", "local:none"]) == 2
    assert "local:N" in capsys.readouterr().err
    start = time.perf_counter()
    address = f"tcp://127.0.0.1:{_free_port()}"
    assert main(["reproduce", "--out", str(tmp_path / "b"), "--notebooks", str(books), "--dask", address]) == 2
    assert f"no Dask scheduler answered at {address}" in capsys.readouterr().err
    assert time.perf_counter() - start < 10
    assert not (tmp_path / "b" / "executed").exists()  # nothing ran


@pytest.fixture
def not_a_scheduler():
    """Two endpoints that accept TCP connections but are no Dask scheduler: a silent HTTP server and an SSH banner."""
    import http.server
    import socketserver
    import threading

    class Banner(socketserver.BaseRequestHandler):
        def handle(self):
            self.request.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")

    servers = {"http": http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler),
               "ssh": socketserver.ThreadingTCPServer(("127.0.0.1", 0), Banner)}
    for server in servers.values():
        server.daemon_threads = True
        threading.Thread(target=server.serve_forever, daemon=True).start()
    yield {kind: f"tcp://127.0.0.1:{server.server_address[1]}" for kind, server in servers.items()}
    for server in servers.values():
        server.shutdown()
        server.server_close()


def test_an_endpoint_that_is_not_a_dask_scheduler_is_one_clear_line(not_a_scheduler, tmp_path, capsys):
    """It used to hang (an HTTP server waits for a request) or end in a 40-line traceback ("Unable to allocate 3.07
    EiB": an SSH banner read as a message length)."""
    from stgmm_lib.cli import main

    expected = {"http": "accepted the connection but sent nothing within 2 s", "ssh": "answered b'SSH-2.0-', not the "
                "greeting of a Dask scheduler"}
    for kind, address in not_a_scheduler.items():
        start = time.perf_counter()
        with pytest.raises(ClusterError, match=expected[kind]):
            DaskCluster(address, timeout_s=2)
        assert time.perf_counter() - start < 6
    books = _sums_notebook(tmp_path / "nbs")
    assert main(["reproduce", "--out", str(tmp_path / "out"), "--notebooks", str(books), "--dask",
                 not_a_scheduler["ssh"]]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not the greeting of a Dask scheduler" in err
