"""What the sweep commands (``qbrl reproduce``, ``qbrl advantage``) share: the resume check,
running a sweep on an executor with Ctrl-C stopping its workers at once, and the machine their
JSON records."""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

__all__ = ["check_resume", "execute_sweep", "stop_executor", "machine_info"]


def check_resume(csv_path: Path, *, resume: bool, force: bool) -> None:
    """Refuse ``--no-resume`` on a file with finished runs unless ``--force`` is given."""
    from ..experiments.sweeps import count_finished_runs

    if not resume and not force and csv_path.exists() and count_finished_runs(csv_path):
        raise ValueError(f"{csv_path} holds {count_finished_runs(csv_path)} finished run(s); --no-resume would "
                         "discard them: pass --force as well, or use another --out")


def execute_sweep(sweep: Any, csv_path: Path, *, name: str, scheduler: str | None, workers: int | None,
                  resume: bool, progress: bool, timeout: float | None = None):
    """Run ``sweep`` into ``csv_path`` on the executor of ``scheduler``; returns the ``SweepResult``."""
    from ..experiments.sweeps import DASK_TIMEOUT, SweepProgress, make_pool, run_sweep

    ex = make_pool(scheduler, workers=workers, timeout=DASK_TIMEOUT if timeout is None else timeout)
    try:
        res = run_sweep(sweep, csv_path, executor=ex, resume=resume, progress=SweepProgress(name, enabled=progress))
    except KeyboardInterrupt:
        stop_executor(ex)
        raise
    else:
        ex.shutdown(wait=True, cancel_futures=True)
    return res


def stop_executor(ex) -> None:
    """On Ctrl-C: cancel what has not started and stop the pool's workers now (their runs are redone)."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    for p in procs:
        p.terminate()
    try:
        ex.shutdown(wait=False, cancel_futures=True)
    except Exception:  # noqa: BLE001 - best effort on the way out
        pass


def machine_info() -> dict:
    """The ``machine`` of a sweep's JSON: Python version, machine, processor and cores."""
    return {"python": platform.python_version(), "machine": platform.machine(),
            "processor": platform.processor(), "cpus": os.cpu_count()}
