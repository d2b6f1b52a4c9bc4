"""Run every benchmark (camgeom against OpenCV, same machine, same run) and write the README table.

Each benchmarks/bench_<area>.py prints its results and, with --out FILE, writes a markdown section
(a table with camgeom's and the peer's figures and their ratio). This script runs them in turn and
replaces the part of README.md between the bench markers. Absolute times drift with the machine and
its load; the ratios are what to read.

    .venv/bin/python benchmarks/run_all.py [--no-readme] [--only bench_warp.py ...]

With --only, the named benchmarks run and replace their own sections of the README table; the
other sections stay as they were (each section carries a marker naming the script it came from).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
README = HERE.parent / "README.md"
START, END = "<!-- bench:start -->", "<!-- bench:end -->"
SECTION = re.compile(r"^<!-- bench_(\w+)\.py -->$", re.M)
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


def run(script: Path) -> str:
    """One benchmark's README section, headed by the marker naming its script."""
    with tempfile.NamedTemporaryFile("r", suffix=".md") as out:
        print(f"== {script.name}", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, str(script), "--out", out.name], check=True)
        text = Path(out.name).read_text().strip()
    if not text.startswith("#"):
        text = f"### {script.stem.removeprefix('bench_')}\n\n{text}"
    return f"<!-- {script.name} -->\n{text}"


def old_sections(block: str, scripts: list[Path]) -> dict[str, str]:
    """The README table's sections by script name. A table written before the markers existed is
    read by position (one "###" section per script, in the order of the scripts)."""
    found = {f"bench_{m.group(1)}.py": m.start() for m in SECTION.finditer(block)}
    if found:
        starts = sorted(found.items(), key=lambda kv: kv[1])
        ends = [s for _, s in starts[1:]] + [len(block)]
        return {name: block[s:e].strip() for (name, s), e in zip(starts, ends)}
    parts = re.split(r"(?m)^(?=### )", block)[1:]
    if len(parts) != len(scripts):
        sys.exit(f"the README table has {len(parts)} sections for {len(scripts)} benchmarks: run them all once")
    return {s.name: f"<!-- {s.name} -->\n{p.strip()}" for s, p in zip(scripts, parts)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-readme", action="store_true", help="print only, leave README.md alone")
    ap.add_argument("--only", nargs="+", metavar="SCRIPT", help="run these (bench_x.py) and keep the other sections")
    args = ap.parse_args()
    scripts = [s for s in sorted(HERE.glob("bench_*.py")) if s.name not in LONG]
    for s in sorted(HERE.glob("bench_*.py")):
        if s.name in LONG and not args.only:
            print(f"== {s.name}: long, run it by hand", file=sys.stderr, flush=True)
    text = README.read_text()
    has_block = START in text and END in text
    if args.only:
        unknown = sorted(set(args.only) - {s.name for s in scripts})
        if unknown:
            sys.exit(f"--only: no such benchmark: {', '.join(unknown)} (choose from {', '.join(s.name for s in scripts)})")
        if not has_block:
            sys.exit("--only: README.md has no bench markers to update")
        sections = old_sections(text.split(START, 1)[1].split(END, 1)[0], scripts)
        for s in scripts:
            if s.name in args.only:
                sections[s.name] = run(s)
        sections = [sections[s.name] for s in scripts]
    else:
        sections = [run(s) for s in scripts]
    body = "\n\n".join([f"Measured on: {machine()}.", *sections])
    print(body)
    if not args.no_readme:
        if has_block:
            head, rest = text.split(START, 1)
            _, tail = rest.split(END, 1)
            README.write_text(f"{head}{START}\n{body}\n{END}{tail}")
        else:
            print("README.md has no bench markers; table not written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
