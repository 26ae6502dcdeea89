"""Reports of a batch: Table I markdown, sweep tables and plots, the report command."""

import json

import pytest

from diagrams.evaluation.markdown import contrasts_markdown, replication_markdown
from diagrams.evaluation.paper import PAPER_TABLE1
from diagrams.evaluation.reports import SUMMARY_FILE, TABLE_FILE, write_reports
from diagrams.evaluation.spec import FRICTION_FIELD, make_specs
from diagrams.evaluation.stats import replication_counts
from diagrams.evaluation.trial_record import run_guarded
from diagrams.report import main
from tests.diagrams.evaluation.fake_trials import fake_records, fake_trial, outcome_record


def test_table1_report_has_every_cell_the_paper_and_na(tmp_path):
    records = fake_records(["tube", "tshirt"], ["haptic", "linear", "penalty"], trials=4)
    for record in records:  # no success at all for penalty: its TC is N/A
        if record["controller"] == "penalty":
            record.update(success=False, time_to_completion=None, failure="timeout")
    summary = write_reports(records, tmp_path, sweep=False, config={"seed": 0})
    assert json.loads((tmp_path / SUMMARY_FILE).read_text()) == summary
    table = (tmp_path / TABLE_FILE).read_text()
    header = table.splitlines()[4]
    for name in ("Proposed SR", "Baseline 1 TC", "Baseline 2 paper SR / TC"):
        assert name in header
    tshirt = next(line for line in table.splitlines() if line.startswith("| T-shirt |"))
    paper_sr, paper_tc = PAPER_TABLE1[("tshirt", "haptic")]
    assert tshirt.count("N/A") >= 3 and f"{100 * paper_sr:.0f}% / {paper_tc:.2f}s" in tshirt
    assert "4 timeout" in table
    # Fake records carry no platform: reported as such, not silently dropped.
    assert summary["platforms"] == [{"platform": "unrecorded", "description": {}, "trials": 24}]
    assert "`unrecorded` (24 trials): not recorded" in table


def test_a_batch_of_tasks_outside_the_paper_has_no_paper_columns(tmp_path):
    records = fake_records(["tshirt_m", "shorts_med"], ["haptic", "linear"], trials=2)
    write_reports(records, tmp_path, sweep=False, config={"seed": 0})
    table = (tmp_path / TABLE_FILE).read_text()
    assert table.startswith("# Success rate (SR) and time to completion (TC)")
    assert "paper" not in table.lower()
    assert (
        table.splitlines()[4]
        == "| Task | Proposed SR | Proposed TC | Baseline 1 SR | Baseline 1 TC |"
    )


def test_friction_sweep_report_plots_and_tabulates(tmp_path):
    frictions = [0.0, 0.25, 0.5, 1.0]
    records = fake_records(["tube"], ["haptic", "linear", "penalty"], 5, FRICTION_FIELD, frictions)
    summary = write_reports(records, tmp_path, sweep=True, config={"seed": 0})
    assert summary["mode"] == "friction_sweep" and len(summary["cells"]) == 3 * len(frictions)
    png = tmp_path / summary["plots"][0]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    table = (tmp_path / TABLE_FILE).read_text()
    assert f"]({png.name})" in table
    for friction in frictions:
        assert f"\n| {friction:g} |" in table


def test_stalled_trials_are_counted_in_the_table(tmp_path):
    records = fake_records(["tube"], ["haptic"], trials=3)
    for record in records[:2]:
        record.update(success=False, time_to_completion=None, failure="stalled")
    write_reports(records, tmp_path, sweep=False, config={"seed": 0})
    assert "2 stalled" in (tmp_path / TABLE_FILE).read_text()


@pytest.mark.parametrize("values", [[0.1, 0.2, 0.4], ["cotton", "denim"]])
def test_a_sweep_of_any_field_plots_and_tabulates_its_values(tmp_path, values):
    specs = make_specs(
        ["jacket"],
        ["haptic", "linear"],
        3,
        seed=0,
        sweep_field="control.linear_speed",
        sweep_values=values,
    )
    records = [run_guarded(fake_trial, spec) for spec in specs]
    summary = write_reports(records, tmp_path, sweep=True, config={"seed": 0})
    assert summary["mode"] == "sweep" and len(summary["cells"]) == 2 * len(values)
    assert {cell["sweep_value"] for cell in summary["cells"]} == set(values)
    assert all(cell["trials"] == 3 for cell in summary["cells"])
    png = tmp_path / summary["plots"][0]
    assert png.name == "sweep_control_linear_speed_jacket.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (tmp_path / TABLE_FILE).read_text()
    assert "`control.linear_speed`" in table
    for value in values:
        assert f"\n| {value} |" in table


def _table_rows(table: str) -> dict[tuple[str, str], list[str]]:
    rows = ([cell.strip() for cell in line.strip("|").split("|")] for line in table.splitlines())
    return {tuple(cells[:2]): cells[2:] for cells in list(rows)[2:]}


def test_a_replication_table_has_a_row_per_cell_in_the_papers_order_and_totals():
    first = fake_records(["jacket", "tube"], ["linear", "haptic"], trials=3)
    second = [dict(record) for record in first]
    second[0]["success"] = not second[0]["success"]
    rows = _table_rows(replication_markdown(replication_counts(first, second)))
    assert list(rows) == [
        ("Cloth Tube", "Proposed"),
        ("Cloth Tube", "Baseline 1"),
        ("Jacket", "Proposed"),
        ("Jacket", "Baseline 1"),
        ("all", "all"),
    ]
    trials, _, _, flips, _, _ = map(int, rows[("all", "all")])
    assert (trials, flips) == (len(first), 1)


def test_contrasts_stand_side_by_side_per_batch():
    proposed = [outcome_record("jacket", "haptic", k, k <= 6) for k in range(9)]
    linear = [outcome_record("jacket", "linear", k, k in (5, 6, 7)) for k in range(8)]
    same = [outcome_record("tube", c, k, True) for c in ("haptic", "linear") for k in range(3)]
    table = contrasts_markdown({"a": proposed + linear, "b": same})
    assert "| Jacket | Proposed - Baseline 1 | 7 / 3 of 8 (5, 1), p = 0.219 | - |" in table
    assert "| Cloth Tube | Proposed - Baseline 1 | - | 3 / 3 of 3 (0, 0), p = 1 |" in table


def _write_journal(directory, records):
    directory.mkdir()
    (directory / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def test_the_report_command_compares_two_batches_across_settings(tmp_path, capsys):
    first = fake_records(["tube"], ["haptic", "linear"], trials=2)
    second = [{**record, "key": record["key"] + "/override=0badf00d"} for record in first]
    _write_journal(tmp_path / "first", first)
    _write_journal(tmp_path / "second", second)
    assert main([str(tmp_path / "first"), str(tmp_path / "second"), "--across-settings"]) == 0
    output = capsys.readouterr().out
    assert "| all | all | 4 |" in output and "| Cloth Tube | Proposed - Baseline 1 |" in output
    with pytest.raises(SystemExit) as exit_info:
        main([str(tmp_path / "first"), str(tmp_path / "absent")])
    assert exit_info.value.code == 2
    assert "absent" in capsys.readouterr().err.strip().splitlines()[-1]
