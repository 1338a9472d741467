"""Where sweep tasks run: a ``concurrent.futures.Executor`` by name (:func:`make_pool`).

``"serial"`` (:class:`SerialExecutor`: each task at submission, in this process), a local
process pool (the default, one worker per core; workers leave Ctrl-C to the parent) or a Dask
cluster (``"tcp://HOST:PORT"``, through ``distributed.Client(...).get_executor()``).

Not to be confused with :func:`qbrl.quantum.make_executor`, which builds the *quantum* executor of
a backend name: ``qbrl.experiments.make_executor`` is a deprecated alias of :func:`make_pool`.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import warnings

__all__ = ["DASK_TIMEOUT", "SerialExecutor", "make_pool", "make_executor"]

DASK_TIMEOUT = 10.0  # seconds to wait for a Dask scheduler before giving up with one line


class SerialExecutor(cf.Executor):
    """Runs each task at submission, in this process (for tests and debugging)."""

    def submit(self, fn, /, *args, **kwargs):  # noqa: D102
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future
            fut.set_exception(exc)
        return fut


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops them (no traceback from every worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def make_pool(scheduler: str | None = None, *, workers: int | None = None,
              timeout: float = DASK_TIMEOUT) -> cf.Executor:
    """``"serial"``, ``"process"``/``None`` (a process pool, ``workers`` = cores by default) or a
    Dask scheduler address ``"tcp://HOST:PORT"`` (needs the ``distributed`` extra). A scheduler that
    does not answer within ``timeout`` seconds (default :data:`DASK_TIMEOUT`) raises ``ValueError``.

    The caller owns the executor and must shut it down (``with make_pool(...) as ex:``).
    """
    if scheduler in (None, "process", "processes"):
        n = workers or os.cpu_count() or 1
        return cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_ignore_sigint)
    if scheduler == "serial":
        return SerialExecutor()
    if isinstance(scheduler, str) and "://" in scheduler:
        return _dask_pool(scheduler, timeout)
    raise ValueError(f"scheduler must be 'serial', 'process' or a Dask address tcp://HOST:PORT, got {scheduler!r}")


def _dask_pool(address: str, timeout: float) -> _DaskExecutor:
    """The executor of the Dask scheduler at ``address``; one-line ``ValueError`` s when it cannot be had."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ValueError("--scheduler needs dask.distributed: pip install 'qbrl[distributed]'") from exc
    try:
        client = Client(address, timeout=f"{float(timeout)}s")
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"cannot reach the Dask scheduler {address} within {float(timeout):g} s "
                         f"({type(exc).__name__}); is it running? (--scheduler-timeout waits longer)") from None
    except ValueError as exc:
        raise ValueError(f"bad Dask scheduler address {address!r}: {exc}") from None
    return _DaskExecutor(client)


class _DaskExecutor(cf.Executor):
    """``Client.get_executor()`` that also closes its client on shutdown."""

    def __init__(self, client) -> None:
        self.client, self._ex = client, client.get_executor()

    def submit(self, fn, /, *args, **kwargs):  # noqa: D102
        return self._ex.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._ex.shutdown(wait=wait)
        self.client.close()


def make_executor(scheduler: str | None = None, *, workers: int | None = None,
                  timeout: float = DASK_TIMEOUT) -> cf.Executor:
    """Deprecated alias of :func:`make_pool` (kept for one release): the name collides with
    :func:`qbrl.quantum.make_executor`, which builds a quantum backend's executor."""
    warnings.warn("qbrl.experiments.make_executor is deprecated: use qbrl.experiments.make_pool (the same "
                  "process-pool factory; qbrl.quantum.make_executor builds quantum backends)",
                  DeprecationWarning, stacklevel=2)
    return make_pool(scheduler, workers=workers, timeout=timeout)
