"""Throughput of `scanrig batch`: one archive of eight recordings processed, in one run, by
`batch process --jobs 1`, by `--jobs 2`, and by the Ray driver (tools/ray) on a two-node
local cluster (a head and a second node on loopback, one CPU each). Prints recordings per
minute for each and Ray's overhead per task, as JSON.

usage: python tools/bench_batch.py [--scanrig BIN] [--recording RAW --calibration CAL]
  --scanrig      a release build (default: builds one, without rerun, like the others)
  --recording    the recording the archive is made of (default: `scanrig demo`'s raw.mcap,
                 recorded in a scratch folder first), with its --calibration
Needs the test Python (tools/test installs it: ray) — run it with that interpreter.

The archive: the recording itself, three hard links to it under other names, and four
variants `scanrig filter` cuts from it (from 10 %, 20 %, 30 % and 40 % of its length on).
Ray's overhead per task is given two ways: on the worker (the task's time there less
scanrig's own `elapsed_s`: starting the binary, reading its report, renaming the result)
and end to end (the driver's wall time against `--jobs 2`'s, both running two recordings
at once, spread over the tasks).
"""

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RECORDINGS = 8


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def scanrig_binary(given):
    if given:
        return Path(given).resolve()
    subprocess.run(["cargo", "build", "--release", "--no-default-features", "--bin", "scanrig"],
                   cwd=ROOT, check=True, stdout=sys.stderr)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return (target / "release" / "scanrig").resolve()


def make_archive(scanrig, recording, archive):
    """Eight recordings of one: itself, three links, four filtered windows."""
    archive.mkdir(parents=True)
    info = json.loads(subprocess.run([scanrig, "info", recording, "--json"], check=True,
                                     capture_output=True, text=True).stdout)
    files = info if isinstance(info, list) else [info]
    duration_s = max(f.get("duration_s", 0.0) for f in files)
    os.link(recording, archive / "demo.mcap")
    for n in range(1, 4):
        os.link(recording, archive / f"copy{n}.mcap")
    for n in range(1, 5):
        subprocess.run([scanrig, "filter", recording, "-o", archive / f"from{n}0pc.mcap",
                        "--start", f"{duration_s * n / 10:.3f}"],
                       check=True, stdout=subprocess.DEVNULL)


def batch(scanrig, archive, calibration, out, jobs):
    started = time.monotonic()
    run = subprocess.run([scanrig, "batch", "process", archive, "-c", calibration, "-o", out,
                          "--jobs", str(jobs), "--json"], capture_output=True, text=True)
    wall_s = time.monotonic() - started
    if run.returncode != 0:
        raise SystemExit(f"batch --jobs {jobs} failed:\n{run.stderr}")
    summary = json.loads(run.stdout)
    assert summary["done"] == RECORDINGS, summary
    return summary, wall_s


class Cluster:
    """A head and a second node, one CPU each, each `ray start --block` in its own process
    group, ended by that group."""

    def __init__(self, ray, scratch):
        self.token = scratch / "token"
        self.token.write_text(os.urandom(32).hex() + "\n")
        self.env = dict(os.environ, RAY_AUTH_TOKEN_PATH=str(self.token),
                        RAY_USAGE_STATS_ENABLED="0")
        port = free_port()
        self.address = f"127.0.0.1:{port}"
        common = ["--num-cpus", "1", "--object-store-memory", "80000000",
                  "--node-ip-address", "127.0.0.1", "--disable-usage-stats"]
        self.nodes = []
        head = ["--head", "--port", str(port), "--temp-dir", str(scratch / "ray"),
                "--include-dashboard=false", "--dashboard-agent-listen-port", str(free_port())]
        self.start(ray, head + common, scratch / "head.log")
        node = ["--address", self.address, "--dashboard-agent-listen-port", str(free_port())]
        self.start(ray, node + common, scratch / "node.log")

    def start(self, ray, args, log):
        with open(log, "w") as out:
            child = subprocess.Popen([ray, "start", "--block", *args], env=self.env,
                                     stdout=out, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.nodes.append(child)
        deadline = time.monotonic() + 120
        while "Ray runtime started" not in log.read_text():
            if time.monotonic() > deadline or child.poll() is not None:
                raise SystemExit(f"ray start failed:\n{log.read_text()}")
            time.sleep(0.2)

    def stop(self):
        for child in reversed(self.nodes):
            try:
                os.killpg(child.pid, signal.SIGTERM)
                child.wait(timeout=15)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
            try:
                os.killpg(child.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            child.wait()


def on_ray(scanrig, archive, calibration, out, scratch):
    ray = Path(sys.executable).with_name("ray")
    plan_file = scratch / "plan.json"
    plan = subprocess.run([scanrig, "batch", "plan", archive, "-c", calibration, "-o", out,
                           "--json"], check=True, capture_output=True, text=True).stdout
    plan_file.write_text(plan)
    timings_file = scratch / "timings.json"
    cluster = Cluster(ray, scratch)
    try:
        started = time.monotonic()
        run = subprocess.run([sys.executable, "-m", "scanrig_ray", plan_file, "--address",
                              cluster.address, "--scanrig", scanrig, "--memory-per-task-mb",
                              "512", "--timings", timings_file, "--json"],
                             cwd=ROOT / "tools" / "ray", env=cluster.env,
                             capture_output=True, text=True)
        wall_s = time.monotonic() - started
    finally:
        cluster.stop()
    if run.returncode != 0:
        raise SystemExit(f"the Ray driver failed:\n{run.stderr}")
    summary = json.loads(run.stdout)
    assert summary["done"] == RECORDINGS, summary
    return summary, wall_s, json.loads(timings_file.read_text())


def per_minute(seconds):
    return round(RECORDINGS * 60.0 / seconds, 1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scanrig")
    parser.add_argument("--recording")
    parser.add_argument("--calibration")
    args = parser.parse_args()
    scanrig = scanrig_binary(args.scanrig)
    with tempfile.TemporaryDirectory(prefix="scanrig-bench-batch-") as tmp:
        scratch = Path(tmp)
        if args.recording:
            recording = Path(args.recording).resolve()
            calibration = Path(args.calibration).resolve()
        else:
            subprocess.run([scanrig, "demo"], cwd=scratch, check=True,
                           stdout=subprocess.DEVNULL)
            recording = scratch / "recordings/demo/raw.mcap"
            calibration = scratch / "recordings/demo/calibration.toml"
        archive = scratch / "archive"
        make_archive(scanrig, recording, archive)
        runs = {}
        for jobs in (1, 2):
            out = scratch / f"jobs{jobs}"
            summary, wall_s = batch(scanrig, archive, calibration, out, jobs)
            runs[f"jobs{jobs}"] = {"wall_s": round(wall_s, 2),
                                   "recordings_per_min": per_minute(wall_s),
                                   "task_s": [r["elapsed_s"] for r in summary["recordings"]]}
            shutil.rmtree(out)
        out = scratch / "ray-out"
        summary, wall_s, timings = on_ray(scanrig, archive, calibration, out, scratch)
        shutil.rmtree(out)
        worker_s = [t["worker_s"] for t in timings]
        scanrig_s = [t["scanrig_s"] for t in timings]
        on_worker = [w - s for w, s in zip(worker_s, scanrig_s)]
        mean = lambda xs: sum(xs) / len(xs)
        # Both run two recordings at once: the extra wall time is spread over the
        # tasks' rounds.
        end_to_end = (summary["elapsed_s"] - runs["jobs2"]["wall_s"]) / (RECORDINGS / 2)
        runs["ray"] = {
            "wall_s": round(wall_s, 2),
            "driver_elapsed_s": round(summary["elapsed_s"], 2),
            "recordings_per_min": per_minute(summary["elapsed_s"]),
            "recordings_per_min_with_connecting": per_minute(wall_s),
            "mean_task_s": round(mean(worker_s), 3),
            "overhead_on_worker_s": round(mean(on_worker), 3),
            "overhead_on_worker_pc": round(100 * mean(on_worker) / mean(worker_s), 1),
            "overhead_end_to_end_s": round(end_to_end, 3),
            "overhead_end_to_end_pc": round(100 * end_to_end / mean(worker_s), 1),
        }
        result = {
            "recording": str(recording),
            "recording_bytes": recording.stat().st_size,
            "archive_bytes": sum(f.stat().st_size for f in archive.iterdir()),
            "cores": os.cpu_count(),
            "runs": runs,
        }
        print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
