"""A long run (1 h simulated) keeps memory flat and its CSV readable while it runs."""

from __future__ import annotations

import json
import subprocess
import sys
import time

from conftest import REPO, oscillator_pair

_PEAK = ("import os, resource, sys; import orchestrator.cli.main as c; code = c.main(sys.argv[1:]); "
         "print('PEAK_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, flush=True); os._exit(code)")


def _run(ssd, out, stop):
    return subprocess.Popen([sys.executable, "-c", _PEAK, "run", str(ssd), "--out", str(out), "--stop-time",
                             str(stop), "--quiet"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _peak_kb(proc) -> int:
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    return int(next(line.split()[1] for line in out.splitlines() if line.startswith("PEAK_KB")))


def test_one_hour_run_keeps_memory_flat_and_csv_readable_while_running(system_builder):
    ssd = oscillator_pair(system_builder, 0.05, 0.05, 0.05, 3600.0)
    short = _peak_kb(_run(ssd, system_builder.folder / "short", 360.0))
    long_out = system_builder.folder / "long"
    proc = _run(ssd, long_out, 3600.0)
    csv = long_out / "results.csv"
    checked = 0
    while proc.poll() is None:
        if csv.exists():
            text = csv.read_text()
            lines = text.splitlines()
            if len(lines) > 2:
                width = len(lines[0].split(","))
                # Rows are written whole: every line a reader sees while the run goes on is complete.
                assert text.endswith("\n") and all(len(line.split(",")) == width for line in lines)
                checked += 1
        time.sleep(0.2)
    long = _peak_kb(proc)
    assert checked >= 2, "the run ended before the CSV could be read while it ran"
    summary = json.loads((long_out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["results_rows"] == 72001
    # Ten times the simulated time may not cost more than 10 % more peak memory (results stream to disk).
    assert long <= 1.10 * short, (short, long)
