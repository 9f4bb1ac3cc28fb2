"""Run a batch of planning tasks on one network: here, on a local process pool, or on a Dask cluster.

A task is a picklable callable ``task(network) -> result`` (see :mod:`planner.planning`). Tasks
are sent in chunks; results come back in task order, whatever ran them, so a batch gives the same
plans serially, on ``workers`` processes or on a cluster.

- The process pool forks this process after the caller has built the network's arrays; the
  network is a module global the children inherit, so the networkx model and the arrays are shared
  copy-on-write, never pickled or copied per task (``gc.freeze`` keeps the collector from touching,
  and so copying, the inherited objects).
- On Dask (``distributed``, an existing scheduler's address or a ``Client``) the network, with the
  arrays the caller built, is pickled once here and its bytes scattered to every worker; each
  worker unpickles it once, in its first chunk, and keeps it for the other chunks, so it builds
  nothing. (Scattering the network itself made Dask unpickle it on one worker and pickle it
  again to copy it to the next: 27 s for Delaware as three layers.) The planners send it without
  its graph (:meth:`planner.airspace.network.AirwayNetwork.without_graph`). The next batch on the same
  ``Client`` whose network pickles to the same bytes sends and unpickles nothing: the scattered
  bytes and the workers' network are kept, by the bytes' digest, until a batch brings other bytes.

Chunks' results come back pickled by the worker and unpickled here. Pickling runs with the cyclic
garbage collector paused: a network, or the routes of thousands of drones, is millions of new
objects, and the collections they trigger took three quarters of the time.

Each chunk reports its process's peak resident memory, so the batch reports it per process.
"""

from __future__ import annotations

import asyncio
import gc
import hashlib
import multiprocessing
import os
import pickle
import resource
import sys
import threading
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

from planner.errors import PlannerError

__all__ = ["Batch", "Progress", "run_tasks", "peak_rss_mb"]

#: ``progress(done, total)`` after each chunk of tasks.
Progress = Callable[[int, int], None]
#: Chunks per worker: enough to balance uneven tasks and to show progress, few enough to cost nothing.
CHUNKS_PER_WORKER = 16
#: How long to try to reach a Dask scheduler before giving up.
DASK_CONNECT_TIMEOUT_S = 20.0


@dataclass(frozen=True, slots=True)
class Batch:
    """The results of a batch, in task order, and the peak resident memory (MB) of each process that ran it."""

    results: list
    peak_rss_mb: dict[str, float] = field(default_factory=dict)


def peak_rss_mb() -> float:
    """This process's peak resident set size in MB (shared pages included, as the kernel counts them).

    On Linux the high-water mark of the process's own memory (``VmHWM``): ``ru_maxrss`` survives
    ``exec``, so a process spawned by a large one, as Dask starts its workers, would report the
    size of its parent.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


def run_tasks(
    network,
    tasks: Sequence[Callable],
    *,
    workers: int = 1,
    dask=None,
    progress: Progress | None = None,
) -> Batch:
    """``[task(network) for task in tasks]``, here (``workers=1``), on ``workers`` forked processes,
    or on the Dask cluster ``dask`` (a scheduler address or a ``distributed.Client``)."""
    if workers < 1:
        raise PlannerError(f"workers must be >= 1, got {workers!r}")
    if dask is not None and tasks:                         # nothing to do sends nothing
        return _on_dask(network, tasks, dask, progress)
    if workers == 1 or len(tasks) < 2:
        results = []
        for done, task in enumerate(tasks, start=1):
            results.append(task(network))
            if progress:
                progress(done, len(tasks))
        return Batch(results, {"main": peak_rss_mb()})
    return _on_pool(network, tasks, workers, progress)


def _chunks(tasks: Sequence, workers: int) -> list[tuple[int, list]]:
    size = max(1, -(-len(tasks) // (workers * CHUNKS_PER_WORKER)))
    return [(start, list(tasks[start:start + size])) for start in range(0, len(tasks), size)]


def _run_chunk(network, chunk: tuple[int, list]) -> tuple[int, list, str, float]:
    start, tasks = chunk
    return start, [task(network) for task in tasks], f"pid {os.getpid()}", peak_rss_mb()


def _collect(outcomes, total: int, progress: Progress | None, memory: dict) -> list:
    results: list = [None] * total
    done = 0
    for start, chunk_results, process, rss in outcomes:
        results[start:start + len(chunk_results)] = chunk_results
        memory[process] = max(rss, memory.get(process, 0.0))
        done += len(chunk_results)
        if progress:
            progress(done, total)
    return results


#: The network a forked worker plans on (set in the parent just before the fork).
_NETWORK = None


def _in_forked_worker(chunk) -> bytes:
    return _dumps(_run_chunk(_NETWORK, chunk))


def _on_pool(network, tasks: Sequence, workers: int, progress: Progress | None) -> Batch:
    global _NETWORK
    if "fork" not in multiprocessing.get_all_start_methods():
        raise PlannerError("planning on several workers needs processes started by fork (Linux, BSD)")
    memory: dict[str, float] = {}
    _NETWORK = network
    gc.collect()
    gc.freeze()
    try:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            outcomes = map(_loads, pool.imap_unordered(_in_forked_worker, _chunks(tasks, workers)))
            results = _collect(outcomes, len(tasks), progress, memory)
    finally:
        _NETWORK = None
        gc.unfreeze()
    memory["main"] = peak_rss_mb()
    return Batch(results, memory)


#: On a Dask worker: ``(token, network)`` of the network it last unpickled.
_UNPICKLED: tuple[str, object] | None = None
_UNPICKLING = threading.Lock()


def _run_chunk_on_dask(pickled: bytes, token: str, chunk) -> bytes:
    """``_run_chunk`` on the network of ``token``, unpickled once per worker; its results pickled."""
    global _UNPICKLED
    with _UNPICKLING:
        if _UNPICKLED is None or _UNPICKLED[0] != token:
            _UNPICKLED = None                              # let the last batch's network go first
            _UNPICKLED = (token, _loads(pickled))
        network = _UNPICKLED[1]
    return _dumps(_run_chunk(network, chunk))


#: On the client: ``(client, token, future)`` of the network last scattered, for the next batch.
_SCATTERED: tuple | None = None


def _scattered(client, network):
    """The future of ``network``'s pickled bytes on ``client``'s workers, and their digest:
    scattered on the first batch, then reused while the client and the data last and the bytes
    are the same (a batch whose tasks need another table sends its copy again). Every batch
    pickles and hashes its copy: about 0.1 s for Delaware's, which carries no graph."""
    global _SCATTERED
    pickled = _dumps(network)
    token = hashlib.blake2b(pickled, digest_size=16).hexdigest()
    if _SCATTERED is not None:
        owner, last_token, shared = _SCATTERED
        if owner is client and last_token == token and shared.status == "finished":
            return shared, token
    _SCATTERED = None                                       # let the last network's bytes go first
    shared = client.scatter(pickled, broadcast=True, hash=False)
    _SCATTERED = (client, token, shared)
    return shared, token


def _forget_scattered(client) -> None:
    """Drop what :func:`_scattered` keeps for ``client`` (a client the batch made and closes)."""
    global _SCATTERED
    if _SCATTERED is not None and _SCATTERED[0] is client:
        _SCATTERED = None


def _dumps(value) -> bytes:
    """``pickle.dumps`` with the cyclic garbage collector paused (see the module's docstring)."""
    with _collector_paused():
        return pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)


def _loads(data: bytes):
    """``pickle.loads`` with the cyclic garbage collector paused."""
    with _collector_paused():
        return pickle.loads(data)


@contextmanager
def _collector_paused():
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _connect(client_type, address: str):
    """A ``Client`` of the scheduler at ``address``, or a :class:`PlannerError` saying what answered
    within :data:`DASK_CONNECT_TIMEOUT_S`: nothing (a dead port), no Dask scheduler (garbage, an HTTP
    server, a worker), or silence (distributed's own timeout does not bound a peer that accepts and never
    speaks, so the wait is bounded here).

    What answers is asked who it is first (:func:`_identity`, on an event loop of its own that ends with
    the question), and a ``Client`` made only for a scheduler: a ``Client`` abandoned half made would be
    collected at any later moment, and its ``__del__`` then takes distributed's one ``LoopRunner`` lock,
    which deadlocks a thread collecting it while it starts a loop (every later ``Client`` and cluster
    then waits for ever)."""
    bound = 1.25 * DASK_CONNECT_TIMEOUT_S                  # beyond distributed's own, which names a dead port
    try:
        identity = asyncio.run(_identity(address, bound))
    except OSError as error:                               # TimeoutError too: distributed's, a dead port
        raise PlannerError(f"--dask {address}: cannot reach a Dask scheduler: {error}") from None
    except Exception as error:  # noqa: BLE001 - whatever a non-Dask peer makes distributed raise is named
        raise PlannerError(f"--dask {address}: what answered is not a Dask scheduler "
                           f"({type(error).__name__}: {' '.join(str(error).split())[:200]})") from None
    if identity is None:
        raise PlannerError(f"--dask {address}: no Dask scheduler answered within {bound:g} s "
                           "(something accepts connections there and says nothing)")
    if not isinstance(identity, dict) or identity.get("type") != "Scheduler":
        kind = identity.get("type") if isinstance(identity, dict) else type(identity).__name__
        raise PlannerError(f"--dask {address}: what answered is not a Dask scheduler (it says it is {kind!r})")
    return client_type(address, timeout=DASK_CONNECT_TIMEOUT_S)


async def _identity(address: str, bound: float):
    """What the Dask server at ``address`` says it is (its ``identity``), or None when it says nothing within
    ``bound`` seconds; the errors of a failed connection or handshake are raised."""
    from distributed.core import rpc

    async def ask():
        async with rpc(address, timeout=DASK_CONNECT_TIMEOUT_S) as server:
            return await server.identity()

    task = asyncio.ensure_future(ask())
    done, _ = await asyncio.wait({task}, timeout=bound)
    if not done:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        return None
    return task.result()


def _on_dask(network, tasks: Sequence, dask, progress: Progress | None) -> Batch:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise PlannerError("planning on a Dask cluster needs the 'distributed' package "
                           "(pip install 'zsp-gateway[dask]')") from None
    own = not isinstance(dask, Client)
    client = _connect(Client, dask) if own else dask
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        shared, token = _scattered(client, network)
        futures = [client.submit(_run_chunk_on_dask, shared, token, chunk, pure=False)
                   for chunk in _chunks(tasks, workers)]
        memory: dict[str, float] = {}
        outcomes = (_loads(future.result()) for future in as_completed(futures))
        results = _collect(outcomes, len(tasks), progress, memory)
        memory["main"] = peak_rss_mb()
        return Batch(results, memory)
    finally:
        if own:                                            # its bytes go with it
            _forget_scattered(client)
            client.close()
