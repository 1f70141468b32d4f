"""The main job: every study in turn under one progress bar (which study, k of n, elapsed, an ETA from the last
job's step times), each study's lines printed above it, then the summary (results/README.md).

    python studies/main_job.py [--fresh] [--quick]

--fresh remakes every kept run; --quick runs only the short variant of the comparison study. The bar goes quiet
off a terminal (tqdm), the lines stay. Step times are kept in results/last_job.json (not committed).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
TIMES = ROOT / "results" / "last_job.json"
STEPS = ["preprocessing", "paper_study", "paper_ga", "generalisation", "real_robots", "kinova_gen3", "excitation",
         "control", "summary"]
REFRESH_S = 1.0


def command(step: str, fresh: bool) -> list[str]:
    again = ["--fresh"] if fresh else []
    if step == "paper_study":
        return [sys.executable, "-m", "gfid_moo.cli", "study", "studies/paper_study.toml", *again]
    if step in ("preprocessing", "summary"):
        return [sys.executable, f"studies/{step}.py"]
    return [sys.executable, f"studies/{step}.py", *again]


def run_step(step: str, argv: list[str], bar) -> int:
    """Runs one step with its output through a pipe: whole lines above the bar, a line redrawn with '\\r' (a
    progress display) as the bar's postfix."""
    env = dict(os.environ, GFID_MOO_PROGRESS="1", PYTHONUNBUFFERED="1")
    child = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    pending = b""
    while chunk := child.stdout.read1(65536):
        pending += chunk
        *lines, pending = pending.replace(b"\r\n", b"\n").split(b"\n")
        for line in lines:
            shown = line.split(b"\r")[-1].decode(errors="replace")
            if shown.strip():
                bar.write(shown, file=sys.stdout)
        if b"\r" in pending:
            bar.set_postfix_str(pending.split(b"\r")[-1].decode(errors="replace").strip()[:60], refresh=False)
        elif lines:
            bar.set_postfix_str("", refresh=False)
    if pending.strip():
        bar.write(pending.split(b"\r")[-1].decode(errors="replace"), file=sys.stdout)
    return child.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fresh", action="store_true", help="remake every kept run")
    parser.add_argument("--quick", action="store_true", help="only the short variant of the comparison study")
    args = parser.parse_args()
    if args.quick:
        again = ["--fresh"] if args.fresh else []
        return subprocess.call([sys.executable, "-m", "gfid_moo.cli", "study", "studies/paper_study.toml", "--quick",
                                *again], cwd=ROOT)
    last = json.loads(TIMES.read_text()).get("fresh" if args.fresh else "kept", {}) if TIMES.exists() else {}
    expected = {step: float(last.get(step, 1.0)) for step in STEPS}
    taken = {}
    start = time.perf_counter()
    with tqdm(total=sum(expected.values()), unit="s", dynamic_ncols=True, file=sys.stderr, disable=None,
              bar_format="{desc} |{bar}| {elapsed} elapsed, ETA {remaining} {postfix}") as bar:
        ticking = threading.Event()

        def tick():  # the elapsed time moves even while a step prints nothing
            while not ticking.wait(REFRESH_S):
                bar.refresh()
        threading.Thread(target=tick, daemon=True).start()
        for k, step in enumerate(STEPS, 1):
            bar.set_description_str(f"[main job {k}/{len(STEPS)}] {step}")
            bar.set_postfix_str("")
            step_start = time.perf_counter()
            status = run_step(step, command(step, args.fresh), bar)
            taken[step] = time.perf_counter() - step_start
            bar.update(expected[step])
            if status != 0:
                ticking.set()
                bar.write(f"main job: {step} failed (status {status})", file=sys.stderr)
                return status
        ticking.set()
    record = json.loads(TIMES.read_text()) if TIMES.exists() else {}
    record["fresh" if args.fresh else "kept"] = {step: round(s, 1) for step, s in taken.items()}
    TIMES.write_text(json.dumps(record, indent=1) + "\n")
    print(f"[main job] done in {time.perf_counter() - start:.0f} s ("
          + ", ".join(f"{step} {s:.0f} s" for step, s in taken.items()) + "); the summary: results/README.md",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
