"""Run every benchmark (camgeom against OpenCV, same machine, same run) and write the README table.

Each benchmarks/bench_<area>.py prints its results and, with --out FILE, writes a markdown section
(a table with camgeom's and the peer's figures and their ratio). This script runs them in turn and
replaces the part of README.md between the bench markers. Absolute times drift with the machine and
its load; the ratios are what to read.

    .venv/bin/python benchmarks/run_all.py [--no-readme]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
README = HERE.parent / "README.md"
START, END = "<!-- bench:start -->", "<!-- bench:end -->"
# Jobs of tens of minutes without a peer in the same run: reported in their own README rows.
LONG = {"bench_mosaic_gigapixel.py", "bench_scale_memory.py"}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import cv2
    import numpy

    return f"{cpu}, {os.cpu_count()} logical cores; Python {platform.python_version()}, numpy {numpy.__version__}, OpenCV {cv2.__version__}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-readme", action="store_true", help="print only, leave README.md alone")
    args = ap.parse_args()
    sections = []
    for script in sorted(HERE.glob("bench_*.py")):
        if script.name in LONG:
            print(f"== {script.name}: long, run it by hand", file=sys.stderr, flush=True)
            continue
        with tempfile.NamedTemporaryFile("r", suffix=".md") as out:
            print(f"== {script.name}", file=sys.stderr, flush=True)
            subprocess.run([sys.executable, str(script), "--out", out.name], check=True)
            text = Path(out.name).read_text().strip()
            if not text.startswith("#"):
                text = f"### {script.stem.removeprefix('bench_')}\n\n{text}"
            sections.append(text)
    body = "\n\n".join([f"Measured on: {machine()}.", *sections])
    print(body)
    if not args.no_readme:
        text = README.read_text()
        if START in text and END in text:
            head, rest = text.split(START, 1)
            _, tail = rest.split(END, 1)
            README.write_text(f"{head}{START}\n{body}\n{END}{tail}")
        else:
            print("README.md has no bench markers; table not written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
