from studies.start_outcomes import outcomes_by_start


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
