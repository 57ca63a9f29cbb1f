"""Where cells run: in this process, in a pool of worker processes, or as
Ray tasks (on a local instance or an existing cluster). Every backend
yields each finished cell's row as soon as it arrives, in whatever order
the cells finish; the caller saves it at once."""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import socket
import threading
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from ..errors import BenchError
from .cells import Cell, play

BACKENDS = ("local", "ray")
#: Seconds to wait for a Ray head's port to answer before calling it
#: unreachable (ray.init itself retries for minutes).
CONNECT_TIMEOUT = 5.0

Result = tuple[Cell, dict[str, Any]]


def _inputs(cell: Cell, payloads: dict[str, Any]) -> tuple[Any, Any]:
    grid, ckpt = cell.payload_keys()
    return (payloads[grid] if grid else None, payloads[ckpt] if ckpt else None)


def failed(cell: Cell, err: Exception) -> BenchError:
    """A cell's own error, naming the cell (its row is not saved; every row
    saved before it is)."""
    where = f"{cell.source.label}, N = {cell.n_robots}, {cell.sensor} k = {cell.k}"
    return BenchError(
        f"cell {cell.key} ({where}, {cell.policy.label}, seed {cell.seed}) failed: "
        f"{type(err).__name__}: {err}"
    )


#: A pool worker's payloads, set once as it starts (see run_local).
_PAYLOADS: dict[str, Any] = {}


def _keep_payloads(payloads: dict[str, Any]) -> None:
    _PAYLOADS.update(payloads)


def _play_here(cell: Cell) -> dict[str, Any]:
    return play(cell, *_inputs(cell, _PAYLOADS))


def run_local(cells: list[Cell], payloads: dict[str, Any], workers: int) -> Iterator[Result]:
    """One worker: the cells one after another in this process. More: a
    pool of that many processes (spawned, so that nothing this process
    holds, threads or torch, is copied into them)."""
    if workers == 1:
        for cell in cells:
            try:
                row = play(cell, *_inputs(cell, payloads))
            except Exception as err:
                raise failed(cell, err) from err
            yield cell, row
        return
    before = set(multiprocessing.active_children())
    # Payloads go to each worker once, when it starts: a task holding a
    # checkpoint is larger than a pipe's buffer, and a worker stopped
    # mid-read would leave the pool's feeder blocked (before Python 3.11.7
    # its shutdown then waits forever).
    pool = ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_keep_payloads,
        initargs=(payloads,),
    )
    finished = False
    try:
        pending = {pool.submit(_play_here, cell): cell for cell in cells}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                cell = pending.pop(future)
                try:
                    row = future.result()
                except Exception as err:
                    raise failed(cell, err) from err
                yield cell, row
        finished = True
    finally:
        # Ctrl-C, SIGTERM or a failed cell: what has not started never
        # will, and what is playing is stopped (its row would not be
        # saved). The pool's workers are the children started since it was
        # (a caller starting processes from another thread meanwhile would
        # see those stopped too).
        pool.shutdown(wait=False, cancel_futures=True)
        if not finished:
            for worker in set(multiprocessing.active_children()) - before:
                worker.terminate()


def ray_address(address: str | None) -> str | None:
    """The cluster to join: --address, else RAY_ADDRESS, else None (a new
    local instance)."""
    return address or os.environ.get("RAY_ADDRESS") or None


def check_reachable(address: str) -> None:
    """Fails at once, with one clear line, when a head's host:port does not
    answer; "auto" and "local" are Ray's to resolve."""
    if address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise BenchError(f"Ray address {address!r}: expected HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT).close()
    except OSError as err:
        raise BenchError(
            f"cannot reach the Ray cluster at {address}: {err.strerror or err}"
        ) from None


def start_ray(address: str | None, workers: int) -> str:
    """Joins the cluster at ``address`` or starts a local instance of
    ``workers`` CPUs; returns what it connected to."""
    try:
        import ray
    except ImportError:
        raise BenchError("the ray backend needs ray: pip install 'robocover[bench]'") from None
    if address is not None:
        check_reachable(address)
    kwargs: dict[str, Any] = dict(
        include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR
    )
    # ray.init sets a SIGTERM handler of its own (sys.exit); the command's
    # (a clean stop, exit 143) is put back.
    sigterm = signal.getsignal(signal.SIGTERM)
    try:
        if address is None:
            # "local" starts a new instance even where `ray start` left one.
            ray.init(address="local", num_cpus=workers, **kwargs)
        else:
            ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise BenchError(f"cannot start Ray at {address or 'a local instance'}: {err}") from None
    finally:
        if threading.current_thread() is threading.main_thread() and sigterm is not None:
            signal.signal(signal.SIGTERM, sigterm)
    return address or f"a local instance of {workers} CPUs"


def run_ray(cells: list[Cell], payloads: dict[str, Any]) -> Iterator[Result]:
    """One Ray task per cell on the cluster ``start_ray`` joined, each
    asking for one CPU; rows stream back as tasks finish (ray.wait). Maps
    and checkpoints go into the object store once, not once per task."""
    import ray

    remote = ray.remote(num_cpus=1, max_retries=0)(play)
    refs = {key: ray.put(value) for key, value in payloads.items()}
    pending: dict[Any, Cell] = {}
    try:
        for cell in cells:
            grid, ckpt = cell.payload_keys()
            ref = remote.remote(cell, refs[grid] if grid else None, refs[ckpt] if ckpt else None)
            pending[ref] = cell
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                cell = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayTaskError as err:
                    # The cell's own exception, as the local backend names it.
                    cause = err.cause if isinstance(err.cause, Exception) else err
                    raise failed(cell, cause) from None
                yield cell, row
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


def stop_ray() -> None:
    """Leaves the cluster (a local instance stops with its workers)."""
    import ray

    ray.shutdown()
