#!/usr/bin/env python3
"""Runs a command and reports the peak of its resident memory, sampled from /proc.

    python3 tools/peak_rss.py [--interval S] -- COMMAND [ARG...]

Prints one JSON object: the peaks of RssAnon (the process's own heap and stacks, what a
longer recording must not grow) and RssFile (mapped files such as the memory-mapped input,
which the kernel can drop at will), in kB, the wall time and the command's exit code; exits
with the command's code. Standard library only.
"""

import argparse
import json
import subprocess
import sys
import time


def sample(pid):
    """RssAnon and RssFile of `pid` in kB, or None once it has gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            fields = dict(
                line.split(":", 1) for line in status if line.startswith("Rss")
            )
    except (FileNotFoundError, ProcessLookupError):
        return None
    kb = lambda name: int(fields.get(name, "0 kB").split()[0])
    return kb("RssAnon"), kb("RssFile")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--interval", type=float, default=0.005, help="seconds between samples")
    parser.add_argument("command", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("no command given")
    started = time.monotonic()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    peak_anon = peak_file = 0
    while child.poll() is None:
        now = sample(child.pid)
        if now is not None:
            peak_anon, peak_file = max(peak_anon, now[0]), max(peak_file, now[1])
        time.sleep(args.interval)
    report = {
        "peak_rss_anon_kb": peak_anon,
        "peak_rss_file_kb": peak_file,
        "elapsed_s": round(time.monotonic() - started, 3),
        "exit_code": child.returncode,
    }
    print(json.dumps(report))
    sys.exit(child.returncode)


if __name__ == "__main__":
    main()
