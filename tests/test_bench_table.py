"""The README benchmark table's sections are found again by the script that wrote them, so a
partial run (run_all.py --only) replaces its own sections and nothing else."""

import importlib.util
from pathlib import Path

import pytest

spec = importlib.util.spec_from_file_location("run_all", Path(__file__).parent.parent / "benchmarks" / "run_all.py")
run_all = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run_all)

SCRIPTS = [Path("bench_a.py"), Path("bench_b.py")]


def test_sections_by_marker():
    block = "Measured on: x.\n\n<!-- bench_a.py -->\n### a\n\n| 1 |\n\n<!-- bench_b.py -->\n### Custom b\n\n| 2 |\n"
    got = run_all.old_sections(block, SCRIPTS)
    assert got == {"bench_a.py": "<!-- bench_a.py -->\n### a\n\n| 1 |", "bench_b.py": "<!-- bench_b.py -->\n### Custom b\n\n| 2 |"}


def test_unmarked_table_read_by_position():
    block = "Measured on: x.\n\n### a\n\n| 1 |\n\n### Custom b\n\n| 2 |\n"
    got = run_all.old_sections(block, SCRIPTS)
    assert got["bench_b.py"] == "<!-- bench_b.py -->\n### Custom b\n\n| 2 |"
    assert run_all.old_sections("\n\n".join(got.values()), SCRIPTS) == got


def test_unmarked_table_of_another_length_is_refused():
    with pytest.raises(SystemExit, match="3 benchmarks"):
        run_all.old_sections("### a\n\n### b\n", [*SCRIPTS, Path("bench_c.py")])


def test_readme_table_has_a_section_per_benchmark():
    text = run_all.README.read_text()
    block = text.split(run_all.START, 1)[1].split(run_all.END, 1)[0]
    scripts = [s for s in sorted(run_all.HERE.glob("bench_*.py")) if s.name not in run_all.LONG]
    assert list(run_all.old_sections(block, scripts)) == [s.name for s in scripts]
