"""Runs the tasks of `scanrig batch plan --json` on a Ray cluster.

Each task is one Ray task that runs the `scanrig` binary on a worker, following the plan's
protocol: remove the task's `partial` folder, run its `command` (which writes into
`partial`), rename `partial` to `output`; with an s3:// OUT_ROOT a task is its command
alone, which publishes the result (processed.mcap last). Inputs and outputs live on
storage every node sees (a shared folder at the same path, or s3:// URLs). Concurrency is bounded by Ray
resources: each task asks for `--cpus-per-task` CPUs and `--memory-per-task-mb` MiB, so a
node runs as many at once as its CPUs and memory allow. A task whose worker died (killed,
out of memory, node lost) is retried by Ray up to `--max-retries` times; the scanrig
process of a dead worker is killed with it (Linux parent-death signal), so a retry never
races a stale writer. The summary, `OUT_ROOT/batch.json`, has the local batch's form.
"""

from .driver import main, run_plan

__all__ = ["main", "run_plan"]
