"""Byte parity of ``results.csv`` between commit REV and the working tree, side by side in one run.

    python benchmarks/parity_vs_rev.py REV [--scenario demo.yaml:10 --scenario recovery.yaml:5]

REV is checked out (detached) into a git worktree under a temporary folder, removed after. Each
scenario (``NAME:SECONDS``, a file of the checkout's ``scenarios/`` run for its first SECONDS)
runs once with REV's code and once with the working tree's, each in a child process through
``python -m orchestrator.cli run`` (the one interface both sides of a restructuring keep) with
that checkout first on ``PYTHONPATH``. Both share one ``CRANESIM_CACHE`` (the environment's,
else a temporary one): a unit whose code did not change hashes to the same FMU on both sides.

A restructuring that changes no result leaves every ``results.csv`` byte-identical
(docs/architecture.md, "Layers"). Prints one line per scenario and, last, one JSON object
``{"rev": ..., "commit": ..., "scenarios": {name: {"identical": bool, "bytes": n, ...}}}``; exit
code 0 when every file is identical, 1 when one differs, 2 on a bad argument or a failed run.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_SCENARIOS = ("demo.yaml:10", "recovery.yaml:5")


def _git(*args: str, repo: Path = REPO) -> str:
    proc = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"git {' '.join(args)}: {proc.stderr.strip()}")
    return proc.stdout.strip()


def _scenario(text: str) -> tuple[str, float]:
    name, sep, seconds = text.rpartition(":")
    try:
        stop = float(seconds)
    except ValueError:
        stop = -1.0
    if not sep or not name or not stop > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME.yaml:SECONDS (e.g. demo.yaml:10)")
    return name, stop


def run_scenario(checkout: Path, name: str, stop: float, out: Path, env: dict[str, str]) -> Path:
    """``results.csv`` of ``scenarios/NAME`` over its first ``stop`` seconds with ``checkout``'s code."""
    child_env = {**env, "PYTHONPATH": os.pathsep.join([str(checkout), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
    where = subprocess.run([sys.executable, "-c", "import orchestrator; print(orchestrator.__file__)"],
                           capture_output=True, text=True, cwd=checkout, env=child_env).stdout.strip()
    if Path(checkout).resolve() not in Path(where or "/").resolve().parents:
        raise RuntimeError(f"orchestrator came from {where or 'nowhere'}, not from {checkout}")
    command = [sys.executable, "-m", "orchestrator.cli", "run", str(checkout / "scenarios" / name),
               "--stop-time", repr(stop), "--out", str(out), "--quiet"]
    proc = subprocess.run(command, capture_output=True, text=True, cwd=checkout, env=child_env)
    results = out / "results.csv"
    # exit code 1 is a failed assertion (the run itself completed): its results still count
    if proc.returncode not in (0, 1) or not results.is_file():
        raise RuntimeError(f"{name} with {checkout} exited {proc.returncode}:\n{proc.stderr[-3000:]}")
    return results


def first_difference(a: bytes, b: bytes) -> dict[str, object] | None:
    """Where two files first differ: the line (1-based) and both versions of it; None if equal."""
    if a == b:
        return None
    la, lb = a.split(b"\n"), b.split(b"\n")
    for i, (x, y) in enumerate(zip(la, lb, strict=False)):
        if x != y:
            return {"line": i + 1, "rev": x[:200].decode(errors="replace"), "tree": y[:200].decode(errors="replace")}
    return {"line": min(len(la), len(lb)) + 1, "rev": f"{len(la)} lines", "tree": f"{len(lb)} lines"}


def compare(rev: str, scenarios: list[tuple[str, float]], tree: Path = REPO) -> dict[str, object]:
    commit = _git("rev-parse", "--verify", f"{rev}^{{commit}}", repo=tree)
    tmp = Path(tempfile.mkdtemp(prefix="cranesim_parity_"))
    env = dict(os.environ)
    env.setdefault("CRANESIM_CACHE", str(tmp / "cache"))
    checkout = tmp / "rev"
    report: dict[str, object] = {"rev": rev, "commit": commit, "cache": env["CRANESIM_CACHE"], "scenarios": {}}
    try:
        _git("worktree", "add", "--detach", str(checkout), commit, repo=tree)
        for name, stop in scenarios:
            ours = run_scenario(checkout, name, stop, tmp / "out" / f"rev-{name}", env).read_bytes()
            theirs = run_scenario(tree, name, stop, tmp / "out" / f"tree-{name}", env).read_bytes()
            diff = first_difference(ours, theirs)
            report["scenarios"][f"{name}:{stop:g}"] = {"identical": diff is None, "bytes": len(theirs),
                                                       "rows": theirs.count(b"\n") - 1, "first_difference": diff}
    finally:
        try:
            _git("worktree", "remove", "--force", str(checkout), repo=tree)
        except RuntimeError:
            pass  # the folder goes below either way; prune forgets the worktree then
        shutil.rmtree(tmp, ignore_errors=True)
        try:
            _git("worktree", "prune", repo=tree)
        except RuntimeError:
            pass
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rev", help="the commit to compare with (a hash, branch or tag)")
    parser.add_argument("--scenario", action="append", type=_scenario, metavar="NAME.yaml:SECONDS",
                        help="a scenario and its run length (default: demo.yaml:10 and recovery.yaml:5)")
    args = parser.parse_args(argv)
    scenarios = args.scenario or [_scenario(s) for s in DEFAULT_SCENARIOS]
    try:
        report = compare(args.rev, scenarios)
    except RuntimeError as exc:
        print(f"parity_vs_rev: {exc}", file=sys.stderr)
        return 2
    for key, row in report["scenarios"].items():
        verdict = "byte-identical" if row["identical"] else f"DIFFERENT from line {row['first_difference']['line']}"
        print(f"{key:<24} results.csv {row['bytes']} bytes, {row['rows']} rows: {verdict}")
    print(json.dumps(report))
    return 0 if all(row["identical"] for row in report["scenarios"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
