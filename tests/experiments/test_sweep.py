import csv
import ipaddress
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from marl_highway.cli import main
from marl_highway.experiments import sweep as sweep_mod
from marl_highway.experiments.sweep import Sweep, execute, parse_grid

GRID = ["comms.channel.loss=0,0.5", "comms.latency_s=0,1"]
# With jitter the cells run through parallel_env (the compiled run takes no jitter): slow
# enough for a sweep to be killed halfway.
SLOW_GRID = [*GRID, "comms.jitter_s=0.1"]


def small(grid=GRID, **kw):
    return Sweep("paper-n5-lossy", parse_grid(grid), seeds=kw.pop("seeds", 2), episodes=kw.pop("episodes", 6),
                 algorithms=kw.pop("algorithms", ("sarsa", "qlearning")))


def rows(db):
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT e.*, c.cell_key FROM episodes e JOIN cells c USING (cell_id) "
                           "ORDER BY c.cell_key, e.episode").fetchall()
    finally:
        con.close()


def cell_table(db):
    con = sqlite3.connect(db)
    try:
        return dict(con.execute("SELECT cell_key, status FROM cells")), con.execute(
            "SELECT cell_key, error FROM cells WHERE status = 'failed'").fetchall()
    finally:
        con.close()


def test_grid_parsing_and_bad_input():
    assert parse_grid(["comms.channel.loss=0,0.3", "traffic.n_per_lane=5,10"]) == {
        "comms.channel.loss": [0, 0.3], "traffic.n_per_lane": [5, 10]}
    with pytest.raises(ValueError, match="unknown key comms.lossiness"):
        Sweep("paper-n5", {"comms.lossiness": [0.1]})
    with pytest.raises(ValueError, match=r"comms\.channel\.loss = 1\.5: allowed range"):
        Sweep("paper-n5-lossy", {"comms.channel.loss": [0.0, 1.5]})
    with pytest.raises(ValueError, match=r"traffic\.n_per_lane = 'many': expected int"):
        Sweep("paper-n5", parse_grid(["traffic.n_per_lane=many"]))
    with pytest.raises(ValueError, match="empty grid"):
        Sweep("paper-n5", {})
    with pytest.raises(ValueError, match="--algorithms 'ppo'"):
        Sweep("paper-n5-lossy", {"comms.channel.loss": [0.1]}, algorithms=("ppo",))
    with pytest.raises(ValueError, match="expected section.field=v1,v2"):
        parse_grid(["loss=0.1"])
    with pytest.raises(ValueError, match=r"--set comms.channel.loss: 0.1 given more than once"):
        Sweep("paper-n5-lossy", {"comms.channel.loss": [0.1, 0.1]})
    with pytest.raises(ValueError, match="--set comms.channel.loss: given twice"):
        parse_grid(["comms.channel.loss=0.1", "comms.channel.loss=0.2"])
    for algorithms in ((), ("sarsa", "sarsa")):
        with pytest.raises(ValueError, match="give one or more algorithms, each once"):
            Sweep("paper-n5-lossy", {"comms.channel.loss": [0.1]}, algorithms=algorithms)
    with pytest.raises(ValueError, match="tabular learners need the discrete 'paper' observation"):
        Sweep("paper-n5", {"observation.kind": ["kinematic"]})
    # A loss the scenario's channel would ignore is refused, not swept for nothing.
    with pytest.raises(ValueError, match=r"comms\.channel\.loss = 0: model 'ideal' has no parameter 'loss'"):
        Sweep("paper-n5", parse_grid(["comms.channel.loss=0,0.5"]))


def test_sweep_writes_one_row_per_episode_and_resumes(tmp_path):
    db = tmp_path / "s.sqlite"
    counts = execute(small(), db, workers=2, progress=False)
    assert counts == {"done": 16, "failed": 0, "skipped": 0}
    first = rows(db)
    assert len(first) == 16 * 6
    again = execute(small(), db, workers=2, progress=False)
    assert again == {"done": 0, "failed": 0, "skipped": 16} and rows(db) == first
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    cols = {r[1] for r in con.execute("PRAGMA table_info(episodes)")}
    assert {"comms_channel_loss", "comms_latency_s", "collision", "travel_time_s"} <= cols
    cfg, version = con.execute("SELECT config, package_version FROM cells LIMIT 1").fetchone()
    assert '"comms"' in cfg and version
    con.close()


def test_a_different_sweep_is_refused_unless_appending(tmp_path):
    db = tmp_path / "s.sqlite"
    execute(small(seeds=1, episodes=2), db, workers=1, progress=False)
    other = Sweep("paper-n5-lossy", {"comms.channel.loss": [0.9]}, seeds=1, episodes=2)
    with pytest.raises(ValueError, match="holds a different sweep"):
        execute(other, db, workers=1, progress=False)
    assert execute(other, db, workers=1, progress=False, append=True)["done"] == 1


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_same_rows(tmp_path):
    reference = tmp_path / "ref.sqlite"
    execute(small(SLOW_GRID, episodes=40), reference, workers=2, progress=False)
    db = tmp_path / "killed.sqlite"
    cmd = [sys.executable, "-m", "marl_highway.cli", "sweep", "--quiet", "--scenario", "paper-n5-lossy", "--seeds", "2",
           "--episodes", "40", "--algorithms", "sarsa,qlearning", "--db", str(db), "--workers", "2"]
    for g in SLOW_GRID:
        cmd += ["--set", g]
    proc = subprocess.Popen(cmd)
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.2)
        if db.exists():
            try:
                done = sum(s == "done" for s in cell_table(db)[0].values())
            except sqlite3.OperationalError:
                continue
            if done >= 3:
                break
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    status, _ = cell_table(db)
    assert 3 <= sum(s == "done" for s in status.values()) < 16  # really interrupted
    assert subprocess.run(cmd).returncode == 0
    assert rows(db) == rows(reference)


def test_a_failing_cell_is_recorded_and_retried(tmp_path, monkeypatch):
    db = tmp_path / "s.sqlite"
    real = sweep_mod.run

    def flaky(spec):
        if spec.seed == 1 and spec.algorithm == "qlearning":
            raise RuntimeError("injected failure")
        return real(spec)
    monkeypatch.setattr(sweep_mod, "run", flaky)
    counts = execute(small(episodes=3), db, workers=1, progress=False)
    assert counts["failed"] == 4 and counts["done"] == 12
    status, failed = cell_table(db)
    assert all("RuntimeError: injected failure" in err and "Traceback" in err for _, err in failed)
    monkeypatch.setattr(sweep_mod, "run", real)
    assert execute(small(episodes=3), db, workers=1, progress=False) == {"done": 4, "failed": 0, "skipped": 12}


def test_export_csv(tmp_path, capsys):
    db, out = tmp_path / "s.sqlite", tmp_path / "out.csv"
    execute(small(seeds=1, episodes=2), db, workers=1, progress=False)
    assert main(["export", "--db", str(db), "--csv", str(out)]) == 0
    table = list(csv.DictReader(out.open()))
    assert len(table) == 8 * 2 and {"comms_channel_loss", "comms_latency_s", "algorithm", "seed"} <= set(table[0])
    assert main(["export", "--db", str(tmp_path / "none.sqlite"), "--csv", str(out)]) == 2


def _digest(path):
    return {p.name: p.read_bytes() for p in sorted(path.parent.glob(path.name + "*"))}


def test_export_never_writes_a_database(tmp_path, capsys):
    db = tmp_path / "s.sqlite"
    execute(small(seeds=1, episodes=2), db, workers=1, progress=False)
    before = _digest(db)
    for target in (db, Path(f"{db}-wal"), Path(f"{db}-shm")):  # the database or its journal as the CSV
        assert main(["export", "--db", str(db), "--csv", str(target)]) == 2
        assert "that is the database" in capsys.readouterr().err
    assert _digest(db) == before and main(["export", "--db", str(db), "--csv", str(tmp_path / "a.csv")]) == 0
    # Not a sweep database: an empty file, another program's SQLite file. Export reads nothing
    # and changes nothing; a sweep refuses to add its tables.
    empty, foreign = tmp_path / "empty.sqlite", tmp_path / "other.sqlite"
    empty.touch()
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE notes (text TEXT)")
    con.commit()
    con.close()
    for path in (empty, foreign):
        snapshot = _digest(path)
        assert main(["export", "--db", str(path), "--csv", str(tmp_path / "x.csv")]) == 2
        assert "not a marl-highway sweep database" in capsys.readouterr().err
        assert _digest(path) == snapshot
    with pytest.raises(ValueError, match=r"other tables \(notes\), not a marl-highway sweep database"):
        execute(small(seeds=1, episodes=1), foreign, workers=1, progress=False)
    assert _digest(foreign) == snapshot and not (tmp_path / "x.csv").exists()


@pytest.mark.slow
def test_ray_backend_gives_exactly_the_local_rows(tmp_path):
    ray = pytest.importorskip("ray", reason="Ray is in the test extra; CI installs it")
    local, remote = tmp_path / "local.sqlite", tmp_path / "ray.sqlite"
    execute(small(episodes=8), local, workers=2, progress=False)
    try:
        execute(small(episodes=8), remote, backend="ray", workers=2, progress=False)
        listening = listening_addresses(descendants(os.getpid()))
    finally:
        ray.shutdown()
    assert rows(remote) == rows(local)
    # Ray has no authentication: its servers (GCS, raylet, workers, agents) listen on loopback alone.
    assert len(listening) >= 3 and all(ip.is_loopback for ip in listening), listening


def descendants(pid):
    found, todo = set(), [pid]
    while todo:
        parent = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{parent}/task")
        except OSError:  # gone meanwhile
            continue
        for tid in tasks:
            try:
                children = {int(c) for c in Path(f"/proc/{parent}/task/{tid}/children").read_text().split()}
            except OSError:
                continue
            todo.extend(children - found)
            found |= children
    return found


def listening_addresses(pids):
    """The local addresses of the TCP sockets that ``pids`` listen on, read from /proc."""
    inodes = set()
    for pid in pids:
        try:
            links = [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")]
        except OSError:
            continue
        inodes |= {link[8:-1] for link in links if link.startswith("socket:[")}
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                raw = bytes.fromhex(fields[1].split(":")[0])
                ip = ipaddress.ip_address(b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4)))
                found.append(ip.ipv4_mapped or ip if ip.version == 6 else ip)
    return found


def test_unreachable_ray_address_fails_before_work(tmp_path):
    pytest.importorskip("ray", reason="Ray is in the test extra; CI installs it")
    db = tmp_path / "never.sqlite"
    with pytest.raises(ValueError, match="cannot connect to a Ray cluster"):
        execute(small(), db, backend="ray", ray_address="127.0.0.1:1", progress=False)
    assert not db.exists()


def test_a_worker_that_dies_fails_its_cell_and_the_sweep_goes_on(tmp_path, monkeypatch):
    db = tmp_path / "s.sqlite"
    real = sweep_mod.run

    def dies(spec):
        if spec.seed == 1 and spec.algorithm == "qlearning" and spec.overrides["comms.channel.loss"] == 0.5:
            os._exit(3)  # the worker process itself dies
        return real(spec)
    monkeypatch.setattr(sweep_mod, "run", dies)  # forked workers inherit the patch
    counts = execute(small(episodes=3), db, workers=2, progress=False)
    status, failed = cell_table(db)
    assert counts["failed"] >= 1 and counts["done"] + counts["failed"] == 16
    assert all("worker process died" in err for _, err in failed)
    monkeypatch.setattr(sweep_mod, "run", real)
    again = execute(small(episodes=3), db, workers=2, progress=False)
    assert again["failed"] == 0 and again["done"] == counts["failed"]
    assert set(cell_table(db)[0].values()) == {"done"}


def test_a_database_of_an_older_version_gains_the_new_columns(tmp_path):
    """A sweep database written before the phase column existed resumes: the column is added."""
    import sqlite3

    from marl_highway.experiments.store import Store
    from marl_highway.experiments.train import EPISODE_COLUMNS

    db = tmp_path / "old.sqlite"
    old = [c for c in EPISODE_COLUMNS if c != "phase"]
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE episodes (cell_id INTEGER NOT NULL, " + ", ".join(f'"{c}"' for c in old) + ")")
    con.commit()
    con.close()
    store = Store(db)
    store.claim({"x": 1}, ["comms.channel.loss"], append=False)
    cols = {r[1] for r in store.db.execute("PRAGMA table_info(episodes)")}
    store.close()
    assert "phase" in cols and "comms_channel_loss" in cols


@pytest.mark.slow
def test_a_killed_driver_takes_its_local_ray_cluster_with_it(tmp_path):
    """kill -9 of a sweep on Ray: its workers, servers and agents are all gone within seconds
    (without the reaper Ray's agents live on about a minute, its workers until their task ends)."""
    pytest.importorskip("ray", reason="Ray is in the test extra; CI installs it")
    cmd = [sys.executable, "-m", "marl_highway.cli", "sweep", "--quiet", "--scenario", "paper-n5-lossy", "--set",
           "comms.channel.loss=0.3", "--seeds", "2", "--episodes", "100000", "--db", str(tmp_path / "s.sqlite"),
           "--backend", "ray", "--workers", "2"]
    proc = subprocess.Popen(cmd)
    deadline, cluster, working = time.time() + 120, set(), []
    while time.time() < deadline and len(working) < 2:
        time.sleep(0.5)
        cluster = descendants(proc.pid)
        working = [p for p in cluster if _cmdline(p).startswith("ray::_die_with_raylet")]
    assert len(working) == 2, "the cells never started on Ray"
    time.sleep(1.0)
    cluster = descendants(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(p) for p in cluster):
        time.sleep(0.2)
    assert not [(p, _cmdline(p)) for p in cluster if _alive(p)]


def _cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie is dead
    except OSError:
        return False
