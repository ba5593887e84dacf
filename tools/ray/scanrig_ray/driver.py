"""The driver: plan in, Ray tasks out, `batch.json` written. See the package docs."""

import argparse
import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import ray

#: Linux prctl option: the signal a process gets when its parent dies.
PR_SET_PDEATHSIG = 1


def _die_with_parent():
    """In the scanrig child: be killed when the Ray worker that started it dies."""
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def run_task(task, scanrig):
    """One task on this machine, by the plan's protocol; a result row of batch.json. A task
    without `partial` (an s3:// OUT_ROOT) is its command alone: scanrig publishes the
    result itself, processed.mcap last."""
    started = time.monotonic()
    partial, output = task["partial"], task["output"]
    if partial and os.path.exists(partial):
        shutil.rmtree(partial)
    command = [scanrig] + task["command"][1:]
    run = subprocess.run(
        command, capture_output=True, text=True, preexec_fn=_die_with_parent
    )
    row = {
        "recording": task["recording"],
        "status": "failed",
        "inputs": task["inputs"],
        "output": None,
        "reason": None,
        "sweeps": None,
        "points": None,
        "coloured_fraction": None,
        "elapsed_s": None,
    }
    if run.returncode != 0:
        if partial:
            shutil.rmtree(partial, ignore_errors=True)
        lines = [l for l in run.stderr.splitlines() if l.startswith("error: ")]
        reason = lines[-1][len("error: "):] if lines else run.stderr.strip()
        row["reason"] = reason or f"scanrig process exited with {run.returncode}"
        return row, time.monotonic() - started
    report = json.loads(run.stdout)
    if partial:
        if os.path.exists(output):
            row["reason"] = f"{output}: appeared while this task ran; kept, this run's result left in {partial}"
            return row, time.monotonic() - started
        os.rename(partial, output)
    points = report["points"]
    row.update(
        status="done",
        output=output,
        sweeps=report["sweeps"],
        points=points,
        coloured_fraction=report["colour"]["coloured"] / max(points, 1),
        elapsed_s=report["elapsed_s"],
    )
    return row, time.monotonic() - started


def _settled(rows, status):
    return [
        {
            "recording": s["recording"],
            "status": status,
            "inputs": s["inputs"],
            "output": s["output"],
            "reason": s["reason"],
            "sweeps": None,
            "points": None,
            "coloured_fraction": None,
            "elapsed_s": None,
        }
        for s in rows
    ]


def run_plan(plan, scanrig, cpus_per_task=1, memory_per_task_mb=2048, max_retries=3):
    """Runs every task of `plan` on the connected cluster; returns (summary, timings), the
    timings being per task (scanrig's own elapsed_s, the task's time on its worker)."""
    started = time.monotonic()
    remote = ray.remote(
        num_cpus=cpus_per_task,
        memory=memory_per_task_mb * 1024 * 1024,
        max_retries=max_retries,
        retry_exceptions=False,
    )(run_task)
    pending = {remote.remote(task, scanrig): task for task in plan["tasks"]}
    rows, timings = [], []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        task = pending.pop(ready[0])
        try:
            row, worker_s = ray.get(ready[0])
            timings.append({"recording": row["recording"], "worker_s": worker_s,
                            "scanrig_s": row["elapsed_s"]})
        except ray.exceptions.RayError as error:
            row = _settled([{"recording": task["recording"], "inputs": task["inputs"],
                             "output": None, "reason": f"Ray: {error}"}], "failed")[0]
        rows.append(row)
        print(f"{row['recording']}: {row['status']}", file=sys.stderr)
    rows += _settled(plan["skipped"], "skipped") + _settled(plan["failed"], "failed")
    rows.sort(key=lambda r: r["recording"])
    count = lambda status: sum(1 for r in rows if r["status"] == status)
    summary = {
        "tool_version": plan["tool_version"],
        "runner": "ray",
        "calibration": plan["calibration"],
        "calibration_sha256": plan["calibration_sha256"],
        "out_root": plan["out_root"],
        "done": count("done"),
        "skipped": count("skipped"),
        "failed": count("failed"),
        "points": sum(r["points"] or 0 for r in rows),
        "elapsed_s": time.monotonic() - started,
        "recordings": rows,
    }
    return summary, timings


def write_summary(summary, endpoint=None):
    """OUT_ROOT/batch.json under a temporary name, then renamed; into an s3:// OUT_ROOT in
    one request (boto3, with the AWS settings scanrig takes, `endpoint` first)."""
    text = json.dumps(summary, indent=2) + "\n"
    root = summary["out_root"]
    if root.startswith("s3://"):
        import boto3
        from botocore.config import Config

        bucket, _, prefix = root[len("s3://"):].partition("/")
        key = f"{prefix.strip('/')}/batch.json".lstrip("/")
        endpoint = endpoint or os.environ.get("AWS_ENDPOINT_URL")
        style = {"addressing_style": "path"} if endpoint else {}
        s3 = boto3.client("s3", endpoint_url=endpoint, config=Config(s3=style))
        s3.put_object(Bucket=bucket, Key=key, Body=text.encode())
        return f"s3://{bucket}/{key}"
    path = os.path.join(root, "batch.json")
    partial = os.path.join(root, ".batch.json.partial")
    with open(partial, "w") as f:
        f.write(text)
    os.rename(partial, path)
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m scanrig_ray",
        description="Run the tasks of `scanrig batch plan --json` on a Ray cluster.",
    )
    parser.add_argument("plan", help="the plan (JSON file; - for standard input)")
    parser.add_argument("--address", required=True,
                        help="the cluster (HOST:PORT of `ray start --head`, or auto)")
    parser.add_argument("--scanrig", default="scanrig",
                        help="the scanrig binary on every worker (default: scanrig on PATH)")
    parser.add_argument("--cpus-per-task", type=float, default=1.0,
                        help="Ray CPUs each task holds (default 1)")
    parser.add_argument("--memory-per-task-mb", type=int, default=2048,
                        help="Ray memory each task holds, MiB (default 2048)")
    parser.add_argument("--max-retries", type=int, default=3,
                        help="retries of a task whose worker died (default 3)")
    parser.add_argument("--endpoint",
                        help="the S3 server of an s3:// OUT_ROOT (default AWS_ENDPOINT_URL, else AWS)")
    parser.add_argument("--timings", help="also write per-task timings (JSON) here")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = parser.parse_args(argv)
    # Standard output carries the summary only; Ray's own messages (a worker died, a task
    # is retried) go to standard error with everything else.
    out, sys.stdout = sys.stdout, sys.stderr
    try:
        text = sys.stdin.read() if args.plan == "-" else open(args.plan).read()
        plan = json.loads(text)
        plan["tasks"], plan["out_root"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        print(f"error: {args.plan}: not a plan of `scanrig batch plan --json`: {error}",
              file=sys.stderr)
        return 1
    # The package goes to the workers with each job; the scanrig binary is theirs already.
    package = os.path.dirname(os.path.abspath(__file__))
    ray.init(address=args.address, log_to_driver=False,
             runtime_env={"py_modules": [package]})
    summary, timings = run_plan(plan, args.scanrig, args.cpus_per_task,
                                args.memory_per_task_mb, args.max_retries)
    path = write_summary(summary, args.endpoint)
    if args.timings:
        with open(args.timings, "w") as f:
            json.dump(timings, f, indent=2)
    if args.json:
        print(json.dumps(summary, indent=2), file=out)
    else:
        print(f"{summary['done']} done, {summary['skipped']} skipped, "
              f"{summary['failed']} failed; summary: {path}", file=out)
    return 3 if summary["failed"] else 0
