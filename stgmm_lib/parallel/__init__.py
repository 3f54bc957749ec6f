"""Parallel steps on a Dask cluster: one switch for every joblib entry point of the kit.

The kit's parallel steps (per-subject model sweeps, KL divergences and Monte Carlo pairs, the recordings batch, the
robot learning procedures, the Mountain Car runs) all run through :mod:`joblib`. Inside :func:`dask_cluster` they
run on a Dask cluster instead of local processes, through joblib's Dask backend; nothing else changes::

    from stgmm_lib.parallel import dask_cluster
    with dask_cluster("local:2") as cluster:            # or "tcp://scheduler:8786"
        run = run_kld_analysis(trajectories, cache_dir="results/cache/subject_models")
    print(cluster.describe())                            # scheduler, workers, tasks each worker ran

``local[:N]`` starts a :class:`distributed.LocalCluster` of N worker processes (one thread each) for the block and
closes it afterwards; any other address names a running scheduler. A missing scheduler, a scheduler without workers
and workers without the same stgmm-kit are reported within seconds (:class:`ClusterError`). Results do not depend
on the cluster: every task is seeded by what it computes, never by the worker or the order tasks finish in. Tasks
read recordings and write cache entries by path, so on several machines the data and output folders belong on a
file system the workers share (the cache still works without one: the calling process writes what the workers
could not). Needs the ``dask`` extra (``pip install 'stgmm-kit[dask]'``).
"""

from .cluster import ClusterError, DaskCluster, WorkerInfo, connect, dask_cluster, parse_address
from .workers import installation, installation_problems

__all__ = ["ClusterError", "DaskCluster", "WorkerInfo", "connect", "dask_cluster", "parse_address", "installation",
           "installation_problems"]
