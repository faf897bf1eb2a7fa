"""`vbident monitor`: synthetic traffic identified on a local Dask cluster into SQLite; bad
files recorded, not fatal; kill the driver mid-run and resume: every event exactly once."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

SCENARIO = """
[bridge]
kind = "beam"
length = 25.0
youngs_modulus = 3.5e10
second_moment = 1.3901
mass_per_length = 18358.0
bottom_fibre = 0.6
damping_ratio = 0.02
modes = 6
[[vehicles]]
model = "two_axle_3d"
speed = 15.0
[[sensors]]
name = "mid_d"
kind = "displacement"
x = 12.5
[[sensors]]
name = "mid_e"
kind = "strain"
x = 12.5
[[sensors]]
name = "q_e"
kind = "strain"
x = 6.25
[simulation]
dt = 0.002
[identify]
sensors = ["mid_d", "mid_e", "q_e"]
population = 12
generations = 8
stages = 1
polish_iterations = 15
[[identify.parameters]]
vehicle = 0
name = "body_mass"
lower = 5000.0
upper = 60000.0
initial = 20000.0
[[identify.parameters]]
vehicle = 0
name = "k_susp_rear"
lower = 2e5
upper = 2e7
initial = 2e6
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from vbident.monitor.traffic import generate_traffic
    from vbident.scenario import load_scenario
    root = tmp_path_factory.mktemp("site")
    scen = root / "bridge.toml"
    scen.write_text(SCENARIO)
    events = root / "events"
    generate_traffic(events, load_scenario(scen), 8, seed=3, lanes=[2.0], speeds=(12.0, 25.0),
                     road_classes=("A", "B"), two_vehicle_share=0.0, bridge_id="beam25")
    (events / "broken.json").write_text('{"format": "vbident-event/1", "event_id": ')   # truncated
    return scen, events


def test_monitor_identifies_every_event_and_records_failures(site, tmp_path):
    from vbident.monitor.run import monitor
    from vbident.monitor.store import Store
    scen, events = site
    db = tmp_path / "r.sqlite"
    counts = monitor(events, scen, db, workers=2)
    assert counts == {"done": 8, "failed": 1, "pending": 0}
    with Store(db) as s:
        err = s.rows("SELECT error FROM events WHERE status = 'failed'")[0]["error"]
        assert "broken.json" in err and "truncated" in err
        rows = s.rows("SELECT gross_weight_N, true_gross_weight_N, bwim_gross_weight_N FROM vehicles")
        assert len(rows) == 8
        for r in rows:                                   # gross weight from noisy data, 2-param model
            assert abs(r["gross_weight_N"] / r["true_gross_weight_N"] - 1) < 0.15
            assert r["bwim_gross_weight_N"] is None or abs(r["bwim_gross_weight_N"] / r["true_gross_weight_N"] - 1) < 0.3
    # a second run has nothing to do and changes nothing
    assert monitor(events, scen, db, workers=1) == {"done": 8, "failed": 1, "pending": 0}


def test_kill_the_driver_and_resume_processes_each_event_once(site, tmp_path):
    from vbident.monitor.store import Store
    scen, events = site
    db = tmp_path / "r.sqlite"
    cmd = [sys.executable, "-m", "vbident.cli", "monitor", str(events), "--scenario", str(scen), "--db", str(db),
           "--workers", "2"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    done = 0
    while time.time() < deadline and p.poll() is None:
        if db.exists():
            try:
                with Store(db) as s:
                    done = s.count("done")
            except Exception:
                done = 0
            if done >= 2:
                break
        time.sleep(0.2)
    import os
    os.killpg(p.pid, signal.SIGKILL)                      # the driver and its local workers
    p.wait()
    with Store(db) as s:
        partial = s.count("done") + s.count("failed")
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with Store(db) as s:
        assert s.count("done") == 8 and s.count("failed") == 1 and not s.pending()
        assert s.rows("SELECT COUNT(*) AS n FROM vehicles")[0]["n"] == 8            # nothing duplicated
        attempts = [row["attempts"] for row in s.rows("SELECT attempts FROM events")]
    assert all(a == 1 for a in attempts), attempts                                # each processed once
    assert 2 <= partial < 9, partial                     # it was killed part-way through


def test_same_code_on_a_separate_dask_scheduler(site, tmp_path):
    """A scheduler and a worker as separate processes on this machine (loopback only)."""
    import os
    import socket
    from vbident.monitor.run import monitor
    scen, events = site
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    bindir = Path(sys.executable).parent
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    sched = subprocess.Popen([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                             start_new_session=True)
    worker = subprocess.Popen([str(bindir / "dask"), "worker", address, "--nthreads", "1", "--nworkers", "1",
                               "--no-dashboard", "--host", "127.0.0.1"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    try:
        from distributed import Client
        deadline = time.time() + 60
        while True:
            try:
                with Client(address, timeout=5) as c:
                    c.wait_for_workers(1, timeout=30)
                break
            except Exception:
                if time.time() > deadline:
                    raise
                time.sleep(0.5)
        db = tmp_path / "remote.sqlite"
        counts = monitor(events, scen, db, scheduler=address)
        assert counts == {"done": 8, "failed": 1, "pending": 0}
    finally:
        for proc in (worker, sched):
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=30)


def test_html_report_has_figures_tables_and_escapes(site, tmp_path):
    from html.parser import HTMLParser

    from typer.testing import CliRunner

    from vbident.cli import app
    from vbident.monitor.report import accuracy_class
    from vbident.monitor.run import monitor
    from vbident.monitor.store import Store
    scen, events = site
    db = tmp_path / "r.sqlite"
    monitor(events, scen, db, workers=2)
    with Store(db) as s:                                   # a hostile id must come out escaped
        s.register([("<script>alert(1)</script>", "x.json")])
        s.record_failure("<script>alert(1)</script>", "<b>bad</b>")
    out = tmp_path / "report.html"
    r = CliRunner().invoke(app, ["report", "--db", str(db), "-o", str(out), "--overweight-kn", "250"])
    assert r.exit_code == 0, r.output
    text = out.read_text()
    assert "<script>" not in text and "&lt;script&gt;" in text

    class P(HTMLParser):
        imgs, tables = 0, 0

        def handle_starttag(self, tag, attrs):
            if tag == "img" and dict(attrs)["src"].startswith("data:image/png;base64,"):
                P.imgs += 1
            if tag == "table":
                P.tables += 1
    P().feed(text)
    assert P.imgs == 2 and P.tables >= 3
    assert "Accuracy (COST 323" in text and "Overweight vehicles" in text
    assert accuracy_class([1, -2, 3, 4.9]) == "A(5)" and accuracy_class([1, 9, -6]) == "B(10)"
    assert accuracy_class([30]) .startswith("E")


def _chromium():
    """Headless Chromium from Debian's packages; the test set-up installs it when missing."""
    import os
    import shutil
    exe = shutil.which("chromium")
    if exe is None and os.geteuid() == 0 and shutil.which("apt-get"):
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        subprocess.run(["apt-get", "update", "-qq"], env=env, capture_output=True, timeout=600)
        subprocess.run(["apt-get", "install", "-y", "-qq", "chromium"], env=env, capture_output=True, timeout=900)
        exe = shutil.which("chromium")
    if exe is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium could not be installed")
        pytest.skip("chromium is not available")
    return exe


def test_html_report_opens_in_a_real_browser(site, tmp_path):
    import matplotlib.image as mpimg
    from vbident.monitor.report import write_report
    from vbident.monitor.run import monitor
    exe = _chromium()
    scen, events = site
    db = tmp_path / "r.sqlite"
    monitor(events, scen, db, workers=2)
    page = write_report(db, tmp_path / "report.html")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([exe, *flags, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert dom.stdout.count("<table") >= 2 and dom.stdout.count("<img") == 2
    shot = tmp_path / "shot.png"
    r = subprocess.run([exe, *flags, f"--screenshot={shot}", "--window-size=1200,2400", page.as_uri()],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and shot.exists(), r.stderr[-2000:]
    img = mpimg.imread(shot)[..., :3]
    inked = (img.mean(axis=2) < 0.9).mean()
    assert inked > 0.02, inked                   # figures and tables were drawn, not a blank page
