"""`saurian bench --markdown FILE`: the performance page's one table, on
made-up figures (no timing here: what is timed is bench's, not a test's)."""

import re

from saurian_drake.cli import bench as bench_command
from saurian_drake.cli import build_parser
from saurian_drake.experiments import bench

FIGURES = {
    "scenario": "diagrams/walk.yaml",
    "steps": 10,
    "sim_time_s": 4.5,
    "repeats": 3,
    "walk_realtime_factor": 16.4,
    "plant_only_realtime_factor": 24.0,
    "overhead_ratio": 1.47,
    "overhead_ratio_each_run": [1.52, 1.45, 1.47],
    "plant_step_us": 41.0,
    "tick_us_median": 7.2,
    "tick_us_p99": 41.0,
    "tick_us_max": 80.0,
    "tick_us_exchange_max": 59.0,
    "tick_per_plant_step": 7.2 / 41.0,
    "tick_us_parts": {"kernels": 1.7, "detector": 2.7, "generator": 4.5, "controller": 6.9},
    "compile_s": {"cold": 11.5, "cached": 1.2},
}


def test_the_table_is_stamped_and_holds_the_figures():
    text = bench.markdown_table(
        FIGURES, command="saurian bench --markdown x.md", commit="abc1234",
        date="2030-01-02", machine="a test machine, 2 CPUs",
    )  # fmt: skip
    stamp, blank, head, rule, *rows = text.splitlines()
    assert "`saurian bench --markdown x.md`" in stamp
    assert "abc1234" in stamp and "2030-01-02" in stamp and "a test machine, 2 CPUs" in stamp
    assert blank == "" and head == "| figure | measured | goal |" and rule == "| --- | --- | --- |"
    assert all(re.fullmatch(r"\|.*\|.*\|.*\|", row) for row in rows), rows
    body = "\n".join(rows)
    for figure in ("1.47", "1.52, 1.45, 1.47", "0.18 (7.2 µs / 41.0 µs)", "1.00 (41.0 µs)"):
        assert figure in body, figure
    assert "kernels 1.7, detector 2.7, generator 4.5, controller 6.9" in body
    assert "11.5 s / 1.2 s" in body


def test_write_markdown_stamps_this_checkout(tmp_path):
    path = bench.write_markdown(FIGURES, tmp_path / "sub" / "bench.md", command="saurian bench")
    stamp = path.read_text().splitlines()[0]
    commit = bench.commit_id()
    assert commit == "unknown" or re.fullmatch(r"[0-9a-f]{4,}( \+ changes)?", commit), commit
    assert f"on commit {commit}, " in stamp
    assert re.search(r"\d{4}-\d\d-\d\d", stamp) and "CPUs" in stamp


def test_commit_outside_a_checkout_is_unknown(tmp_path):
    assert bench.commit_id(tmp_path) == "unknown"


def test_markdown_and_hardware_exclude_each_other(capsys):
    parser = build_parser()
    args = parser.parse_args(["bench", "--markdown", "x.md", "--repeats", "2"])
    assert args.markdown == "x.md" and args.func is bench_command._run_writing_markdown
    try:
        parser.parse_args(["bench", "--markdown", "x.md", "--hardware"])
    except SystemExit as e:
        assert e.code == 2
    else:
        raise AssertionError("--markdown with --hardware was accepted")
    assert "not allowed with" in capsys.readouterr().err
