"""The report reads the registries: every registered baseline is a row of its table and every
registered metric a column, with nothing in the analysis listing their names."""

from covrl.analysis.report import write_report
from covrl.baselines import BASELINES
from covrl.metrics import METRICS


def test_every_baseline_and_every_metric_shows_up_in_table1(make_run, tmp_path):
    root = tmp_path / "runs"
    for k, name in enumerate(sorted(BASELINES)):
        make_run(root, name, name, mean_awareness=[0.1 + 0.05 * k] * 3)
    make_run(root, "ippo_s0", "ippo")
    out = tmp_path / "report"
    write_report([root], out, log=lambda *a: None, warn=lambda *a: None)
    full = (out / "table1_full.md").read_text()
    for name in BASELINES:
        assert f"| {name} |" in full or f"| {name} " in full, name
    for name, metric in METRICS.items():
        assert metric.title in full, name
    best = max(BASELINES, key=lambda n: sorted(BASELINES).index(n))  # the highest mean Z
    assert best in (out / "table1.md").read_text()


def test_an_upper_reference_is_shown_but_never_the_best_baseline(make_run, edit_result,
                                                                   row_cells, tmp_path):
    root = tmp_path / "runs"
    make_run(root, "greedy", "greedy", mean_awareness=[0.5] * 3)
    make_run(root, "random", "random", mean_awareness=[0.1] * 3)
    teacher = make_run(root, "teacher", "teacher", mean_awareness=[0.9] * 3)
    edit_result(teacher, lambda r: r["config"]["baseline"].update(upper_reference=True))
    make_run(root, "ippo_s0", "ippo")
    out = tmp_path / "report"
    write_report([root], out, log=lambda *a: None, warn=lambda *a: None)
    compact = (out / "table1.md").read_text()
    assert "greedy 0.5000" in compact and "teacher 0.9000" not in compact
    full = (out / "table1_full.md").read_text()
    assert "teacher (centralised teacher, an upper reference)" in full
    assert "teacher (baseline)" not in full
    # its own column, beside the best baseline, never bold although its 0.9 tops the row
    header = next(line for line in compact.splitlines() if line.startswith("| N |"))
    assert header.endswith("| centralised teacher |")
    row = next(line for line in compact.splitlines() if "greedy 0.5000" in line)
    assert row.split(" | ")[-1].startswith("0.9000, ") and "**0.9000" not in row
