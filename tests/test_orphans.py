"""No orphans (docs/reliability.md, "No orphans"; issue 18 item 4): the FE build process ends
with the command that started it, however that ends (SIGKILL, SIGTERM, Ctrl-C); the processes
of a :class:`~vbident.monitor.cluster.SeparateCluster` end with the process that started them;
and an interrupted command leaves no partial output file behind.

Each test starts the installed ``vbident`` in a subprocess on a slab whose build takes about
20 s (96 x 64, uncached), waits until its OpenSees process is running, signals the command,
and checks that the build process is gone within a few seconds.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

import vbident

VBIDENT = str(Path(sys.executable).parent / "vbident")
SLAB = Path(vbident.__file__).parent / "examples" / "paper_slab.toml"
GONE_WITHIN_S = 5.0


def _fe_children(pid: int) -> list[psutil.Process]:
    try:
        kids = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    out = []
    for k in kids:
        try:
            if "vbident.bridge.fe" in " ".join(k.cmdline()):
                out.append(k)
        except psutil.Error:
            pass
    return out


def _expect_gone(family: list, what: str) -> None:
    """Every process of ``family`` ends within GONE_WITHIN_S (of one another) after ``what``."""
    deadline = time.time() + GONE_WITHIN_S
    for p in family:
        assert _gone(p, max(0.1, deadline - time.time())), f"{p} outlived {what}"


def _gone(proc: psutil.Process, timeout: float) -> bool:
    try:
        proc.wait(timeout=timeout)
        return True
    except psutil.TimeoutExpired:
        return False
    except psutil.NoSuchProcess:
        return True


def _start_building(tmp_path: Path):
    """``vbident simulate`` on a slab that builds for ~20 s; returns (process, its FE child, output)."""
    scen = tmp_path / "slab.toml"
    scen.write_text(SLAB.read_text().replace("modes = 50", "modes = 50\nmesh = [96, 64]", 1))
    out = tmp_path / "out.csv"
    env = {**os.environ, "VBIDENT_CACHE_DIR": str(tmp_path / "cache"), "NUMBA_NUM_THREADS": "1"}
    # Ctrl-C as from a terminal: a test run started in the background of a shell inherits SIGINT
    # ignored, and a Python started so keeps ignoring it (as a shell's background job should)
    proc = subprocess.Popen([VBIDENT, "simulate", str(scen), "-o", str(out), "--plot", str(tmp_path / "out.png")],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 30
    while time.time() < deadline:
        kids = _fe_children(proc.pid)
        if kids:
            time.sleep(0.3)                               # it is building
            return proc, kids[0], out
        if proc.poll() is not None:
            pytest.fail(f"vbident ended before the build started: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("no FE build process appeared")


def _assert_nothing_written(tmp_path: Path) -> None:
    left = sorted(p.name for p in tmp_path.iterdir() if p.is_file() and p.name != "slab.toml")
    assert left == [], left                              # neither the outputs nor a .partial file


def test_sigkill_of_the_command_ends_its_fe_build(tmp_path):
    proc, child, _ = _start_building(tmp_path)
    t0 = time.time()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert _gone(child, GONE_WITHIN_S), "the OpenSees build outlived its SIGKILLed parent"
    assert time.time() - t0 < GONE_WITHIN_S
    _assert_nothing_written(tmp_path)


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "")])
def test_sigterm_or_ctrl_c_ends_the_build_and_leaves_no_output(tmp_path, sig, code, word):
    proc, child, out = _start_building(tmp_path)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == code, (proc.returncode, err)
    assert "Traceback" not in err and word in err
    assert _gone(child, GONE_WITHIN_S)
    _assert_nothing_written(tmp_path)


def test_an_interrupted_write_leaves_neither_a_partial_file_nor_a_changed_one(tmp_path):
    from vbident.cli import _atomic
    target = tmp_path / "r.csv"
    with pytest.raises(KeyboardInterrupt):
        with _atomic(target) as tmp:
            tmp.write_text("time,a\n0.0,")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    target.write_text("old\n")
    with pytest.raises(SystemExit):
        with _atomic(target) as tmp:
            tmp.write_text("new, half")
            raise SystemExit(143)
    assert target.read_text() == "old\n" and list(tmp_path.iterdir()) == [target]
    with _atomic(target) as tmp:
        tmp.write_text("new\n")
    assert target.read_text() == "new\n" and list(tmp_path.iterdir()) == [target]


def test_a_separate_clusters_processes_end_with_their_parent(tmp_path):
    script = tmp_path / "cluster.py"
    script.write_text(textwrap.dedent("""
        import sys, time
        from vbident.monitor.cluster import SeparateCluster
        c = SeparateCluster(1)
        print(c.scheduler.pid, *[w.pid for w in c.workers], flush=True)
        time.sleep(120)
    """))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert len(pids) == 2
        family = []
        for pid in pids:                                  # the dask processes and their children
            p = psutil.Process(pid)
            family += [p, *p.children(recursive=True)]
    finally:
        proc.kill()
        proc.wait(timeout=10)
    _expect_gone(family, "the process that started the cluster")


def test_the_monitors_local_cluster_workers_end_with_the_driver(tmp_path):
    script = tmp_path / "local.py"
    script.write_text(textwrap.dedent("""
        import os, time, psutil
        from distributed import LocalCluster
        if __name__ == "__main__":
            c = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)
            print(*[k.pid for k in psutil.Process(os.getpid()).children(recursive=True)], flush=True)
            time.sleep(120)
    """))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)
    try:
        family = [psutil.Process(int(p)) for p in proc.stdout.readline().split()]
        assert family
    finally:
        proc.kill()
        proc.wait(timeout=10)
    _expect_gone(family, "the monitor's driver")
