"""Runs sweep points as Ray tasks and moves each finished point into the sweep's folder as it arrives.

The hevsim binary, the FMUs, the sweep file and its cycle files travel in Ray's runtime environment
(``working_dir``: a folder this driver fills with them), this package with them (``py_modules``). Each task runs ``hevsim sweep FILE --point NAME --out
TMP`` in that folder on its worker, the very code the local executor runs, and returns the point's folder as a tar
archive. The driver unpacks it beside the sweep's points (``DIR/.partial``) and renames it into ``DIR/NAME``: DIR
only ever holds whole points, and a point is written once, when its result arrives. A task whose worker process
died is rerun by Ray (``max_retries``); a point whose hevsim run fails is an error that stops the sweep (rerunning a
deterministic failure would only fail again).

The driver prints JSON lines on stdout, which the master reads: ``{"connected_s": SECONDS}`` once connected (the
time to reach the cluster and send the runtime environment), then ``{"done": NAME, "wall_s": SECONDS}`` for every
point moved into DIR (its progress bar). Errors go to stderr, and the exit status is 1.
"""

from __future__ import annotations

import ctypes
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time

PARTIAL = ".partial"
MARKER = "point.json"


class PointFailed(Exception):
    """hevsim refused or failed a point: not a worker failure, so not retried."""


def _die_with_parent() -> None:
    """In the child: die when the worker that started it dies, so that a killed worker leaves no orphan running."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def run_point(name: str, sweep_file: str, args: list[str]) -> bytes:
    """On a worker: runs one point in a temporary folder, returns the point's folder as an uncompressed tar."""
    here = os.getcwd()
    exe = os.path.join(here, "hevsim")
    if not os.access(exe, os.X_OK):
        os.chmod(exe, 0o755)
    tmp = tempfile.mkdtemp(prefix="hevsim-point-")
    try:
        cmd = [exe, "sweep", sweep_file, "--point", name, "--out", tmp, *args]
        env = dict(os.environ, HEVSIM_FMU_DIR=here)
        p = subprocess.run(
            cmd, cwd=here, env=env, capture_output=True, text=True, preexec_fn=_die_with_parent
        )
        if p.returncode != 0:
            raise PointFailed(f"point {name}: hevsim failed ({p.returncode}): {p.stderr.strip()}")
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as t:
            t.add(os.path.join(tmp, name), arcname=name)
        return buf.getvalue()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _stage(files: list[tuple[str, str]]) -> str:
    """A folder holding every file to send, at its destination name."""
    stage = tempfile.mkdtemp(prefix="hevsim-ray-")
    for dest, src in files:
        target = os.path.join(stage, dest)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copy2(src, target)
    return stage


def _commit(out: str, name: str, archive: bytes) -> bool:
    """Unpacks a point beside DIR's points and renames it into DIR/NAME; False when it was there already."""
    final = os.path.join(out, name)
    if os.path.isfile(os.path.join(final, MARKER)):
        return False
    partial = os.path.join(out, PARTIAL)
    os.makedirs(partial, exist_ok=True)
    work = tempfile.mkdtemp(prefix=f"{name}.ray-", dir=partial)
    try:
        with tarfile.open(fileobj=io.BytesIO(archive), mode="r") as t:
            t.extractall(work, filter="data")
        got = os.path.join(work, name)
        if not os.path.isfile(os.path.join(got, MARKER)):
            raise PointFailed(f"point {name}: the worker's archive holds no {MARKER}")
        os.rename(got, final)
        fd = os.open(out, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return True


def run_job(job: dict) -> int:
    import ray

    address = job["address"]
    out = job["out"]
    stage = _stage([(d, s) for d, s in job["files"]])
    try:
        t0 = time.monotonic()
        try:
            ray.init(
                address=address,
                # The files of the job, and this package, whose run_point the workers call.
                runtime_env={"working_dir": stage, "py_modules": [os.path.dirname(os.path.abspath(__file__))]},
                logging_level="ERROR",
                log_to_driver=False,
            )
        except Exception as e:  # ray raises ConnectionError, RuntimeError or its own types
            print(f"hevsim_ray: cannot reach the Ray cluster at {address}: {e}", file=sys.stderr)
            return 1
        # Connecting and sending the runtime environment is paid once per sweep, not per point.
        print(json.dumps({"connected_s": time.monotonic() - t0}), flush=True)
        task = ray.remote(num_cpus=1, max_retries=job["max_retries"], retry_exceptions=False)(run_point)
        refs = {}
        for name in job["points"]:
            ref = task.remote(name, job["sweep_file"], job["args"])
            refs[ref] = name
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                name = refs[ref]
                try:
                    archive = ray.get(ref)
                except Exception as e:
                    for r in pending:
                        ray.cancel(r, force=True)
                    cause = e.cause if hasattr(e, "cause") and e.cause is not None else e
                    print(f"hevsim_ray: {cause}", file=sys.stderr)
                    return 1
                if _commit(out, name, archive):
                    wall = json.load(open(os.path.join(out, name, MARKER)))["wall_seconds"]
                    print(json.dumps({"done": name, "wall_s": wall}), flush=True)
        return 0
    finally:
        try:
            ray.shutdown()
        finally:
            shutil.rmtree(stage, ignore_errors=True)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m hevsim_ray JOB.json (written by `hevsim sweep --ray`)", file=sys.stderr)
        return 2
    with open(argv[0]) as f:
        job = json.load(f)
    return run_job(job)
