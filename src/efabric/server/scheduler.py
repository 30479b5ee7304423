"""The local backend: queued jobs started in worker processes (spawned, one job each), at most N
at a time; cancelled jobs stopped, a worker that dies retried once, then failed."""

from __future__ import annotations

import multiprocessing
import shutil
import threading
import time
from dataclasses import dataclass

from efabric.server.settings import ServerConfig
from efabric.server.store import FAILED, INTERRUPTED, QUEUED, RUNNING, Store, now
from efabric.server.worker import run_job

POLL_S = 0.1
ATTEMPTS = 2  # a job whose worker dies is started once more, then failed
STOP_GRACE_S = 5.0  # after SIGTERM, a worker that has not stopped is killed


@dataclass
class _Worker:
    process: multiprocessing.Process
    stopping: float | None = None  # when it was asked to stop


def exit_reason(code: int) -> str:
    """A dead worker's exit code in words."""
    return f"killed by signal {-code}" if code < 0 else f"exit status {code}"


class Scheduler:
    """Runs the job table's queue in worker processes from a thread of the server."""

    def __init__(self, store: Store, config: ServerConfig):
        self.store, self.config = store, config
        self.workers: dict[int, _Worker] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="efabric-scheduler", daemon=True)
        self._context = multiprocessing.get_context("spawn")

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        """Stop the loop and the workers; their jobs are left interrupted (rerun at the next start)."""
        self._stop.set()
        self._thread.join()
        with self._lock:
            for number, worker in self.workers.items():
                worker.process.terminate()
                worker.process.join(STOP_GRACE_S)
                if worker.process.is_alive():
                    worker.process.kill()
                    worker.process.join()
                self.store.set(number, (RUNNING,), status=INTERRUPTED, attempts=0)
            self.workers.clear()

    def pid(self, number: int) -> int | None:
        """The process id of the worker running job `number`, if one is."""
        with self._lock:
            worker = self.workers.get(number)
            return None if worker is None else worker.process.pid

    def stop_job(self, number: int, wait: bool = False) -> None:
        """Ask the worker of job `number` (cancelled or deleted) to stop; with `wait`, until it has."""
        with self._lock:
            worker = self.workers.get(number)
            if worker is not None and worker.stopping is None:
                worker.process.terminate()
                worker.stopping = time.monotonic()
        if wait and worker is not None:
            worker.process.join(STOP_GRACE_S)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()

    def _loop(self) -> None:
        while not self._stop.wait(POLL_S):
            with self._lock:
                self._reap()
                self._stop_cancelled()
                self._launch()

    def _reap(self) -> None:
        for number, worker in list(self.workers.items()):
            code = worker.process.exitcode
            if code is None:
                continue
            del self.workers[number]
            row = self.store.job_by_number(number)
            if row is None or row.status != RUNNING:
                continue  # done, failed, cancelled or deleted: the worker or the API said so
            if row.attempts < ATTEMPTS:
                self.store.set(number, (RUNNING,), status=QUEUED)
            else:
                self.store.set(number, (RUNNING,), status=FAILED, finished=now(),
                               error=f"the worker process died ({exit_reason(code)}) in each of "
                                     f"{row.attempts} attempts")

    def _stop_cancelled(self) -> None:
        for number, worker in self.workers.items():
            if worker.stopping is not None:
                if time.monotonic() - worker.stopping > STOP_GRACE_S:
                    worker.process.kill()
                continue
            row = self.store.job_by_number(number)
            if row is None or row.status != RUNNING:
                worker.process.terminate()
                worker.stopping = time.monotonic()

    def _launch(self) -> None:
        while len(self.workers) < self.config.workers:
            row = self.store.next_queued(self.config.rerun)
            if row is None:
                return
            folder = self.config.jobs_folder / row.id
            shutil.rmtree(folder / "out", ignore_errors=True)  # a rerun starts from nothing
            if not self.store.set(row.number, (QUEUED, INTERRUPTED), status=RUNNING, started=now(),
                                  finished=None, progress=0.0, frames=0, error=None,
                                  attempts=row.attempts + 1):
                continue
            process = self._context.Process(target=run_job, name=f"efabric-job-{row.id}", daemon=True,
                                            args=(self.config.database_url, row.number, str(folder),
                                                  self.config.job))
            process.start()
            self.workers[row.number] = _Worker(process)
