"""The rule that fixes Baseline 2's penalty weight (training/train.py's docstring)."""

import json

from tests.models.test_policy import CANONICAL, write_policy
from training import penalty_sweep
from training.penalty_sweep import choose_weight, main


def row(weight, success, force):
    return {
        "weight": weight,
        "success_rate": success,
        "behind_wall_mean_force": force,
        "force_ratio": force / 0.1,
    }


def test_smallest_weight_that_halves_the_force_and_stays_successful():
    rows = [row(30, 0.96, 0.02), row(1, 0.99, 0.09), row(3, 0.98, 0.05), row(10, 0.97, 0.03)]
    weight, reason = choose_weight(rows, reference_force=0.1)
    assert weight == 3
    assert "smallest" in reason


def test_success_below_the_bar_rules_a_weight_out():
    rows = [row(1, 0.99, 0.09), row(3, 0.90, 0.04), row(10, 0.96, 0.03), row(30, 0.5, 0.0)]
    assert choose_weight(rows, reference_force=0.1)[0] == 10


def test_without_a_halving_weight_the_largest_successful_one_is_taken():
    rows = [row(1, 0.99, 0.09), row(3, 0.97, 0.08), row(10, 0.6, 0.01)]
    weight, reason = choose_weight(rows, reference_force=0.1)
    assert weight == 3
    assert "no weight met both" in reason


def test_no_successful_weight_chooses_none():
    assert choose_weight([row(1, 0.5, 0.0)], reference_force=0.1)[0] is None


FAKE_SCORES = {  # weight: (success, behind-wall mean force)
    1.0: (0.80, 0.30),
    3.0: (0.97, 0.15),
    10.0: (0.96, 0.04),
    30.0: (0.90, 0.01),
}


def fake_scores(success, force):
    return {
        "success_rate": success,
        "behind_wall_success_rate": success,
        "deep_penetration_rate": 1 - success,
        "timeout_rate": 0.0,
        "mean_force": force,
        "behind_wall_mean_force": force,
    }


def test_sweep_cli_trains_each_weight_stops_at_the_choice_and_writes_its_files(
    tmp_path, monkeypatch, capsys
):
    reference = tmp_path / "reference"
    reference.mkdir()
    write_policy(reference, CANONICAL)
    trained = []

    def fake_train(config, directory, progress_bar):
        trained.append(config.task.force_penalty_weight)
        return {"training_wall_seconds": 1.0, **fake_scores(*FAKE_SCORES[trained[-1]])}

    monkeypatch.setattr(penalty_sweep, "train", fake_train)
    monkeypatch.setattr(penalty_sweep, "evaluate_policy", lambda *args: fake_scores(1.0, 0.1))
    argv = ["--weights", "30,1,3,10", "--reference", str(reference), "--output", str(tmp_path)]
    assert main([*argv, "--policies", str(tmp_path / "p"), "--stop-at-choice"]) == 0
    assert trained == [1.0, 3.0, 10.0]  # 10 is the first that halves the force of 0.1
    result = json.loads((tmp_path / "sweep.json").read_text())
    assert result["chosen_weight"] == 10.0 and result["stopped_at_choice"]
    assert (tmp_path / "sweep.csv").read_text().count("\n") == 4
    assert (tmp_path / "sweep.png").stat().st_size > 0
