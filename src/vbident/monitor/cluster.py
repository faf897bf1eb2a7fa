"""A Dask cluster of separate processes on this machine: one ``dask scheduler`` and
single-threaded ``dask worker`` processes on loopback, each in its own process group (so one
worker can be killed on its own). For trying ``vbident monitor --scheduler`` locally, and used
by the tests and the monitor benchmark.

No orphans: each process runs the ``dask`` command under a watchdog (``python -m
vbident.monitor.cluster PARENT_PID scheduler|worker ...``) that kills its whole process group
(a worker's nanny and the worker it starts) within ``PARENT_POLL_S`` of the process that
started the cluster ending, however it ends (SIGKILL included). The local cluster of
``vbident monitor`` needs none: distributed ends its worker processes with their parent.

    with SeparateCluster(2) as cluster:
        monitor(events, scenario, db, scheduler=cluster.address)
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time

PARENT_POLL_S = 0.5
"""A cluster process checks this often (s) that the process that started the cluster is alive."""

WORKER_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": None}
"""Changes to distributed's ``distributed.nanny.pre-spawn-environ`` (the environment a nanny
gives the worker process it starts) for the workers vbident starts: without distributed's
``MALLOC_TRIM_THRESHOLD_=65536``, which turns off glibc's adaptive mmap threshold and made the
events about 1.5x slower (docs/monitor.md, "The workers' memory allocator"). ``None`` removes
the key; a value set in the environment that starts the workers is still inherited. For
``dask worker`` processes of your own: :data:`WORKER_ENVIRON_VARIABLE`."""

WORKER_ENVIRON_VARIABLE = ("DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON", repr(WORKER_ENVIRON))
"""The environment variable (name, value) that applies :data:`WORKER_ENVIRON` to a
``dask worker`` command (dask merges it into its defaults)."""


def worker_environ_config() -> dict:
    """:data:`WORKER_ENVIRON` as ``dask.config.set`` takes it (for a ``LocalCluster``)."""
    return {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_ENVIRON.items()}


class SeparateCluster:
    """Start a scheduler and ``n_workers`` worker processes; wait until all have joined."""

    def __init__(self, n_workers: int, timeout: float = 90.0):
        from distributed import Client
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            port = sock.getsockname()[1]
        self.address = f"tcp://127.0.0.1:{port}"
        dask = [sys.executable, "-m", "vbident.monitor.cluster", str(os.getpid())]
        quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.scheduler = subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                           "--no-dashboard"], **quiet)
        self.workers = [subprocess.Popen([*dask, "worker", self.address, "--nthreads", "1", "--nworkers", "1",
                                          "--no-dashboard", "--host", "127.0.0.1"], **quiet)
                        for _ in range(n_workers)]
        deadline = time.time() + timeout
        while True:
            try:
                with Client(self.address, timeout=5) as c:
                    c.wait_for_workers(n_workers, timeout=30)
                break
            except Exception:
                if time.time() > deadline:
                    self.close()
                    raise
                time.sleep(0.5)

    def kill(self, proc: subprocess.Popen) -> None:
        """SIGKILL one process (a worker with its nanny: its whole process group)."""
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)

    def close(self) -> None:
        for proc in (*self.workers, self.scheduler):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=30)

    def __enter__(self) -> "SeparateCluster":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _watch_parent(parent_pid: int) -> None:
    """End this process's group (this process and its children) when ``parent_pid`` is gone."""
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        try:
            if os.getpgid(0) == os.getpid():          # our own group (start_new_session): all of it
                os.killpg(os.getpid(), signal.SIGKILL)
        finally:
            os._exit(3)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _main(argv: list[str]) -> None:
    """``python -m vbident.monitor.cluster PARENT_PID <dask arguments>``: the ``dask`` command
    under the parent watchdog."""
    _watch_parent(int(argv[0]))
    import dask
    dask.config.set(worker_environ_config())
    from dask.__main__ import main
    sys.argv = ["dask", *argv[1:]]
    sys.exit(main())


if __name__ == "__main__":
    _main(sys.argv[1:])
