"""`hevsim sweep --ray` against the local executor, on a Ray cluster started on the loopback address (2 CPUs): the
same results bit for bit, also when a worker is killed mid-sweep (Ray reruns its point)."""

import csv
import json
import os
import pathlib
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

from conftest import FMU_DIR, ROOT

TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
HEVSIM = pathlib.Path(os.environ.get("HEVSIM_BIN", TARGET / "release" / "hevsim"))
RAY = pathlib.Path(sys.executable).with_name("ray")

# Files of a point that must be the same whichever executor ran it (the summaries name paths on the machine).
POINT_FILES = ["train/learning_curve.csv", "train/training.json", "evaluate_short/timeseries.csv"]


def sweep_text(iterations):
    return f"""
[base]
warm_start = "ecms"
learning_config = "learning"
cycle = "short.csv"
iterations = {iterations}
evaluate = ["short.csv"]

[axes]
"controller.epsilon" = [0.1, 0.3]
seed = [1, 2]
"""


def write_cycle(path):
    """A 60 s cycle: the shortest piece that exercises every part of a point."""
    rows = ["time_s,speed_mps"]
    for t in range(61):
        v = t if t < 15 else 15 if t < 40 else 15 - (t - 40) if t < 55 else 0
        rows.append(f"{t},{float(v)}")
    path.write_text("\n".join(rows) + "\n")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A Ray head on 127.0.0.1 with 2 CPUs and token authentication, stopped (its process group) at the end."""
    if not HEVSIM.is_file():
        pytest.fail(f"{HEVSIM} is missing: build it with `cargo build --release -p hevsim`")
    d = tmp_path_factory.mktemp("ray")
    token = d / "token"
    token.write_text(secrets.token_hex(32))
    env = dict(os.environ, RAY_AUTH_TOKEN_PATH=str(token))
    port = free_port()
    log = open(d / "ray.log", "w")
    head = subprocess.Popen(
        [str(RAY), "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(port),
         "--num-cpus", "2", "--include-dashboard=false", "--disable-usage-stats", "--temp-dir", str(d / "t")],
        env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )
    address = f"127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while True:
        ok = subprocess.run([str(RAY), "status", "--address", address], env=env, capture_output=True).returncode == 0
        if ok:
            break
        if head.poll() is not None or time.monotonic() > deadline:
            log.close()
            pytest.fail("the Ray head did not start:\n" + (d / "ray.log").read_text())
        time.sleep(1)
    yield address, env
    os.killpg(head.pid, signal.SIGTERM)
    try:
        head.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(head.pid, signal.SIGKILL)
        head.wait()
    log.close()


def hevsim(args, env, **kw):
    env = dict(env, HEVSIM_FMU_DIR=str(FMU_DIR), HEVSIM_PYTHON=sys.executable)
    return subprocess.Popen([str(HEVSIM), *args], env=env, **kw)


def run_ok(args, env):
    p = hevsim(args, env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = p.communicate(timeout=900)
    assert p.returncode == 0, f"hevsim {' '.join(args)} failed:\n{err}\n{out}"
    return out


def results_without_times(out):
    with open(out / "results.csv") as f:
        rows = list(csv.reader(f))
    keep = [i for i, h in enumerate(rows[0]) if h not in ("wall_s", "cpu_s")]
    return [[r[i] for i in keep] for r in rows]


def point_json_without_times(p):
    d = json.loads((p / "point.json").read_text())
    d.pop("wall_seconds")
    d.pop("cpu_seconds")
    return d


def assert_same_points(a, b):
    assert results_without_times(a) == results_without_times(b)
    names = sorted(p.name for p in a.iterdir() if p.is_dir() and p.name.startswith("p"))
    assert names == sorted(p.name for p in b.iterdir() if p.is_dir() and p.name.startswith("p"))
    assert len(names) == 4
    for n in names:
        assert point_json_without_times(a / n) == point_json_without_times(b / n), n
        for f in POINT_FILES:
            assert (a / n / f).read_bytes() == (b / n / f).read_bytes(), f"{n}/{f}"


def make_sweep(d, iterations):
    write_cycle(d / "short.csv")
    f = d / "sweep.toml"
    f.write_text(sweep_text(iterations))
    return f


def test_ray_and_local_give_the_same_points(cluster, tmp_path):
    address, env = cluster
    f = make_sweep(tmp_path, 20)
    run_ok(["sweep", str(f), "--out", str(tmp_path / "local"), "--quiet"], env)
    out = run_ok(["sweep", str(f), "--out", str(tmp_path / "ray"), "--quiet", "--ray", address], env)
    assert "swept 4 points (4 run now, 0 finished before)" in out, out
    assert_same_points(tmp_path / "local", tmp_path / "ray")
    # Nothing half-made is left beside the points.
    leftovers = list((tmp_path / "ray" / ".partial").iterdir()) if (tmp_path / "ray" / ".partial").exists() else []
    assert leftovers == []
    # A rerun on the cluster finds every point finished.
    out = run_ok(["sweep", str(f), "--out", str(tmp_path / "ray"), "--quiet", "--ray", address], env)
    assert "(0 run now, 4 finished before)" in out, out


def point_processes():
    """(pid, parent pid) of every `hevsim sweep --point` process."""
    found = []
    for d in pathlib.Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            stat = (d / "stat").read_text()
        except OSError:
            continue
        if len(cmd) > 3 and cmd[0].endswith(b"hevsim") and cmd[1] == b"sweep" and b"--point" in cmd:
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            found.append((int(d.name), ppid))
    return found


def gone(pid):
    """Whether the process has ended (a zombie has)."""
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state == "Z"


def test_a_killed_worker_is_retried_and_the_sweep_completes(cluster, tmp_path):
    address, env = cluster
    f = make_sweep(tmp_path, 300)
    sweep = hevsim(["sweep", str(f), "--out", str(tmp_path / "ray"), "--quiet", "--ray", address], env,
                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    killed = None
    while killed is None:
        assert sweep.poll() is None, "the sweep ended before a worker could be killed"
        assert time.monotonic() < deadline, "no point started on the cluster"
        running = point_processes()
        if running:
            pid, worker = running[0]
            os.kill(worker, signal.SIGKILL)
            killed = (pid, worker)
        time.sleep(0.05)
    out, err = sweep.communicate(timeout=900)
    assert sweep.returncode == 0, f"the sweep failed after the kill:\n{err}\n{out}"
    # The killed worker's hevsim died with it: no orphan went on running its point.
    assert gone(killed[0])
    run_ok(["sweep", str(f), "--out", str(tmp_path / "local"), "--quiet"], env)
    assert_same_points(tmp_path / "local", tmp_path / "ray")
