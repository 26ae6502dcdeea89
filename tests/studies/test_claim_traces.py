"""Which trials the claim traces pick: those whose result goes against the paper."""

import json

from studies.claim_traces import (
    _earlier_trace,
    against_the_paper,
    final_motion,
    picture_fragment,
    trace_trial,
)


def _record(task, controller, index, failure=None, friction=0.2):
    return {
        "task": task,
        "controller": controller,
        "trial_index": index,
        "success": failure is None,
        "failure": failure,
        "friction": friction,
    }


def _indices(cells):
    return {cell: [record["trial_index"] for record in records] for cell, records in cells.items()}


def test_a_wide_margin_claim_picks_proposed_failures_and_baseline_1_successes():
    table1 = [
        _record("jacket", "haptic", 0),
        _record("jacket", "haptic", 1, "timeout"),
        _record("jacket", "linear", 0),
        _record("jacket", "linear", 1, "torn"),
        _record("shorts", "haptic", 2, "timeout"),
    ]
    assert _indices(against_the_paper("C1", table1, None)) == {
        "jacket/haptic": [1],
        "jacket/linear": [0],
    }


def test_the_high_friction_claim_looks_above_half_friction_only_highest_first():
    friction = [
        _record("tube", "linear", 0, "stalled", friction=0.2),
        _record("tube", "linear", 1, "stalled", friction=0.6),
        _record("tube", "linear", 2, "torn", friction=0.6),
        _record("tube", "linear", 3, None, friction=0.9),
        _record("tube", "haptic", 3, "torn", friction=0.8),
        _record("tube", "haptic", 4, "stalled", friction=0.8),
        _record("tube", "haptic", 5, None, friction=0.6),
        _record("tube", "haptic", 6, "timeout", friction=1.0),
    ]
    assert _indices(against_the_paper("C5", [], friction)) == {
        "tube/linear": [3, 1],
        "tube/haptic": [3, 5],
    }
    assert against_the_paper("C5", [], None) == {}


def test_the_never_tears_claim_picks_baseline_2_tears_from_both_runs():
    table1 = [_record("tshirt", "penalty", 0, "torn"), _record("tshirt", "penalty", 1, "timeout")]
    friction = [_record("tube", "penalty", 5, "overforce", friction=0.4)]
    assert _indices(against_the_paper("C6", table1, friction)) == {
        "tshirt/penalty": [0],
        "tube/penalty": [5],
    }


def test_the_picture_looks_at_the_hand_at_the_last_moment_unless_told_otherwise():
    record = {"sim_seconds": 11.74}
    rows = [
        {"hand_x": "9", "hand_y": "9", "hand_z": "9"},
        {"hand_x": "-0.2", "hand_y": "0.2", "hand_z": "-0.8"},
    ]
    fragment = picture_fragment(record, rows, None)
    assert fragment.startswith("t=11.720&camera=")
    assert fragment.endswith("&target=-0.200,0.200,-0.800")
    assert picture_fragment(record, rows, "camera=1,1,1&target=0,0,0") == (
        "t=11.720&camera=1,1,1&target=0,0,0"
    )


def test_a_trial_traced_and_pictured_before_is_not_rerun(tmp_path):
    record = {**_record("jacket", "haptic", 1, "timeout"), "key": "k1", "sim_seconds": 14.0}
    (tmp_path / "trace.json").write_text(json.dumps({"record": record, "reproduced": True}))
    (tmp_path / "trace.csv").write_text(
        "time,phase,hand_x,hand_y,hand_z,hand_force\n"
        "13.99,control,0.1,0.2,0.29,0.0\n14.0,control,0.1,0.2,0.3,0.0\n"
    )
    (tmp_path / "moment.png").write_bytes(b"png")
    rows = [{"hand_x": "0.1", "hand_y": "0.2", "hand_z": "0.3"}]
    (tmp_path / "moment.txt").write_text(picture_fragment(record, rows, None))
    entry = trace_trial(record, tmp_path, picture=True, camera=None)
    assert entry["reproduced"] is True
    assert entry["picture"] == "moment.png"
    assert entry["outcome"] == "timeout"
    assert _earlier_trace({**record, "key": "k2"}, tmp_path) is None


def _rows(positions, force=0.0, start=10.0):
    return [
        {"time": str(start + 0.01 * k), "phase": "control", "hand_x": str(x), "hand_y": "0",
         "hand_z": "0", "hand_force": str(force)}
        for k, x in enumerate(positions)
    ]  # fmt: skip


def test_the_final_motion_tells_oscillation_from_standing_and_moving():
    settling = [{**row, "phase": "settle"} for row in _rows([5.0, -5.0], start=0.0)]
    oscillating = final_motion(settling + _rows([0.0, 0.01] * 200, force=0.02))
    assert oscillating["reversals"] > 0.9
    assert oscillating["net"] <= 0.01
    assert oscillating["travelled"] > 2.9
    assert abs(oscillating["hand_force"] - 0.02) < 1e-12
    standing = final_motion(_rows([0.0] * 400))
    assert standing["travelled"] == 0.0 and standing["reversals"] == 0.0
    moving = final_motion(_rows([0.001 * k for k in range(400)]))
    assert moving["reversals"] == 0.0
    assert abs(moving["net"] - moving["travelled"]) < 1e-9
    assert abs(moving["net"] - 0.3) < 1e-9


def test_a_trial_that_ended_before_control_has_no_final_motion():
    interpolating = [{**row, "phase": "interpolation"} for row in _rows([0.0, 0.01], start=2.0)]
    assert final_motion(interpolating) is None
