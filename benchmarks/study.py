"""Benchmark: the whole default ``rwsteer study`` process against importing its libraries.

It times, as fresh processes, alternately and ``--repeat`` times each,

* (a) ``python -c "import casadi, control, scipy.signal, matplotlib.pyplot, cvxpy"`` —
  what any Python tool built on these libraries pays before doing anything;
* (b) ``python -m rwsteer study --out <temporary folder> --force`` — the default study
  (391 speeds, six designs) from start-up to the written report folder;

and prints the best and the median wall time of each and the ratio b/a against the
target of :data:`TARGET`. Alternating the two keeps a changing load on a shared machine
from favouring either; one untimed run of each first warms the file-system cache. It
always exits 0 when both commands ran (a measurement, not a test).

Run: ``.venv/bin/python benchmarks/study.py [--repeat 3] [study options ...]``; options
after the known ones are passed on to ``rwsteer study`` (e.g. ``--speeds 1:40:0.5``).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

IMPORTS = "import casadi, control, scipy.signal, matplotlib.pyplot, cvxpy"
"""The baseline: the libraries of the study, imported and nothing else."""

TARGET = 2.5
"""Acceptance criterion: the study process takes at most this multiple of the baseline."""


def wall_time(cmd: list[str]) -> float:
    """Wall time [s] of one run of ``cmd`` (output discarded; a failure raises)."""
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed runs of each (default 3)")
    parser.add_argument("--no-warmup", action="store_true", help="skip the untimed first runs")
    args, study_args = parser.parse_known_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    with tempfile.TemporaryDirectory(prefix="rwsteer-bench-") as tmp:
        out = str(Path(tmp) / "study")
        baseline = [sys.executable, "-c", IMPORTS]
        study = [sys.executable, "-m", "rwsteer", "study", "--out", out, "--force", *study_args]
        if not args.no_warmup:
            wall_time(baseline)
            wall_time(study)
        times: dict[str, list[float]] = {"imports": [], "study": []}
        for _ in range(args.repeat):
            times["imports"].append(wall_time(baseline))
            times["study"].append(wall_time(study))
    print(f"(a) python -c {IMPORTS!r}")
    print(f"(b) python -m rwsteer study --out <tmp> --force {' '.join(study_args)}".rstrip())
    print(f"{args.repeat} alternating runs of each, wall time [s]:")
    for name, label in (("imports", "(a) imports"), ("study", "(b) study")):
        runs = times[name]
        print(
            f"  {label:<12} best {min(runs):6.2f}  median {statistics.median(runs):6.2f}"
            f"   runs {', '.join(f'{t:.2f}' for t in runs)}"
        )
    best = min(times["study"]) / min(times["imports"])
    median = statistics.median(times["study"]) / statistics.median(times["imports"])
    verdict = "within" if max(best, median) <= TARGET else "ABOVE"
    print(f"ratio b/a: best {best:.2f} x, median {median:.2f} x ({verdict} the {TARGET:g} x goal)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
