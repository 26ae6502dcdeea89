"""The paper's claims held to synthetic protocol records, and `report.py DIR --claims`."""

import json

import pytest
from scipy.stats import binomtest

from diagrams.evaluation.claims import (
    evaluate_claims,
    f_max_property_check,
    f_max_scale_of,
    policy_seed_of,
    setting_claims,
    setting_property_checks,
    setting_rows,
)
from diagrams.evaluation.spec import BatchError
from diagrams.report import main
from tests.diagrams.evaluation.fake_trials import outcome_record

TRIALS = 20
LOW_FRICTION, HIGH_FRICTIONS = 0.2, (0.6, 0.8)


def _cell(task, controller, outcomes, friction=LOW_FRICTION):
    """Records of one cell: `outcomes[k]` is trial k's failure, None for a success."""
    return [
        {**outcome_record(task, controller, index, failure is None), "failure": failure}
        | {"friction": friction, "max_normalized_force": 0.5}
        for index, failure in enumerate(outcomes)
    ]


def _outcomes(successes, failure, trials=TRIALS):
    return [None] * successes + [failure] * (trials - successes)


def _paper_like_table1():
    """Table I cells (task, controller) -> outcomes in which every claim holds."""
    return {
        ("tube", "haptic"): _outcomes(TRIALS, "timeout"),
        ("tube", "linear"): _outcomes(TRIALS, "timeout"),
        ("tube", "penalty"): _outcomes(5, "timeout"),
        ("jacket", "haptic"): _outcomes(TRIALS, "timeout"),
        ("jacket", "linear"): _outcomes(3, "torn"),
        ("jacket", "penalty"): _outcomes(17, "stalled"),
        ("shorts", "haptic"): _outcomes(19, "stalled"),
        ("shorts", "linear"): _outcomes(0, "torn"),
        ("shorts", "penalty"): _outcomes(18, "timeout"),
        ("tshirt", "haptic"): _outcomes(18, "timeout"),
        ("tshirt", "linear"): _outcomes(0, "overforce"),
        ("tshirt", "penalty"): _outcomes(0, "timeout"),
    }


def _paper_like_friction():
    """Friction sweep cells (controller, friction) -> outcomes in which C5 holds above the
    high friction and would fail were the low friction's trials counted too."""
    cells = {
        ("linear", LOW_FRICTION): _outcomes(0, "stalled", trials=10),
        ("haptic", LOW_FRICTION): _outcomes(0, "torn", trials=10),
        ("penalty", LOW_FRICTION): _outcomes(4, "timeout", trials=10),
    }
    for friction in HIGH_FRICTIONS:
        cells[("linear", friction)] = [None] * 2 + ["torn"] * 6 + ["timeout"] * 2
        cells[("haptic", friction)] = [None] * 3 + ["stalled"] * 5 + ["torn"] * 2
        cells[("penalty", friction)] = _outcomes(2, "stalled", trials=10)
    return cells


def _write(directory, records):
    directory.mkdir(parents=True)
    (directory / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def _protocol(root, table1=None, friction=None, *, with_friction=True):
    """Write a protocol directory of the paper-like cells with `table1` and `friction`'s
    cells in their place; no `friction/` without `with_friction`."""
    table1_cells = _paper_like_table1() | (table1 or {})
    _write(
        root / "table1",
        [r for (task, c), outcomes in table1_cells.items() for r in _cell(task, c, outcomes)],
    )
    if with_friction:
        friction_cells = _paper_like_friction() | (friction or {})
        _write(
            root / "friction",
            [
                record
                for (controller, value), outcomes in friction_cells.items()
                for record in _cell("tube", controller, outcomes, friction=value)
            ],
        )
    return root


def _holds(root):
    return {claim["id"]: claim["holds"] for claim in evaluate_claims(root)}


def _claim(root, claim_id):
    return next(claim for claim in evaluate_claims(root) if claim["id"] == claim_id)


def test_every_claim_holds_on_paper_like_records(tmp_path):
    claims = evaluate_claims(_protocol(tmp_path))
    assert [claim["id"] for claim in claims] == ["C1", "C2", "C3", "C4", "C5", "C6"]
    assert all(claim["holds"] is True for claim in claims), [c["reason"] for c in claims]
    assert all(claim["claim"] and "\n" not in claim["reason"] for claim in claims)
    jacket = claims[0]["evidence"]["jacket"]
    assert (jacket["proposed_only"], jacket["baseline_only"]) == (TRIALS - 3, 0)
    assert jacket["p_value"] == pytest.approx(binomtest(TRIALS - 3, TRIALS - 3).pvalue)
    assert f"of {TRIALS}" in claims[0]["reason"]


def test_a_significant_contrast_under_the_wide_margin_fails(tmp_path):
    # 12 of 20 for Baseline 1: 8 discordant pairs, all the proposed controller's, 40 points.
    root = _protocol(tmp_path, {("jacket", "linear"): _outcomes(12, "torn")})
    claim = _claim(root, "C1")
    assert claim["holds"] is False
    jacket = claim["evidence"]["jacket"]
    assert jacket["p_value"] == pytest.approx(binomtest(8, 8).pvalue) and jacket["p_value"] < 0.05
    assert "40 points" in claim["reason"]


@pytest.mark.parametrize("linear_successes, holds", [(10, True), (11, False)])
def test_a_wide_margin_is_at_least_half_the_trials(tmp_path, linear_successes, holds):
    root = _protocol(
        tmp_path,
        {
            ("shorts", "haptic"): _outcomes(TRIALS, "timeout"),
            ("shorts", "linear"): _outcomes(linear_successes, "torn"),
        },
    )
    assert _holds(root)["C2"] is holds


def test_a_wide_margin_without_significance_fails(tmp_path):
    few = {("tshirt", "haptic"): _outcomes(5, "timeout", 5)}
    few[("tshirt", "linear")] = _outcomes(2, "timeout", 5)
    claim = _claim(_protocol(tmp_path, few), "C3")
    assert claim["holds"] is False and "60 points" in claim["reason"]
    assert claim["evidence"]["tshirt"]["p_value"] == pytest.approx(binomtest(3, 3).pvalue)


def test_a_contrast_pairs_only_the_trials_both_controllers_ran(tmp_path):
    root = _protocol(tmp_path, {("jacket", "linear"): _outcomes(1, "torn", trials=8)})
    claim = _claim(root, "C1")
    assert claim["evidence"]["jacket"]["trials"] == 8 and "of 8" in claim["reason"]


def test_baseline_2_succeeding_on_the_tube_or_failing_the_shorts_fails_c4(tmp_path):
    assert (
        _holds(_protocol(tmp_path / "a", {("tube", "penalty"): _outcomes(19, "torn")}))["C4"]
        is False
    )
    shorts = {("shorts", "penalty"): _outcomes(8, "timeout")}
    assert _holds(_protocol(tmp_path / "b", shorts))["C4"] is False
    # Baseline 2 better than the proposed controller on the shorts is not "below" it.
    better = {("shorts", "haptic"): _outcomes(4, "stalled")}
    assert _holds(_protocol(tmp_path / "c", better))["C4"] is True


def test_c5_fails_where_the_proposed_controller_tears_at_high_friction(tmp_path):
    tearing = {("haptic", f): [None] * 4 + ["stalled"] * 3 + ["torn"] * 3 for f in HIGH_FRICTIONS}
    claim = _claim(_protocol(tmp_path / "a", friction=tearing), "C5")
    assert claim["holds"] is False
    assert claim["evidence"]["haptic"]["failures"] == {"stalled": 6, "torn": 6}
    stalling = {
        ("linear", f): [None] * 4 + ["stalled"] * 4 + ["pulled_free"] * 2 for f in HIGH_FRICTIONS
    }
    assert _holds(_protocol(tmp_path / "b", friction=stalling))["C5"] is False


def test_c6_fails_on_one_tear_of_baseline_2_in_either_run(tmp_path):
    torn = {("penalty", HIGH_FRICTIONS[-1]): ["torn"] + [None] * 9}
    claim = _claim(_protocol(tmp_path / "a", friction=torn), "C6")
    assert claim["holds"] is False and claim["evidence"]["friction"]["of_causes"] == 1
    overforce = {("jacket", "penalty"): ["overforce"] + [None] * (TRIALS - 1)}
    assert _holds(_protocol(tmp_path / "b", overforce))["C6"] is False
    # Damage that is no tear: Baseline 2 still never tears.
    pulled = {("jacket", "penalty"): ["pulled_free"] + [None] * (TRIALS - 1)}
    assert _holds(_protocol(tmp_path / "c", pulled))["C6"] is True


def test_without_a_friction_run_c5_and_c6_are_not_measured(tmp_path):
    root = _protocol(tmp_path / "a", with_friction=False)
    claims = {claim["id"]: claim for claim in evaluate_claims(root)}
    assert [claims[i]["holds"] for i in ("C1", "C2", "C3", "C4")] == [True] * 4
    assert claims["C5"]["holds"] is None and claims["C6"]["holds"] is None
    assert "friction/" in claims["C5"]["reason"] and "friction/" in claims["C6"]["reason"]
    # A friction directory whose run has not written a trial yet is no run either.
    (root / "friction").mkdir()
    assert _holds(root)["C5"] is None
    # A tear in Table I decides C6 whatever the friction run holds.
    torn = {("tube", "penalty"): ["torn"] + _outcomes(4, "timeout", TRIALS - 1)}
    assert _holds(_protocol(tmp_path / "b", torn, with_friction=False))["C6"] is False


def test_a_cell_without_records_is_not_measured(tmp_path):
    root = _protocol(tmp_path, {("shorts", "linear"): []})
    claim = _claim(root, "C2")
    assert claim["holds"] is None and "no paired trials" in claim["reason"]


def test_a_directory_without_table1_is_refused(tmp_path):
    with pytest.raises(BatchError, match=str(tmp_path)):
        evaluate_claims(tmp_path)


def _split_output(output):
    """The claims table's rows, the property check table's rows and the JSON list that
    `--claims` prints."""
    start = output.index("\n[")
    tables = [
        [[cell.strip() for cell in line.strip("|").split("|")] for line in table.splitlines()[2:]]
        for table in output[:start].strip().split("\n\n")
    ]
    claims_rows, check_rows, *setting_tables = tables
    assert not setting_tables
    return claims_rows, check_rows, json.loads(output[start:])


def test_the_report_command_prints_the_claims_as_markdown_and_json(tmp_path, capsys):
    root = _protocol(tmp_path, {("jacket", "linear"): _outcomes(12, "torn")}, with_friction=False)
    assert main([str(root), "--claims"]) == 0
    rows, check_rows, claims = _split_output(capsys.readouterr().out)
    assert [row[0] for row in check_rows] == ["Cloth Tube", "Jacket", "Shorts", "T-shirt"]
    assert [row[0] for row in rows] == [claim["id"] for claim in claims]
    words = {True: "yes", False: "no", None: "not measured"}
    assert [row[2] for row in rows] == [words[claim["holds"]] for claim in claims]
    assert [row[3] for row in rows] == [claim["reason"] for claim in claims]
    assert [claim["holds"] for claim in claims] == [False, True, True, True, None, None]


@pytest.mark.parametrize(
    "arguments, named",
    [
        (["first", "second", "--claims"], "--claims"),
        (["first", "--claims", "--across-settings"], "--claims"),
        (["first"], "SECOND"),
        (["absent", "--claims"], "absent"),
    ],
)
def test_the_report_command_refuses_arguments_that_fit_no_mode(tmp_path, capsys, arguments, named):
    with pytest.raises(SystemExit) as exit_info:
        main([str(tmp_path / a) if not a.startswith("--") else a for a in arguments])
    assert exit_info.value.code == 2
    assert named in capsys.readouterr().err.strip().splitlines()[-1]


def test_a_record_without_a_field_the_claims_read_is_refused(tmp_path):
    root = _protocol(tmp_path)
    lines = (root / "friction" / "trials.jsonl").read_text().splitlines()
    stripped = json.loads(lines[2])
    del stripped["friction"]
    lines[2] = json.dumps(stripped)
    (root / "friction" / "trials.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(BatchError, match="trials.jsonl:3 has no friction"):
        evaluate_claims(root)


def test_table1_records_of_two_policy_seeds_are_refused(tmp_path):
    second_seed = [{**record, "policy_seed": 1} for record in _cell("tube", "haptic", [None])]
    root = _protocol(tmp_path)
    with (root / "table1" / "trials.jsonl").open("a") as journal:
        journal.write(json.dumps(second_seed[0]) + "\n")
    with pytest.raises(BatchError, match="several policy seeds"):
        evaluate_claims(root)


def test_the_f_max_property_check_counts_damage_below_f_max_per_task():
    """Two tube tears below F_max of 20 damage events fail the 5% check; a T-shirt whose only
    damage came above F_max holds; a jacket without damage holds with no fraction."""
    forces = {"tube": [0.5, 0.9] + [1.2] * 18, "tshirt": [1.1], "jacket": [0.3]}
    failures = {"tube": "torn", "tshirt": "pulled_free", "jacket": None}
    records = [
        {**record, "max_normalized_force": force}
        for task, task_forces in forces.items()
        for record, force in zip(
            _cell(task, "haptic", [failures[task]] * len(task_forces)), task_forces, strict=True
        )
    ]
    checks = {check["task"]: check for check in f_max_property_check(records)}
    assert checks["tube"]["damage_events"] == 20 and checks["tube"]["below_f_max"] == 2
    assert checks["tube"]["fraction"] == pytest.approx(0.1) and not checks["tube"]["holds"]
    assert checks["tshirt"]["holds"] and checks["tshirt"]["over_f_max"] == 1.0
    assert checks["jacket"]["fraction"] is None and checks["jacket"]["holds"]
    with pytest.raises(BatchError, match="no max_normalized_force"):
        f_max_property_check([{**records[0], "max_normalized_force": None}])


def test_claims_with_a_contrast_short_of_significance_are_written_as_json(tmp_path):
    """scipy's exact p is a numpy float: a contrast that is not significant must still give
    plain JSON values."""
    root = _protocol(tmp_path, {("jacket", "linear"): _outcomes(TRIALS - 2, "torn")})
    claims = evaluate_claims(root)
    assert claims[0]["holds"] is False
    assert json.loads(json.dumps(claims)) == claims


def _seed_records(seed, outcomes):
    """Jacket records of trial indices 0 .. len-1 under policy seed `seed`: `outcomes`
    maps each controller to its failures (None for a success); Baseline 1 has no seed."""
    return [
        {**record, "policy_seed": None if controller == "linear" else seed}
        for controller, failures in outcomes.items()
        for record in _cell("jacket", controller, failures)
    ]


def test_setting_rows_put_table1_over_the_same_trials_beside_each_policy_seed():
    table1 = _seed_records(0, {"haptic": [None] * 20, "linear": ["torn"] * 20})
    seeds = _seed_records(1, {"haptic": ["timeout"] * 4, "linear": ["torn", None, None, None]})
    seeds += _seed_records(2, {"haptic": [None] * 4})
    dut = setting_rows(table1, seeds, policy_seed_of, 0)
    assert [(row["setting"], row["trials"]) for row in dut] == [(0, 4), (1, 4), (2, 4)]
    table1_row, seed1, seed2 = (row["controllers"] for row in dut)
    assert table1_row["haptic"]["successes"] == 4 and table1_row["haptic"]["trials"] == 4
    assert seed1["haptic"]["failures"] == {"timeout": 4}
    # Baseline 1 has no policy: its records of the seeds' batch stand beside every seed.
    assert seed1["linear"] == seed2["linear"]
    assert seed2["linear"]["successes"] == 3 and seed2["linear"]["failures"] == {"torn": 1}
    assert dut[1]["contrasts"]["linear"]["baseline_only"] == 3
    assert dut[2]["contrasts"]["linear"]["proposed_only"] == 1
    assert dut[0]["contrasts"]["penalty"] is None


def test_setting_rows_read_the_f_max_scale_of_a_sweep():
    table1 = _seed_records(0, {"haptic": [None] * 20})
    swept = [
        {**record, "sweep_field": "f_max_scale", "sweep_value": scale}
        for scale, failure in ((0.5, "overforce"), (2, None))
        for record in _seed_records(0, {"haptic": [failure] * 3})
    ]
    dut = setting_rows(table1, swept, f_max_scale_of, 1.0)
    assert [(row["setting"], row["controllers"]["haptic"]["successes"]) for row in dut] == [
        (1.0, 3),
        (0.5, 0),
        (2, 3),
    ]


def test_setting_claims_apply_each_claims_rule_to_the_trials_of_each_setting():
    """C1 holds on Table I's jacket; at scale 2 Baseline 1 succeeds too, so C1 fails there;
    the other claims' tasks are not run, so they are not measured; a Baseline 2 overforce at
    scale 0.5 counts against C6's Table I half there only."""
    table1 = _seed_records(0, {"haptic": [None] * 20, "linear": ["torn"] * 20})
    table1 += _seed_records(0, {"penalty": [None] * 20})
    swept = [
        {**record, "sweep_field": "f_max_scale", "sweep_value": scale}
        for scale, linear, penalty in ((0.5, "torn", "overforce"), (2, None, None))
        for record in _seed_records(
            0, {"haptic": [None] * 20, "linear": [linear] * 20, "penalty": [penalty] * 20}
        )
    ]
    dut = setting_claims(table1, swept, f_max_scale_of, 1.0)
    assert [result["setting"] for result in dut] == [1.0, 0.5, 2]
    holds = [[claim["holds"] for claim in result["claims"]] for result in dut]
    assert holds == [[True, None, None, None], [True, None, None, None], [False, None, None, None]]
    assert [claim["id"] for claim in dut[0]["claims"]] == ["C1", "C2", "C3", "C4"]
    assert [result["penalty_tears"]["of_causes"] for result in dut] == [0, 20, 0]
    assert dut[2]["claims"][0]["evidence"]["jacket"]["baseline"] == 20


def test_setting_property_checks_count_damage_below_each_settings_f_max():
    """A hold letting go at 0.9 of the scaled F_max fails the check at scale 2; at scale 0.5
    the same pull passes the (smaller) F_max, and Table I's trials have no damage."""
    table1 = _seed_records(0, {"haptic": [None] * 10})
    swept = [
        {**record, "sweep_field": "f_max_scale", "sweep_value": scale}
        | {"max_normalized_force": force}
        for scale, force in ((0.5, 1.8), (2, 0.9))
        for record in _seed_records(0, {"haptic": ["pulled_free"] * 2})
    ]
    dut = setting_property_checks(table1, swept, f_max_scale_of, 1.0)
    assert [result["setting"] for result in dut] == [1.0, 0.5, 2]
    checks = [result["checks"][0] for result in dut]
    assert [check["damage_events"] for check in checks] == [0, 2, 2]
    assert [check["below_f_max"] for check in checks] == [0, 0, 2]
    assert [check["holds"] for check in checks] == [True, True, False]
    assert checks[1]["over_f_max"] == 1.0


def test_the_report_command_prints_the_seeds_beside_table1(tmp_path, capsys):
    root = _protocol(tmp_path, with_friction=False)
    seeds = _seed_records(1, {"haptic": [None, "stalled"], "linear": ["torn"] * 2})
    _write(root / "seeds12", seeds)
    assert main([str(root), "--claims"]) == 0
    output = capsys.readouterr().out
    seeds_table = output[: output.index("\n[")].strip().split("\n\n")[2].splitlines()
    assert seeds_table[0].startswith("| Task | Policy seed | Proposed |")
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in seeds_table[2:]]
    assert [row[:4] for row in rows] == [
        ["Jacket", "0", "2 / 2", "2 / 2"],
        ["Jacket", "1", "1 / 2 (1 stalled)", "0 / 2 (2 torn)"],
    ]
    claims_table = output[: output.index("\n[")].strip().split("\n\n")[3].splitlines()
    assert claims_table[0] == "| Policy seed | C1 | C2 | C3 | C4 | Baseline 2 torn/overforce |"
    seed1 = [cell.strip() for cell in claims_table[3].strip("|").split("|")]
    assert seed1[0] == "1" and seed1[1].startswith("no: Jacket 1 / 0 of 2 (1, 0)")
    assert seed1[2:5] == ["not measured: no trials"] * 3
    checks_table = output[: output.index("\n[")].strip().split("\n\n")[4].splitlines()
    assert checks_table[0].startswith("| Policy seed | Task | Trials | Damage events |")
    assert [row.split("|")[1:4] for row in checks_table[2:]] == [
        [" 0 ", " Jacket ", " 6 "],
        [" 1 ", " Jacket ", " 4 "],
    ]
