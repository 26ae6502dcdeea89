import pytest

from studies.start_outcomes import main, outcomes_by_start


def _record(index, controller, failure=None):
    return {"trial_index": index, "controller": controller, "success": failure is None,
            "failure": failure}  # fmt: skip


def test_outcomes_are_counted_per_start_and_controller():
    records = [
        _record(0, "haptic"),
        _record(0, "linear"),
        _record(1, "haptic", "punched_through"),
        _record(1, "linear", "punched_through"),
        _record(2, "haptic", "punched_through"),
        _record(9, "haptic", "timeout"),
    ]
    dut = outcomes_by_start(records, {0: "inside", 1: "outside", 2: "outside"})
    assert dut == {
        "inside": {"haptic": {"success": 1}, "linear": {"success": 1}},
        "outside": {"haptic": {"punched_through": 2}, "linear": {"punched_through": 1}},
    }


@pytest.mark.parametrize(
    "task, records, named",
    [
        ("tshirt_m", False, "trials.jsonl"),
        ("tube", True, "not a T-shirt task"),
        ("no_such_task", True, "no_such_task"),
    ],
)
def test_bad_input_is_refused_with_its_reason(tmp_path, capsys, task, records, named):
    if records:
        (tmp_path / "trials.jsonl").write_text("")
    with pytest.raises(SystemExit) as exit_info:
        main([str(tmp_path), "--task", task, "--out", str(tmp_path / "out.json")])
    assert exit_info.value.code == 2
    assert named in capsys.readouterr().err
