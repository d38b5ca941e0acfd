"""Benchmarks of issue 18 (a user's first contact), each against a baseline in the same run.

1. A 1e6-row CoupledClutches run through the command line (`output_interval = 1.5e-6`,
   `--no-plot`): wall time and peak memory of the whole process, against the same command on
   the shipped grid (3,000 rows).
2. Writing that result as CSV: the core's streaming writer against the former pure-Python
   writer (`csv.writer` over `tolist()` columns), on the same Result in this process.
3. Loading chains of N elements (inertias joined by spring-dampers): load time against the
   smallest chain's, to show the growth with N.

Run: `python scripts/bench-hardening.py` (from the repository root, the venv active).
"""

from __future__ import annotations

import csv
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import drivefeel

REPO = Path(__file__).resolve().parents[1]
CC = REPO / "examples" / "msl" / "CoupledClutches.toml"


def cli_run(model: Path, out: Path) -> tuple[float, float]:
    """Wall time (s) and peak RSS (MB) of `drivefeel run MODEL -o OUT --no-plot`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "drivefeel", "run", str(model), "-o", str(out), "--no-plot"],
        check=True,
        capture_output=True,
    )
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    # ru_maxrss of children is the largest child so far: run the big case last
    return wall, max(peak, before) / 1024.0


def python_csv(result: drivefeel.Result, path: Path) -> None:
    """The writer drivefeel used before: one Python float object per value."""
    cols = [map(float.__repr__, result[n].tolist()) for n in result.names]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(result.names)
        w.writerows(zip(*cols, strict=True))


def chain(n: int) -> str:
    inertias = n // 2
    parts = ['[simulation]\nstop_time = 0.01\noutputs = ["J1.w"]\n']
    conns = []
    for i in range(1, inertias + 1):
        parts.append(f'[[element]]\ntype = "Inertia"\nname = "J{i}"\nJ = 0.1\n')
        if i < inertias:
            parts.append(f'[[element]]\ntype = "SpringDamper"\nname = "S{i}"\nc = 1e3\nd = 1.0\n')
            conns.append(
                f'["J{i}.flange_b", "S{i}.flange_a"], ["S{i}.flange_b", "J{i + 1}.flange_a"]'
            )
    parts.append("[network]\nconnections = [" + ", ".join(conns) + "]\n")
    return "\n".join(parts)


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="bench-hardening-"))
    text = CC.read_text()
    fine = tmp / "cc_1e6.toml"
    fine.write_text(re.sub(r"output_interval = [0-9.e+-]+", "output_interval = 1.5e-6", text))

    base_wall, base_rss = cli_run(CC, tmp / "base")
    wall, rss = cli_run(fine, tmp / "fine")
    rows = sum(1 for _ in (tmp / "fine" / "result.csv").open()) - 1
    print(f"1. drivefeel run, {rows} rows: {wall:.2f} s, peak {rss:.0f} MB")
    print(f"   shipped grid (3,000 rows): {base_wall:.2f} s, peak {base_rss:.0f} MB")
    print(f"   ratio: {wall / base_wall:.1f} x the wall time, {rss / base_rss:.1f} x the memory")

    result = drivefeel.load(fine).simulate()
    t = time.perf_counter()
    result.to_csv(tmp / "core.csv")
    t_core = time.perf_counter() - t
    t = time.perf_counter()
    python_csv(result, tmp / "python.csv")
    t_py = time.perf_counter() - t
    print(f"2. CSV of {result.rows} rows x {len(result)} columns: core {t_core:.2f} s, "
          f"former Python writer {t_py:.2f} s: {t_py / t_core:.1f} x faster")

    times = {}
    for n in (500, 1000, 2000, 5000):
        src = chain(n)
        t = time.perf_counter()
        drivefeel.loads(src, f"chain{n}.toml")
        times[n] = time.perf_counter() - t
    for n, s in times.items():
        print(f"3. load {n:5d} elements: {s * 1e3:8.1f} ms  ({s / times[500]:6.1f} x the 500)")


if __name__ == "__main__":
    main()
