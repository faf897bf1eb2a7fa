"""`vbident monitor`: synthetic traffic identified on a local Dask cluster into SQLite; bad
files recorded, not fatal; kill the driver mid-run and resume: every event exactly once."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import vbident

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
[[vehicles]]
model = "three_axle_3d"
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
[[identify.parameters]]
vehicle = 1
name = "body_mass"
lower = 5000.0
upper = 60000.0
initial = 20000.0
[[identify.parameters]]
vehicle = 1
name = "k_susp_rear"
lower = 1e5
upper = 1e7
initial = 1e6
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
        rows = s.rows("SELECT v.model, v.vehicle, e.file, gross_weight_N, true_gross_weight_N, bwim_gross_weight_N "
                      "FROM vehicles v JOIN events e USING (event_id)")
        assert len(rows) == 8
        from vbident.monitor.events import read_event
        models = [read_event(r["file"]).truth["models"][r["vehicle"]] for r in rows]
        assert [r["model"] for r in rows] == models                # the template with the detected axle count
        assert {"two_axle_3d", "three_axle_3d"} <= set(models)
        for r in rows:                                   # gross weight from noisy data, 2-param model
            assert abs(r["gross_weight_N"] / r["true_gross_weight_N"] - 1) < 0.15
            assert r["bwim_gross_weight_N"] is None or abs(r["bwim_gross_weight_N"] / r["true_gross_weight_N"] - 1) < 0.3
    # a second run has nothing to do and changes nothing
    assert monitor(events, scen, db, workers=1) == {"done": 8, "failed": 1, "pending": 0}


def _wait_for_done(proc, db, n: int, timeout: float = 120.0) -> None:
    """Poll the store until ``n`` events are done, the process ends, or the time is up."""
    from vbident.monitor.store import Store
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if db.exists():
            try:
                with Store(db) as s:
                    if s.count("done") >= n:
                        return
            except Exception:
                pass
        time.sleep(0.1)


def test_kill_the_driver_and_resume_processes_each_event_once(site, tmp_path):
    from vbident.monitor.store import Store
    scen, events = site
    db = tmp_path / "r.sqlite"
    cmd = [sys.executable, "-m", "vbident.cli", "monitor", str(events), "--scenario", str(scen), "--db", str(db),
           "--workers", "2"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    _wait_for_done(p, db, 2)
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


def _worker_trim_threshold(client) -> list:
    import os
    return list(client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_")).values())


def test_same_code_on_a_separate_dask_scheduler(site, tmp_path, monkeypatch):
    """A scheduler and a worker as separate processes on this machine (loopback only); the
    worker runs without distributed's MALLOC_TRIM_THRESHOLD_ (cluster.WORKER_ENVIRON)."""
    from distributed import Client

    from vbident.monitor.cluster import SeparateCluster
    from vbident.monitor.run import monitor
    scen, events = site
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with SeparateCluster(1) as cluster:
        counts = monitor(events, scen, tmp_path / "remote.sqlite", scheduler=cluster.address)
        assert counts == {"done": 8, "failed": 1, "pending": 0}
        with Client(cluster.address) as client:
            assert _worker_trim_threshold(client) == [None]


def test_local_cluster_workers_keep_the_adaptive_allocator(monkeypatch):
    """distributed's default gives each worker MALLOC_TRIM_THRESHOLD_=65536 (events 1.5x
    slower: docs/performance.md); vbident's local cluster removes it, distributed's own keeps
    it (so the check can fail), and a value the user sets is inherited."""
    from distributed import Client, LocalCluster

    from vbident.monitor.run import local_cluster
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with local_cluster(1) as cluster, Client(cluster) as client:
        assert _worker_trim_threshold(client) == [None]
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as client:
        assert _worker_trim_threshold(client) == ["65536"]
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "1048576")
    with local_cluster(1) as cluster, Client(cluster) as client:
        assert _worker_trim_threshold(client) == ["1048576"]


def test_kill_a_worker_mid_run_loses_and_duplicates_nothing(site, tmp_path):
    """Two worker processes on a separate scheduler; one is killed (SIGKILL, with its nanny)
    while events are in flight. Its tasks are rescheduled on the survivor: the run completes,
    every event is done exactly once, and a second run has nothing to do."""
    from vbident.monitor.cluster import SeparateCluster
    from vbident.monitor.store import Store
    scen, events = site
    cluster = SeparateCluster(2)
    db = tmp_path / "r.sqlite"
    cmd = [sys.executable, "-m", "vbident.cli", "monitor", str(events), "--scenario", str(scen), "--db", str(db),
           "--scheduler", cluster.address]
    try:
        driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        _wait_for_done(driver, db, 2)
        assert driver.poll() is None, "the run ended before a worker could be killed"
        cluster.kill(cluster.workers[0])
        _, err = driver.communicate(timeout=300)
        assert driver.returncode == 0, err[-3000:]
        with Store(db) as s:
            assert s.count("done") == 8 and s.count("failed") == 1 and not s.pending()
            assert s.rows("SELECT COUNT(*) AS n FROM vehicles")[0]["n"] == 8            # nothing duplicated
            assert all(r["attempts"] == 1 for r in s.rows("SELECT attempts FROM events"))
            assert "worker" not in (s.rows("SELECT error FROM events WHERE status = 'failed'")[0]["error"])
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and "8 done, 1 failed, 0 pending" in r.stdout, r.stdout + r.stderr
    finally:
        cluster.close()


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
    assert "class (COST 323, pi)" in text and "pi0 = 0.95" in text
    assert accuracy_class([1, -2, 3, 4.9]) == "A(5)" and accuracy_class([1, 9, -6]) == "B(10)"
    r = CliRunner().invoke(app, ["report", "--db", str(db), "-o", str(out), "--pi0", "1.5"])
    assert r.exit_code == 2 and "--pi0: must be between 0 and 1 (exclusive), got 1.5" in r.output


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


def test_template_is_chosen_by_axle_count_and_takes_the_detected_geometry():
    from vbident.errors import VbidentError
    from vbident.monitor.run import axle_count, choose_template
    from vbident.vehicles import Vehicle
    two = Vehicle("two_axle_3d", {"body_mass": 20000.0}, speed=10.0)
    three = Vehicle("three_axle_3d", {}, speed=10.0)
    assert [axle_count(two), axle_count(three)] == [2, 3]
    k, p = choose_template([two, three], (5.0, 1.35), "ev")
    assert k == 1 and p["tandem_spacing"] == 1.35
    assert p["a_front"] + p["a_rear"] == pytest.approx(5.0 + 1.35 / 2)
    assert p["a_front"] / p["a_rear"] == pytest.approx(three.params["a_front"] / three.params["a_rear"])
    got = Vehicle("three_axle_3d", p, speed=10.0).wheel_offsets()[0]
    np.testing.assert_allclose(got, [0, 0, -5.0, -5.0, -6.35, -6.35], atol=1e-12)    # the detected axles
    k, p = choose_template([two, three], (4.8,), "ev")
    assert k == 0 and p["body_mass"] == 20000.0
    np.testing.assert_allclose(Vehicle("two_axle_3d", p, speed=10.0).wheel_offsets()[0], [0, 0, -4.8, -4.8])
    assert choose_template([two, three], None, "ev")[0] == 0                   # no detector: the first
    k, p = choose_template([two], (5.0, 1.3), "ev")                           # one template: used for all,
    assert k == 0 and p["a_front"] == two.params["a_front"]                  # geometry left as it is
    with pytest.raises(VbidentError, match=r"ev: 5 axles detected but the scenario's templates have 2, 3 axles"):
        choose_template([two, three], (3.0, 1.3, 5.0, 1.3), "ev")
    with pytest.raises(VbidentError, match="axle_spacings_m must be positive"):
        choose_template([two, three], (-1.0,), "ev")


def test_bwim_seed_gives_the_template_that_gross_weight():
    from vbident.identify import Parameter
    from vbident.monitor.run import _body_mass_for
    from vbident.vehicles import Vehicle
    t = Vehicle("three_axle_3d", {}, speed=10.0)
    p = Parameter(0, "body_mass", 5000.0, 60000.0)
    m = _body_mass_for(t, 250e3, p)
    assert Vehicle("three_axle_3d", {"body_mass": m}, speed=10.0).gross_weight() == pytest.approx(250e3, rel=1e-12)
    assert _body_mass_for(t, 5e6, p) == 60000.0 and _body_mass_for(t, 1.0, p) == 5000.0      # within bounds


def test_event_settings_polish_the_bwim_seed_first_and_stop_at_the_noise():
    from vbident.identify import Settings
    from vbident.monitor.run import NOISE_TARGET, POLISH_TOLERANCE, event_settings
    st = Settings(population=20, generations=15, restarts=4)
    both = event_settings(st, seeded=True, static=True)
    assert both.local_start and both.noise_target == NOISE_TARGET and both.restarts == 4
    assert both.polish_tolerance == POLISH_TOLERANCE > st.polish_tolerance     # no round-off tail
    assert not event_settings(st, seeded=False, static=True).local_start          # no B-WIM seed: search
    assert event_settings(st, seeded=True, static=False).noise_target == 0.0     # an acceleration channel
    assert not event_settings(Settings(polish=False), seeded=True, static=True).local_start
    kept = event_settings(st, seeded=True, static=True, given={"local_start", "noise_target", "polish_tolerance"})
    assert not kept.local_start and kept.noise_target == 0.0                     # the scenario's own choice
    assert kept.polish_tolerance == st.polish_tolerance


def test_the_scenario_can_set_the_local_start_and_the_noise_target(tmp_path):
    from vbident.errors import ScenarioError
    from vbident.scenario import load_scenario
    base = Path(vbident.__file__).parent / "examples" / "paper_identify.toml"
    text = base.read_text().replace("[identify]\n", "[identify]\nlocal_start = true\nnoise_target = 1.2\n"
                                      "polish_tolerance = 1e-6\npolish_stall = 5\n", 1)
    (tmp_path / "s.toml").write_text(text)
    built = load_scenario(tmp_path / "s.toml").identification
    st = built.settings()
    assert st.local_start and st.noise_target == 1.2 and st.polish_tolerance == 1e-6 and st.polish_stall == 5
    assert "polish_tolerance" in built.keys_given                                # the monitor keeps it
    for key, bad in (("noise_target = 1.2", "noise_target = -1"), ("polish_tolerance = 1e-6", "polish_tolerance = 2"),
                     ("polish_stall = 5", "polish_stall = -1")):
        (tmp_path / "bad.toml").write_text(text.replace(key, bad))
        with pytest.raises(ScenarioError, match=bad.split(" ")[0]):
            load_scenario(tmp_path / "bad.toml")


def test_seeded_local_start_costs_fewer_simulations_for_the_same_weights(site, monkeypatch):
    """One event with and without the monitor's local start and noise stop: the same gross
    weight to within its standard deviation, for fewer simulations."""
    import vbident.monitor.run as run
    scen, events = site
    event = str(sorted(events.glob("*.json"))[1])
    fast = run.process_event(event, str(scen))
    monkeypatch.setattr(run, "LOCAL_START", False)
    monkeypatch.setattr(run, "NOISE_TARGET", 0.0)
    slow = run.process_event(event, str(scen))
    assert fast["status"] == slow["status"] == "done"
    assert fast["evaluations"] < slow["evaluations"]
    # each start's objective is reported, the last start's at or above the best (the final)
    assert len(fast["starts"]) >= 1 and min(fast["starts"]) == pytest.approx(fast["objective"], rel=1e-12)
    # the records' noise level; the two-parameter templates do not fit a full truck down to it
    assert 0 < fast["noise_objective"] < fast["objective"]
    a, b = fast["vehicles"][0], slow["vehicles"][0]
    assert abs(a["gross_weight_N"] - b["gross_weight_N"]) <= 2 * max(b["gross_weight_std_N"], 1e-3 * b["gross_weight_N"])
    assert abs(a["gross_weight_N"] / a["true_gross_weight_N"] - 1) < 0.15


def test_traffic_trucks_vary_as_documented_and_repeat_with_the_seed():
    from vbident.monitor.traffic import SPRING_KEYS, draw_truck
    from vbident.vehicles import Vehicle
    base = Vehicle("three_axle_3d", {}, speed=1.0).params
    plain = draw_truck("three_axle_3d", np.random.default_rng(0), 1.2, 0.0)
    assert plain == {k: base[k] * 1.2 for k in ("body_mass", "wheel_mass_front", "wheel_mass_rear")}
    draws = [draw_truck("three_axle_3d", np.random.default_rng(s), 1.0, 0.2) for s in range(200)]
    L0 = base["a_front"] + base["a_rear"]
    L = np.array([d["a_front"] + d["a_rear"] for d in draws])
    assert L.min() >= 0.8 * L0 and L.max() <= 1.2 * L0 and L.std() > 0.05 * L0
    shift = np.array([d["cg_shift"] / (d["a_front"] + d["a_rear"]) for d in draws])
    assert np.abs(shift).max() <= 0.1 and shift.std() > 0.03
    for k in SPRING_KEYS:
        r = np.array([d[k] / base[k] for d in draws])
        assert r.min() >= 0.7 and r.max() <= 1.3 and r.std() > 0.1
    assert all(1.2 <= d["tandem_spacing"] <= 1.44 for d in draws)
    again = draw_truck("three_axle_3d", np.random.default_rng(5), 1.0, 0.2)
    assert again == draws[5]
    for d in draws[:20]:                                  # every draw is a valid truck standing on its wheels
        assert np.all(Vehicle("three_axle_3d", d, speed=1.0).static_wheel_loads() > 0)


def test_a_template_without_an_identified_mass_is_refused_before_any_work(tmp_path):
    from typer.testing import CliRunner

    from vbident.cli import app
    scen = tmp_path / "bridge.toml"
    scen.write_text(SCENARIO.replace('vehicle = 1\nname = "body_mass"', 'vehicle = 1\nname = "pitch_inertia"')
                    .replace("lower = 5000.0\nupper = 60000.0\ninitial = 20000.0\n[[identify.parameters]]\nvehicle = 1\nname = \"k_susp_rear\"",
                             "lower = 2e4\nupper = 2e6\ninitial = 2e5\n[[identify.parameters]]\nvehicle = 1\nname = \"k_susp_rear\""))
    (tmp_path / "events").mkdir()
    r = CliRunner().invoke(app, ["monitor", str(tmp_path / "events"), "--scenario", str(scen),
                                 "--db", str(tmp_path / "r.sqlite")])
    assert r.exit_code == 2, r.output
    assert "template vehicles[1] (three_axle_3d) identifies ['k_susp_rear', 'pitch_inertia'] -- no mass" in r.output
    assert "identify at least one of ['body_mass', 'wheel_mass_front', 'wheel_mass_rear']" in r.output
    assert not (tmp_path / "r.sqlite").exists()


def test_traffic_and_monitor_use_the_scenarios_integrator(site, tmp_path, monkeypatch):
    """[simulation] integrator, substeps and quasi_static_above reach every crossing the
    traffic generator and the monitor build (they once took the library default instead)."""
    from vbident.monitor import run, traffic
    from vbident.scenario import load_scenario
    scen_path, events = site
    scen = tmp_path / "bridge.toml"
    scen.write_text(scen_path.read_text().replace("[simulation]\n", '[simulation]\nintegrator = "newmark"\nsubsteps = 2\n'))
    import vbident.simulate
    seen = []
    real = vbident.simulate.Crossing

    def make(*a, **kw):
        seen.append((kw.get("integrator"), kw.get("substeps")))
        return real(*a, **kw)

    monkeypatch.setattr(vbident.simulate, "Crossing", make)       # the monitor imports it late
    monkeypatch.setattr(traffic, "Crossing", make)
    traffic.generate_traffic(tmp_path / "ev", load_scenario(scen), 1, seed=5, lanes=[2.0], speeds=(15.0, 15.0),
                             road_classes=("A",), two_vehicle_share=0.0, bridge_id="t")
    event = sorted((tmp_path / "ev").glob("*.json"))[0]
    n_traffic = len(seen)
    out = run.process_event(str(event), str(scen))
    assert out["status"] == "done", out
    assert n_traffic >= 1 and len(seen) > n_traffic
    assert set(seen) == {("newmark", 2)}, set(seen)


def test_calibrated_influence_lines_are_the_labelled_baseline(site, tmp_path):
    """With ``[bwim] influence_lines`` the monitor stores a second B-WIM weight from those lines
    beside the model's. Lines sampled from the model itself give the model's weight (to the
    0.25 m sampling), which checks the plumbing; the store's column and the report's label follow."""
    from vbident.monitor.bwim import InfluenceLines, influence_lines
    from vbident.monitor.run import process_event
    from vbident.monitor.store import Store
    from vbident.scenario import load_scenario
    scen, events = site
    built = load_scenario(scen)
    names = built.spec.identify.sensors
    sens = [s for s in built.sensors if s.name in names and s.kind != "acceleration"]
    x = np.linspace(0.0, built.bridge.x_end, int(built.bridge.x_end / 0.25) + 1)
    lines = InfluenceLines(tuple(s.name for s in sens), np.array([2.0]), x,
                           influence_lines(built.bridge, sens, x, 2.0)[None], np.zeros((1, len(sens))))
    lines.to_csv(tmp_path / "lines.csv")
    text = scen.read_text() + '\n[bwim]\ninfluence_lines = "lines.csv"\n'
    (tmp_path / "bridge.toml").write_text(text)
    event = sorted(events.glob("beam25-*.json"))[0]
    out = process_event(str(event), str(tmp_path / "bridge.toml"))
    assert out["status"] == "done", out
    v = out["vehicles"][0]
    assert v["bwim_calibrated_gross_weight_N"] == pytest.approx(v["bwim_gross_weight_N"], rel=0.01)
    with Store(tmp_path / "r.sqlite") as s:
        s.register([("e1", str(event))])
        s.record_success("e1", bridge_id="b", timestamp=None, objective=out["objective"], evaluations=1,
                         elapsed_s=1.0, vehicles=out["vehicles"], parameters=out["parameters"])
        row = s.rows("SELECT bwim_calibrated_gross_weight_N FROM vehicles")[0]
        assert row[0] == pytest.approx(v["bwim_calibrated_gross_weight_N"])
    from vbident.monitor.report import write_report
    html = write_report(tmp_path / "r.sqlite", tmp_path / "r.html").read_text()
    assert "B-WIM (calibrated lines)" in html


def test_longest_first_orders_pending_events_by_file_size(tmp_path):
    """The largest event files (long records, several trucks) are submitted first; equal sizes
    keep the store's order and an unreadable path goes last."""
    from vbident.monitor.run import longest_first
    paths = {}
    for name, n in (("a", 10), ("b", 300), ("c", 10), ("d", 50)):
        paths[name] = tmp_path / f"{name}.json"
        paths[name].write_text("x" * n)
    todo = [(k, str(v)) for k, v in paths.items()] + [("gone", str(tmp_path / "gone.json"))]
    assert [k for k, _ in longest_first(todo)] == ["b", "d", "a", "c", "gone"]
    assert longest_first([]) == []


def test_the_documented_variable_removes_the_trim_threshold_from_dask_workers():
    """docs/monitor.md's recipe for ``dask worker`` processes of one's own
    (cluster.WORKER_ENVIRON_VARIABLE): dask merges it into its defaults, so the nanny's
    environment for its worker loses MALLOC_TRIM_THRESHOLD_ and keeps the rest."""
    import json
    import os

    from vbident.monitor.cluster import WORKER_ENVIRON_VARIABLE
    name, value = WORKER_ENVIRON_VARIABLE
    assert value == "{'MALLOC_TRIM_THRESHOLD_': None}"                      # as docs/monitor.md prints it
    code = ("import json, distributed.nanny as n; "
            "print(json.dumps(n._get_env_variables('distributed.nanny.pre-spawn-environ')))")
    base = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_" and not k.startswith("DASK_")}
    plain = json.loads(subprocess.run([sys.executable, "-c", code], env=base, capture_output=True, text=True,
                                      check=True).stdout)
    given = json.loads(subprocess.run([sys.executable, "-c", code], env={**base, name: value}, capture_output=True,
                                      text=True, check=True).stdout)
    assert plain.get("MALLOC_TRIM_THRESHOLD_") == "65536"                   # distributed's default
    assert "MALLOC_TRIM_THRESHOLD_" not in given
    assert given.get("OPENBLAS_NUM_THREADS") == plain.get("OPENBLAS_NUM_THREADS") == "1"


def test_a_local_monitor_compiles_its_kernels_first(site, tmp_path, monkeypatch):
    """Before a local cluster starts, the kernels of the scenario's templates (and the general
    one, for events with several vehicles) that are not compiled are compiled in processes of
    their own, announced; compiled ones are not touched; another integrator needs its kernel."""
    from vbident import precompile
    from vbident.monitor import run
    from vbident.scenario import load_scenario
    scen_path, _ = site
    built = load_scenario(scen_path)
    models = [t.definition.name for t in built.vehicles]
    assert "two_axle_3d" in models
    compiled, heard = [], []
    monkeypatch.setattr(precompile, "status", lambda kernels: {k: k == "general" for k in kernels})
    monkeypatch.setattr(precompile, "compile_kernels", lambda kernels, jobs: compiled.append((list(kernels), jobs)))
    run._compile_kernels(built, 2, heard.append)
    expected = precompile.for_vehicles([t.definition for t in built.vehicles])
    assert "truck" in expected and "general" in expected
    missing = [k for k in expected if k != "general"]
    assert heard == [missing] and compiled == [(missing, 2)]
    monkeypatch.setattr(precompile, "status", lambda kernels: {k: True for k in kernels})
    run._compile_kernels(built, 2, heard.append)
    assert len(heard) == 1 and len(compiled) == 1             # nothing missing: nothing compiled
    scen = tmp_path / "bridge.toml"
    scen.write_text(scen_path.read_text().replace("[simulation]\n", '[simulation]\nintegrator = "newmark"\n'))
    monkeypatch.setattr(precompile, "status", lambda kernels: {k: False for k in kernels})
    run._compile_kernels(load_scenario(scen), 1, heard.append)
    assert compiled[-1] == (["newmark"], 1)
