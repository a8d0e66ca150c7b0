"""Sweeps from Python: the runs of a sweep file (``swarmflow sweep``'s) as
a pandas DataFrame, run here or on a Dask cluster.

>>> import swarmflow
>>> df = swarmflow.sweep("study.toml")                      # doctest: +SKIP
>>> df = swarmflow.sweep("study.toml", client="local")      # a LocalCluster
>>> from dask.distributed import Client                     # doctest: +SKIP
>>> df = swarmflow.sweep("study.toml", client=Client("tcp://scheduler:8786"))

The rows are those of the CLI's ``runs.csv`` for the same sweep file:
the same run ids, the same columns, the same numbers (each run is
deterministic, wherever it runs).
"""

from __future__ import annotations

import os
from typing import Any, Optional

from ._core import Sweep

__all__ = ["sweep", "Sweep"]


def _run_on_worker(path: str, run_id: str) -> str:
    """One run, on a Dask worker: the sweep file is read there (it must be
    at the same path, as on a shared file system) and the run's
    ``metrics.json`` comes back as text. One thread: the workers are the
    parallelism."""
    return Sweep(path).run(run_id, threads=1)


def sweep(
    path: str | os.PathLike,
    out: Optional[str | os.PathLike] = None,
    client: Any = None,
    threads: Optional[int] = None,
):
    """Runs every run of the sweep file ``path`` and returns a
    ``pandas.DataFrame`` equal to the CLI's ``runs.csv``.

    - ``out``: an output folder as ``swarmflow sweep --out`` writes it
      (``runs/<run>/``, ``runs.csv``, ``summary.csv`` and their Arrow
      copies; not ``sweep.svg``); runs already finished there are not run
      again.
    - ``client``: ``None`` runs here, one run after another on every core
      (``threads``); a ``dask.distributed.Client`` runs one task per run on
      its cluster (a ``LocalCluster``, dask-jobqueue's ``SLURMCluster``,
      Kubernetes...), each worker with swarmflow installed and the sweep
      file (and its scenario) at the same path; ``"local"`` starts a
      ``LocalCluster`` for the call and closes it after.
    """
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError('swarmflow.sweep needs pandas: pip install "swarmflow[study]"') from e
    path = os.fspath(path)
    s = Sweep(path)
    ids = s.ids()
    outdir = os.fspath(out) if out is not None else None
    results: dict[str, str] = {}
    if outdir is not None:
        for i in ids:
            done = s.finished(outdir, i)
            if done is not None:
                results[i] = done
    pending = [i for i in ids if i not in results]
    own = None
    if client == "local":
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as e:  # pragma: no cover
            raise ImportError('client="local" needs dask.distributed: pip install "swarmflow[study]"') from e
        own = Client(LocalCluster(processes=True, threads_per_worker=1, dashboard_address=None))
        client = own
    try:
        if client is None:
            for i in pending:
                results[i] = s.run(i, threads=threads)
                if outdir is not None:
                    s.write_run(outdir, i, results[i])
        else:
            absolute = os.path.abspath(path)
            futures = client.map(_run_on_worker, [absolute] * len(pending), pending, pure=False)
            for i, text in zip(pending, client.gather(futures)):
                results[i] = text
                if outdir is not None:
                    s.write_run(outdir, i, text)
    finally:
        if own is not None:
            cluster = own.cluster
            own.close()
            cluster.close()
    columns, rows = s.table(list(results.items()), outdir)
    return pd.DataFrame(rows, columns=columns)
