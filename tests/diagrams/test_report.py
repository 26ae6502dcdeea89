"""Reports of a batch: the Wilson interval, Table I markdown, the friction sweep."""

import json
import math

import numpy as np
import pytest

from diagrams.batch import make_specs, parse_frictions, run_guarded
from diagrams.report import (
    PAPER_TABLE1,
    SUMMARY_FILE,
    TABLE_FILE,
    contrasts_markdown,
    paired_contrasts,
    replication_markdown,
    summarize_cell,
    wilson_interval,
    write_reports,
)
from tests.diagrams.fake_trials import fake_trial


def fake_records(tasks, controllers, trials, frictions=(None,)):
    """Records of fake trials run in this process (no workers)."""
    specs = make_specs(tasks, controllers, trials, seed=0, frictions=frictions)
    return [run_guarded(fake_trial, spec) for spec in specs]


def test_wilson_interval_matches_hand_computation():
    z = 1.959963984540054  # two-sided 95% quantile of the standard normal
    # 8 of 10: centre (0.8 + z^2 / 20) / (1 + z^2 / 10), half width
    # z sqrt(0.016 + z^2 / 400) / (1 + z^2 / 10).
    centre = (0.8 + z * z / 20) / (1 + z * z / 10)
    half = z * np.sqrt(0.016 + z * z / 400) / (1 + z * z / 10)
    assert wilson_interval(8, 10) == pytest.approx((centre - half, centre + half))
    # No success: [0, z^2 / (n + z^2)]; all successes: [n / (n + z^2), 1].
    assert wilson_interval(0, 10) == pytest.approx((0.0, z**2 / (10 + z**2)))
    assert wilson_interval(100, 100) == pytest.approx((100 / (100 + z**2), 1.0))
    # A wider confidence gives a wider interval.
    low90, high90 = wilson_interval(8, 10, confidence=0.9)
    assert centre - half < low90 and high90 < centre + half
    for successes in range(0, 26):
        low, high = wilson_interval(successes, 25)
        assert 0 <= low <= successes / 25 <= high <= 1
    for bad in ((1, 0), (-1, 5), (6, 5)):
        with pytest.raises(ValueError, match="successes"):
            wilson_interval(*bad)


def test_cell_counts_failures_and_times_only_successes():
    records = fake_records(["tube"], ["linear"], trials=20)
    dut = summarize_cell(records)
    successes = [r for r in records if r["success"]]
    assert dut["trials"] == 20 and dut["successes"] == len(successes)
    assert sum(dut["failures"].values()) == 20 - len(successes)
    mean = sum(r["time_to_completion"] for r in successes) / len(successes)
    assert math.isclose(dut["time_to_completion_mean"], mean)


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


def test_friction_sweep_report_plots_and_tabulates(tmp_path):
    frictions = parse_frictions("0:1:6")
    records = fake_records(["tube"], ["haptic", "linear", "penalty"], 5, frictions)
    summary = write_reports(records, tmp_path, sweep=True, config={"seed": 0})
    assert summary["mode"] == "friction_sweep" and len(summary["cells"]) == 18
    png = tmp_path / summary["plots"][0]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    table = (tmp_path / TABLE_FILE).read_text()
    assert f"]({png.name})" in table
    for friction in frictions:
        assert f"\n| {friction:g} |" in table


def test_cells_report_median_and_p95_of_force_and_strain():
    records = fake_records(["tube"], ["haptic"], trials=20)
    for index, record in enumerate(records):
        record.update(max_normalized_force=index / 19, max_edge_strain=0.1 * index, f_max=2.0)
    dut = summarize_cell(records)
    assert dut["max_normalized_force_median"] == pytest.approx(0.5)
    assert dut["max_normalized_force_p95"] == pytest.approx(0.95)
    assert dut["max_force_newtons_p95"] == pytest.approx(1.9)
    assert dut["max_edge_strain_median"] == pytest.approx(0.95)
    assert dut["max_edge_strain_p95"] == pytest.approx(0.1 * 19 * 0.95)
    assert dut["max_normalized_force_median"] <= dut["max_normalized_force_p95"]


def test_stalled_is_its_own_failure_cause(tmp_path):
    records = fake_records(["tube"], ["haptic"], trials=6)
    for record, cause in zip(records, ["stalled", "stalled", "timeout", "torn"], strict=False):
        record.update(success=False, time_to_completion=None, failure=cause)
    dut = summarize_cell(records)
    assert dut["failures"]["stalled"] == 2 and dut["failures"]["timeout"] == 1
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


def test_a_replication_counts_flips_label_changes_and_identical_trials():
    first = fake_records(["tube", "jacket"], ["haptic", "linear"], trials=3)
    second = [dict(record) for record in first]
    flipped = next(r for r in second if r["task"] == "jacket" and r["controller"] == "linear")
    flipped.update(success=not flipped["success"], failure=None if flipped["failure"] else "torn")
    flipped["max_normalized_force"] += 0.5
    only_in_second = {**second[0], "key": "only/in/the/second"}
    table = replication_markdown(first, [*second, only_in_second]).splitlines()
    rows = {
        tuple(cells[:2]): cells[2:]
        for cells in ([cell.strip() for cell in line.strip("|").split("|")] for line in table[2:])
    }
    assert list(rows) == [
        ("Cloth Tube", "Proposed"),
        ("Cloth Tube", "Baseline 1"),
        ("Jacket", "Proposed"),
        ("Jacket", "Baseline 1"),
        ("all", "all"),
    ]
    trials, successes, successes_again, flips, labels, identical = map(
        int, rows[("Jacket", "Baseline 1")]
    )
    assert (trials, flips, labels, identical) == (3, 1, 1, 2)
    assert abs(successes - successes_again) == 1
    assert [int(value) for value in rows[("all", "all")]][3:] == [1, 1, 11]


def test_across_settings_pairs_the_same_trials_run_with_an_override():
    first = fake_records(["tube"], ["haptic"], trials=3)
    second = [{**record, "key": record["key"] + "/override=0badf00d"} for record in first]
    assert "| all | all | 0 |" in replication_markdown(first, second)
    table = replication_markdown(first, second, across_settings=True)
    assert "| all | all | 3 | " in table


def _outcome(task, controller, index, success):
    return {
        "task": task,
        "controller": controller,
        "trial_index": index,
        "seed": 1000 + index,
        "policy_seed": None if controller == "linear" else 0,
        "success": success,
    }


def test_paired_contrasts_count_discordant_pairs_and_mcnemar_p():
    # Trials 0-4: only the proposed controller succeeds; 5-6: both; 7: only Baseline 1;
    # trial 8 ran only with the proposed controller, so it is not paired.
    proposed = [_outcome("jacket", "haptic", k, k <= 6) for k in range(9)]
    linear = [_outcome("jacket", "linear", k, k in (5, 6, 7)) for k in range(8)]
    dut = paired_contrasts(proposed + linear, "linear", task="jacket")
    assert dut["trials"] == 8
    assert (dut["proposed"], dut["baseline"]) == (7, 3)
    assert (dut["proposed_only"], dut["baseline_only"]) == (5, 1)
    # Two-sided exact binomial test of 5 of 6 at 1/2: 2 (1 + 6) / 64.
    assert dut["p_value"] == pytest.approx(14 / 64)
    assert paired_contrasts(proposed + linear, "penalty", task="jacket") is None
    same = [_outcome("tube", c, k, True) for c in ("haptic", "linear") for k in range(3)]
    assert paired_contrasts(same, "linear", task="tube")["p_value"] == 1.0
    with pytest.raises(ValueError, match="several policy seeds"):
        paired_contrasts([*proposed, {**proposed[0], "policy_seed": 1}], "linear", task="jacket")
    table = contrasts_markdown({"a": proposed + linear, "b": same})
    assert "| Jacket | Proposed - Baseline 1 | 7 / 3 of 8 (5, 1), p = 0.219 | - |" in table
    assert "| Cloth Tube | Proposed - Baseline 1 | - | 3 / 3 of 3 (0, 0), p = 1 |" in table
