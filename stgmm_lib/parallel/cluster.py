"""Reach a Dask scheduler or start a local cluster, route joblib to it, record who ran what, close it again.

Addresses: ``local`` or ``local:N`` start a :class:`distributed.LocalCluster` of N worker processes with one thread
each (``local``: one per core) that lives as long as the :class:`DaskCluster`; anything else is the address of a
running scheduler (``tcp://host:8786``, ``host:8786``), which is left running. joblib's Dask backend is
``joblib.parallel_config(backend="dask", client=...)``; with it, joblib sends every ``Parallel`` call to the cluster
whatever its ``n_jobs`` (a cluster with a single thread in all is the exception: joblib then runs the tasks in the
calling process).
"""

from __future__ import annotations

import logging
import os
import re
import socket
import struct
import time
import warnings
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from .workers import worker_problems

__all__ = ["ClusterError", "WorkerInfo", "DaskCluster", "connect", "dask_cluster", "parse_address"]

_LOCAL = re.compile(r"local(?::(\d+))?")
_INSTALL_HINT = "pip install 'stgmm-kit[dask]'"
_NO_DASHBOARD = {"dashboard": False, "dashboard_address": ":0"}
"""The scheduler's HTTP server on a free port (several users' clusters on one machine), without the dashboard."""


class ClusterError(RuntimeError):
    """No usable Dask cluster: the package is missing, no scheduler answers, it has no workers, or the workers do
    not run the same stgmm-kit; the message says which and what to do."""


@dataclass(frozen=True)
class WorkerInfo:
    """One Dask worker: its address, host name and threads."""

    address: str
    host: str
    threads: int


def parse_address(address: str) -> tuple[str, int | str]:
    """Read a cluster address.

    Parameters
    ----------
    address : str
        ``local``, ``local:N`` (N >= 1 worker processes) or a scheduler address (``tcp://host:port``,
        ``host:port``).

    Returns
    -------
    ("local", n_workers) or ("scheduler", address)

    Raises
    ------
    ValueError
        For an empty address, ``local:`` with something else than a positive integer, or an address without a port.
    """
    text = str(address).strip()
    if not text:
        raise ValueError("empty Dask address: give local, local:N or a scheduler address such as tcp://host:8786")
    match = _LOCAL.fullmatch(text)
    if match:
        n = int(match.group(1)) if match.group(1) else (os.cpu_count() or 1)
        if n < 1:
            raise ValueError(f"Dask address {address!r}: a local cluster needs at least 1 worker (local:N, N >= 1)")
        return "local", n
    if re.fullmatch(r"local:.*", text, flags=re.IGNORECASE):
        raise ValueError(f"Dask address {address!r}: write local or local:N with N the number of worker processes")
    if "://" not in text and not re.fullmatch(r"[^\s:/]+:\d+|\[[0-9a-fA-F:]+\]:\d+", text):
        raise ValueError(f"Dask address {address!r}: expected local, local:N or a scheduler address host:port "
                         "(e.g. tcp://10.0.0.5:8786)")
    return "scheduler", text


_GREETING_MAX_BYTES = 1 << 20


def _probe_scheduler(address: str, timeout_s: float) -> None:
    """Check that a TCP endpoint greets as a Dask scheduler does, before :class:`distributed.Client` talks to it.

    A scheduler writes its handshake as soon as it accepts a connection: 8 bytes giving the length of a small message
    (a few hundred bytes), then the message. An endpoint that accepts the connection but sends nothing (an HTTP
    server waits for a request) would make the client wait forever, and one that sends something else (an SSH
    banner) would make it allocate the exabytes its first 8 bytes read as; both are a ClusterError here, within
    ``timeout_s``. Addresses other than plain TCP (``tls://``, ``ws://``, ...) are left to distributed.
    """
    scheme, _, rest = address.rpartition("://")
    if scheme not in ("", "tcp"):
        return
    host, _, port = rest.rpartition(":")
    host = host.strip("[]") or "127.0.0.1"
    with socket.create_connection((host, int(port)), timeout=timeout_s) as probe:
        probe.settimeout(timeout_s)
        try:
            greeting = probe.recv(8, socket.MSG_WAITALL)
        except TimeoutError:
            raise ClusterError(f"{address} accepted the connection but sent nothing within {timeout_s:g} s, where a "
                               "Dask scheduler greets at once: not a Dask scheduler (an HTTP or another server?)") \
                from None
    size = struct.unpack("Q", greeting)[0] if len(greeting) == 8 else -1
    if not 0 < size <= _GREETING_MAX_BYTES:
        raise ClusterError(f"{address} answered {greeting[:8]!r}, not the greeting of a Dask scheduler (an SSH, HTTP "
                           "or another server?)")


def _import_distributed():
    try:
        import distributed
    except ImportError as error:
        raise ClusterError(f"running on Dask needs dask[distributed] ({error}); install it with {_INSTALL_HINT}") \
            from None
    return distributed


class DaskCluster:
    """A Dask cluster for the kit's parallel steps: a scheduler reached at an address, or a LocalCluster started here.

    Parameters
    ----------
    address : str
        See :func:`parse_address`.
    timeout_s : float
        Seconds to wait for the scheduler to answer and for a first worker.

    Raises
    ------
    ValueError
        Malformed address.
    ClusterError
        dask[distributed] missing, no scheduler answering at the address, no worker, or a worker without the same
        stgmm-kit (:func:`stgmm_lib.parallel.workers.worker_problems`).

    Notes
    -----
    Use it as a context manager (joblib goes to the cluster inside the block, and a local cluster is closed at its
    end), or call :meth:`activate` and :meth:`close` (a notebook that spans cells).
    """

    def __init__(self, address: str, *, timeout_s: float = 5.0) -> None:
        kind, value = parse_address(address)
        distributed = _import_distributed()
        self.address = str(address)
        self.timeout_s = float(timeout_s)
        self._local = None
        self._config = None
        self.client = None
        try:
            if kind == "local":
                self._local = self._start_local(distributed, int(value))
                self.client = distributed.Client(self._local, timeout=f"{self.timeout_s}s")
            else:
                self.client = self._connect(distributed, str(value))
            self._wait_for_workers()
            self._check_workers()
        except BaseException:
            self.close()
            raise
        self._since = time.time()
        self.client.get_task_stream(start=self._since)  # registers the scheduler's task record

    def _start_local(self, distributed, n_workers: int):
        try:
            return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=logging.ERROR,
                                            scheduler_kwargs=_NO_DASHBOARD)
        except Exception as error:
            raise ClusterError(
                f"could not start a local Dask cluster of {n_workers} worker processes ({type(error).__name__}: "
                f"{error}); in a script, start it under `if __name__ == \"__main__\":` (the workers are new "
                "processes that import the script)") from None

    def _connect(self, distributed, address: str):
        hint = (f"Start one (`dask scheduler`, then `dask worker {address}` on every machine), check the address, or "
                "use local:N for worker processes on this machine")
        try:
            _probe_scheduler(address, self.timeout_s)
            return distributed.Client(address, timeout=f"{self.timeout_s}s")
        except ClusterError as error:
            raise ClusterError(f"{error}. {hint}") from None
        except (OSError, TimeoutError) as error:
            raise ClusterError(f"no Dask scheduler answered at {address} within {self.timeout_s:g} s ({error}). "
                               f"{hint}") from None
        except Exception as error:  # the endpoint answers, but not in the Dask protocol
            raise ClusterError(f"{address} is not a Dask scheduler ({type(error).__name__}: {error}). {hint}") \
                from None

    def _wait_for_workers(self) -> None:
        try:
            self.client.wait_for_workers(1, timeout=self.timeout_s)
        except (TimeoutError, OSError):
            raise ClusterError(
                f"the Dask scheduler at {self.scheduler_address} has no workers (none joined within "
                f"{self.timeout_s:g} s); start them with `dask worker {self.scheduler_address}`") from None

    def _check_workers(self) -> None:
        errors, notes = worker_problems(self.client)
        if errors:
            raise ClusterError("the Dask workers must run the same stgmm-kit as this process: " + "; ".join(errors)
                               + f". Install it on every worker ({_INSTALL_HINT}, from the same sources) and "
                               "restart the workers")
        if notes:
            warnings.warn("Dask workers with other versions of numerical packages (results may differ in the last "
                          "digits): " + "; ".join(notes), RuntimeWarning, stacklevel=3)

    # ------------------------------------------------------------------ what the cluster is
    @property
    def scheduler_address(self) -> str:
        """The scheduler's address (of the local cluster, when one was started)."""
        return str(self.client.scheduler.address)

    @property
    def started_here(self) -> bool:
        """True for a ``local[:N]`` cluster, which :meth:`close` shuts down."""
        return self._local is not None

    def workers(self) -> list[WorkerInfo]:
        """The workers connected now, sorted by address."""
        try:
            info = self.client.scheduler_info(n_workers=-1)["workers"]  # newer versions list 5 unless asked
        except TypeError:
            info = self.client.scheduler_info()["workers"]
        return sorted((WorkerInfo(address, str(w.get("host", "")), int(w.get("nthreads", 0)))
                       for address, w in info.items()), key=lambda w: w.address)

    def tasks_per_worker(self) -> dict[str, int]:
        """Tasks the scheduler recorded as run on each worker since this object connected, from its task stream
        (joblib sends its calls in batches: one task may hold several calls). Connected workers that ran nothing
        count 0; workers that left keep their count."""
        counts = Counter(str(record.get("worker")) for record in self.client.get_task_stream(start=self._since))
        return {**{w.address: 0 for w in self.workers()}, **counts}

    def describe(self) -> dict:
        """For a report: ``{"address", "scheduler", "started_here", "workers": [{"address", "host", "threads",
        "tasks"}]}``."""
        tasks = self.tasks_per_worker()
        return {"address": self.address, "scheduler": self.scheduler_address, "started_here": self.started_here,
                "workers": [{"address": w.address, "host": w.host, "threads": w.threads,
                             "tasks": tasks.get(w.address, 0)} for w in self.workers()]}

    # ------------------------------------------------------------------ joblib on the cluster
    def activate(self) -> None:
        """Send joblib's ``Parallel`` calls of this thread to the cluster until :meth:`deactivate` or :meth:`close`."""
        if self._config is None:
            import joblib

            self._config = joblib.parallel_config(backend="dask", client=self.client,
                                                  wait_for_workers_timeout=self.timeout_s)
            self._config.__enter__()

    def deactivate(self) -> None:
        """Restore joblib's previous backend."""
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None

    def close(self) -> None:
        """Restore joblib's backend, disconnect, and shut a local cluster down (a remote scheduler keeps running)."""
        self.deactivate()
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
        if self._local is not None:
            self._local.close()

    def __enter__(self) -> DaskCluster:
        self.activate()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"DaskCluster({self.address!r}, scheduler={self.scheduler_address!r})"


@contextmanager
def dask_cluster(address: str | None, *, timeout_s: float = 5.0) -> Iterator[DaskCluster | None]:
    """joblib on a Dask cluster for the ``with`` block; ``None`` changes nothing (local joblib workers).

    Parameters
    ----------
    address : str or None
        ``local``, ``local:N`` or a scheduler address (see :func:`parse_address`); None: no cluster.
    timeout_s : float
        Seconds to wait for the scheduler and a first worker.

    Yields
    ------
    DaskCluster or None
    """
    if address is None:
        yield None
        return
    with DaskCluster(address, timeout_s=timeout_s) as cluster:
        yield cluster


def connect(address: str | None, *, timeout_s: float = 5.0) -> DaskCluster | None:
    """joblib on a Dask cluster from here on (a notebook's ``dask_address`` parameter); ``None`` changes nothing.

    Unlike :func:`dask_cluster` the cluster stays active after the call, for the cells that follow; a ``local[:N]``
    cluster is shut down when the process ends (or by :meth:`DaskCluster.close`).

    Parameters
    ----------
    address : str or None
        ``local``, ``local:N`` or a scheduler address (see :func:`parse_address`); None: local joblib workers.
    timeout_s : float
        Seconds to wait for the scheduler and a first worker.

    Returns
    -------
    DaskCluster or None
    """
    if address is None:
        return None
    cluster = DaskCluster(address, timeout_s=timeout_s)
    cluster.activate()
    return cluster
