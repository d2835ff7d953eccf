"""Time and memory before a big sweep's first case: 10^4 and 10^6 cases side by side.

Each sweep is two axes over a pair of test oscillators (0.01 s runs) on one pool worker:
``cranesim sweep`` is started, the time until its first case's ``summary.json`` says
completed and the sweep process's peak memory then (VmHWM) are read, then it is stopped with
Ctrl-C and the time to write ``sweep.csv`` of every case is read too. Cases are made as they
run, so the first case should come as soon for 10^6 cases as for 10^4 (ratio about 1); the
final table is written whole, so that part grows with the cases.

    python benchmarks/sweep_start.py [--sizes 10000 1000000] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def write_sweep(folder: Path, cases: int) -> Path:
    import shutil

    from orchestrator.crane.build import ensure_fmu_for_script
    from orchestrator.formats.ssp import Component, Connection, Connector, SystemStructure, write_ssd

    fmu = ensure_fmu_for_script(REPO / "tests" / "fmus" / "cranesim_test_oscillator.py")
    shutil.copy2(fmu, folder / "TestOscillator.fmu")
    comps = []
    for name in ("a", "b"):
        c = Component(name, "TestOscillator.fmu", step_size=0.001)
        c.connectors = [Connector("x_other", "input", "Real", "m"), Connector("x", "output", "Real", "m"),
                        Connector("v", "output", "Real", "m/s")]
        comps.append(c)
    conns = [Connection("a", "x", "b", "x_other"), Connection("b", "x", "a", "x_other")]
    write_ssd(SystemStructure("pair", "pair", comps, conns, 0.0, 0.01, 0.001), folder / "SystemStructure.ssd")
    (folder / "scenario.yaml").write_text("system: SystemStructure.ssd\nstop_time: 0.01\n")
    side = math.isqrt(cases)
    path = folder / "sweep.yaml"
    path.write_text(f"scenario: scenario.yaml\naxes:\n  a.x0: {{start: 0, stop: 1, num: {side}}}\n"
                    f"  b.x0: {{start: 0, stop: 1, num: {cases // side}}}\n")
    return path


def peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def measure(cases: int, folder: Path) -> dict[str, float]:
    path = write_sweep(folder, cases)
    out = folder / "sw"
    started = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(path), "--out", str(out),
                             "--workers", "1", "--quiet"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    first = None
    while first is None:
        for summary in (out / "cases").glob("*/summary.json") if (out / "cases").exists() else ():
            try:
                if json.loads(summary.read_text()).get("status") == "completed":
                    first = time.perf_counter() - started
            except (OSError, ValueError):
                pass
        if proc.poll() is not None:
            raise SystemExit(proc.communicate()[1])
        time.sleep(0.05)
    memory = peak_rss_mb(proc.pid)
    stopped = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=1800)
    return {"cases": cases, "first_case_s": first, "peak_rss_mb": memory,
            "stop_and_table_s": time.perf_counter() - stopped, "exit_code": proc.returncode}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 1_000_000])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            folder = Path(tmp) / str(n)
            folder.mkdir()
            row = measure(n, folder)
            results.append(row)
            print(f"{n:>8} cases: first case done after {row['first_case_s']:.2f} s, sweep process peak "
                  f"{row['peak_rss_mb']:.0f} MB; Ctrl-C to exit {row['exit_code']} with sweep.csv written "
                  f"{row['stop_and_table_s']:.1f} s", flush=True)
    if len(results) > 1:
        a, b = results[0], results[-1]
        print(f"first case at {b['cases']} / at {a['cases']}: time x{b['first_case_s'] / a['first_case_s']:.2f}, "
              f"memory x{b['peak_rss_mb'] / a['peak_rss_mb']:.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    if args.json:
        print(json.dumps(results))


if __name__ == "__main__":
    main()
