"""The monitoring results store: idempotent, atomic per event, injection-safe."""

import signal
import sqlite3
import subprocess
import sys
import time

from vbident.monitor.store import Store

VEH = [{"vehicle": 0, "model": "two_axle_3d", "speed_mps": 12.0, "gross_weight_N": 2.7e5, "gross_weight_std_N": 1e3}]
PAR = [{"vehicle": 0, "name": "body_mass", "value": 24808.0, "std": 10.0}]


def test_register_is_idempotent_and_results_replace(tmp_path):
    with Store(tmp_path / "r.sqlite") as s:
        assert s.register([("e1", "e1.json"), ("e2", "e2.json")]) == 2
        assert s.register([("e1", "e1.json"), ("e3", "e3.json")]) == 1
        assert [e for e, _ in s.pending()] == ["e1", "e2", "e3"]
        for _ in range(2):                       # recording twice does not duplicate
            s.record_success("e1", bridge_id="b", timestamp="t", objective=1e-3, evaluations=10, elapsed_s=1.0,
                             vehicles=VEH, parameters=PAR)
        s.record_failure("e2", "bad file: truncated")
        assert [e for e, _ in s.pending()] == ["e3"]
        assert s.count("done") == 1 and s.count("failed") == 1
        assert len(s.rows("SELECT * FROM vehicles")) == 1 and len(s.rows("SELECT * FROM parameters")) == 1
        assert s.rows("SELECT error FROM events WHERE event_id = ?", ("e2",))[0]["error"] == "bad file: truncated"


def test_hostile_ids_are_data_not_sql(tmp_path):
    evil = "x'); DROP TABLE events;--"
    with Store(tmp_path / "r.sqlite") as s:
        s.register([(evil, "f.json")])
        s.record_success(evil, bridge_id=evil, timestamp=None, objective=0.0, evaluations=1, elapsed_s=0.1,
                         vehicles=VEH, parameters=PAR)
        assert s.rows("SELECT event_id FROM events")[0]["event_id"] == evil
        assert s.count("done") == 1


WRITER = """
import sys, time
from vbident.monitor.store import Store
s = Store(sys.argv[1])
s.register([(f"e{i:04d}", "f") for i in range(400)])
print("ready", flush=True)
for e, _ in s.pending():
    s.record_success(e, bridge_id="b", timestamp=None, objective=0.0, evaluations=1, elapsed_s=0.0,
                     vehicles=[{"vehicle": k} for k in range(3)],
                     parameters=[{"vehicle": 0, "name": f"p{j}", "value": 1.0, "std": 0.1} for j in range(20)])
"""


def test_killed_writer_leaves_every_event_complete_or_pending(tmp_path):
    db = tmp_path / "r.sqlite"
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(db)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    with Store(db) as s:                                 # kill it part-way through
        deadline = time.time() + 20
        while s.count("done") < 50 and time.time() < deadline:
            time.sleep(0.005)
    p.send_signal(signal.SIGKILL)
    p.wait()
    with Store(db) as s:
        done = s.count("done")
        assert 50 <= done < 400, done
        # every done event has all its rows, no pending event has any
        per = {r["event_id"]: r["n"] for r in s.rows("SELECT event_id, COUNT(*) AS n FROM parameters GROUP BY event_id")}
        status = {r["event_id"]: r["status"] for r in s.rows("SELECT event_id, status FROM events")}
        assert all(per.get(e, 0) == (20 if st == "done" else 0) for e, st in status.items())
        # the re-run finishes exactly the rest
        for e, _ in s.pending():
            s.record_success(e, bridge_id="b", timestamp=None, objective=0.0, evaluations=1, elapsed_s=0.0,
                             vehicles=VEH, parameters=PAR)
        assert s.count("done") == 400 and not s.pending()


def test_a_store_from_before_the_calibrated_bwim_column_gains_it(tmp_path):
    db = tmp_path / "old.sqlite"
    con = sqlite3.connect(db)
    con.executescript("""CREATE TABLE events (event_id TEXT PRIMARY KEY, bridge_id TEXT, file TEXT NOT NULL,
        timestamp TEXT, status TEXT NOT NULL, error TEXT, objective REAL, evaluations INTEGER, elapsed_s REAL,
        attempts INTEGER NOT NULL DEFAULT 0, started_at TEXT, finished_at TEXT);
        CREATE TABLE vehicles (event_id TEXT NOT NULL, vehicle INTEGER NOT NULL, model TEXT, speed_mps REAL,
        lane_y REAL, gross_weight_N REAL, gross_weight_std_N REAL, bwim_gross_weight_N REAL,
        true_gross_weight_N REAL, road_class TEXT, noise REAL, PRIMARY KEY (event_id, vehicle));""")
    con.close()
    with Store(db) as s:
        cols = [r[1] for r in s.db.execute("PRAGMA table_info(vehicles)")]
        assert "bwim_calibrated_gross_weight_N" in cols
