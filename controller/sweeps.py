"""Sweeps of simulated trials on Dask distributed: a local cluster of this machine's cores, or any cluster.

    with sweep_client(workers=None, scheduler=None) as client:     # LocalCluster, one process per core
        results = run_sweep(client, run_trial_chunk, cfg_dict, specs, progress=True)

The work is a list of items (trial specifications); it is cut into chunks of consecutive items, each chunk
is one Dask task, and the results stream back as the chunks finish (a progress bar on stderr counts the
items). Every item carries its own seed, so the results do not depend on the chunking, on the number of
workers or on where they ran; they are returned in the items' order.

A worker that dies while it holds a chunk: the scheduler runs the chunk again on another worker (Dask's
own rescheduling, up to ``distributed.scheduler.allowed-failures`` times); a chunk that keeps killing its
workers ends the sweep with :class:`SweepError` (never a silently smaller study).

``scheduler=None`` and ``workers=1``: the items run in this process, one after the other, without Dask
(the same results; debugging and small tests).

On a SLURM cluster, start the workers with dask-jobqueue and pass its scheduler's address (docs/insilico.md).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import uuid
from collections.abc import Callable, Iterator, Sequence

from controller.errors import UsageError

# connecting to a scheduler that does not answer gives up after this long (a clear error, exit 2)
CONNECT_TIMEOUT_S = 5.0


class SweepError(Exception):
    """The sweep could not be completed (a chunk kept failing); the message is one line."""


def add_sweep_options(p: argparse.ArgumentParser) -> None:
    """--workers, --scheduler, --chunk, --no-progress: where and how a command's trials run."""
    p.add_argument("--workers", type=int, metavar="N",
                   help="local Dask cluster of N worker processes (default: one per core; 1: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on the Dask cluster of this scheduler, e.g. tcp://HOST:8786 (see docs/insilico.md)")
    p.add_argument("--chunk", type=int, metavar="K", help="trials per Dask task (default: automatic)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--engine", default="auto", metavar="E",
                   help="auto (default): trials without a track file run compiled (numba), the others in "
                        "Python; compiled; python (docs/insilico.md)")


def check_sweep_options(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    if args.chunk is not None and args.chunk < 1:
        raise UsageError(f"--chunk must be at least 1, got {args.chunk}")
    if args.engine not in ("auto", "compiled", "python"):
        raise UsageError(f"--engine must be auto, compiled or python, got {args.engine!r}")
    if args.engine == "compiled" and getattr(args, "out_dir", None):
        raise UsageError("--engine compiled writes no track files; leave out --out-dir or use --engine auto")
    if args.scheduler is not None and args.workers is not None:
        raise UsageError("--workers sizes the local cluster; with --scheduler the cluster's own workers run")


def _quiet_dask() -> None:
    import logging

    for name in ("distributed", "distributed.scheduler", "distributed.worker", "distributed.nanny",
                 "distributed.core", "distributed.http.proxy", "distributed.utils_perf"):
        logging.getLogger(name).setLevel(logging.ERROR)


@contextlib.contextmanager
def sweep_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[object | None]:
    """A Dask client: of ``scheduler`` (an address), else of a LocalCluster of ``workers`` processes
    (default: the machine's cores). Yields None for ``workers == 1`` without a scheduler (in-process).

    Raises UsageError (one line) when the scheduler cannot be reached.
    """
    if scheduler is None and workers == 1:
        yield None
        return
    from distributed import Client, LocalCluster

    _quiet_dask()
    if scheduler is not None:
        if "://" not in scheduler:
            raise UsageError(f"--scheduler needs an address like tcp://HOST:8786, got {scheduler!r}")
        _check_reachable(scheduler)
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S:g}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            detail = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise UsageError(f"cannot reach the Dask scheduler at {scheduler}: {detail}") from None
        try:
            yield client
        finally:
            client.close()
        return
    import logging

    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    try:
        client = Client(cluster, set_as_default=False)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _check_reachable(address: str) -> None:
    """A tcp:// scheduler that refuses the connection fails at once (Dask would retry until its timeout)."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if parts.scheme != "tcp":
        return
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        raise UsageError(f"--scheduler: bad port in {address!r}") from None
    if not host or not port:
        raise UsageError(f"--scheduler needs an address like tcp://HOST:8786, got {address!r}")
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as err:
        raise UsageError(f"cannot reach the Dask scheduler at {address}: {err.strerror or err}") from None


def chunk_size(n_items: int, n_workers: int) -> int:
    """About four chunks per worker: small enough to balance the load and to lose little with a worker,
    large enough that the per-task overhead (a few ms) does not count."""
    return max(1, math.ceil(n_items / max(1, 4 * n_workers)))


def chunks(items: Sequence, size: int) -> list[tuple[int, list]]:
    """(index of the first item, items) for consecutive chunks of ``size`` items."""
    return [(i, list(items[i:i + size])) for i in range(0, len(items), size)]


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="trial", file=sys.stderr, disable=not enabled, leave=False,
                dynamic_ncols=True, mininterval=0.5)


def run_sweep(client, fn: Callable[[object, list], list], shared, items: Sequence, *,
              chunk: int | None = None, progress: bool = False,
              on_chunk: Callable[[int, list], None] | None = None) -> list:
    """``fn(shared, chunk_items) -> results`` (one result per item) over all items, in chunks on the
    client's cluster (or here when ``client`` is None). Returns the results in the items' order.

    ``fn`` must be a module-level function (the workers import it). ``on_chunk(first_index, results)``
    is called here as each chunk's results arrive.
    """
    items = list(items)
    if not items:
        return []
    if client is None:
        size = chunk or len(items)
        out: list = []
        with _progress_bar(len(items), progress) as bar:
            for first, part in chunks(items, size):
                res = fn(shared, part)
                out.extend(res)
                bar.update(len(part))
                if on_chunk is not None:
                    on_chunk(first, res)
        return out

    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    n_workers = max(1, len(client.scheduler_info().get("workers", {})) or 1)
    size = chunk or chunk_size(len(items), n_workers)
    parts = chunks(items, size)
    sweep_id = uuid.uuid4().hex[:12]
    futures = {}
    for first, part in parts:
        # ``shared`` (a configuration: a few kB) goes with every task, so a lost worker loses no data
        f = client.submit(fn, shared, part, pure=False, key=f"tankside-{sweep_id}-chunk-{first}")
        futures[f] = (first, len(part))
    results: dict[int, list] = {}
    try:
        with _progress_bar(len(items), progress) as bar:
            for f in as_completed(list(futures), loop=client.loop):
                first, n = futures[f]
                try:
                    res = f.result()
                except KilledWorker as err:
                    raise SweepError(f"trials {first}..{first + n - 1} killed their workers repeatedly; "
                                     f"the sweep was not completed ({str(err).splitlines()[0]})") from None
                if len(res) != n:
                    raise SweepError(f"chunk at trial {first} returned {len(res)} results for {n} trials")
                results[first] = res
                bar.update(n)
                if on_chunk is not None:
                    on_chunk(first, res)
    finally:
        for f in futures:
            f.release()
    return [r for first, _ in parts for r in results[first]]
