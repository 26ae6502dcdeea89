"""Funnel evaluation: rollouts, the blind reference, the behind-the-wall split, the CLI."""

import json

import numpy as np
import pytest

from models.policy import SpherePolicy, policy_directory
from training.evaluate_funnel import blind_controller, evaluate_policy, main, run_episodes
from training.funnel_env import WIDE_FUNNEL, FunnelTask, geometry_rows, straight_path_blocked

TASK = FunnelTask()
Z = np.array([[0.0, 0.0, 1.0]])


def blind_run(start):
    positions = np.atleast_2d(start).astype(np.float64)
    geometry = geometry_rows(WIDE_FUNNEL, 1)
    blocked = straight_path_blocked(positions, Z, geometry, TASK)[0]
    return blocked, run_episodes(blind_controller(TASK), positions, Z, geometry, TASK)


def test_blind_reference_reaches_the_target_on_a_free_path():
    blocked, rollouts = blind_run([0.0, 0.0, 0.45])  # inside the funnel, on its axis
    assert not blocked
    assert rollouts.reached[0] and not rollouts.deep[0]
    assert rollouts.steps[0] == 4  # 0.45 m at 0.1 m per step, within 0.1 m of the target
    assert rollouts.mean_speed == pytest.approx(TASK.action_bound, rel=0.2)


def test_blind_reference_tears_the_wall_from_behind_it():
    blocked, rollouts = blind_run([0.5, 0.0, 0.2])  # outside the cone, facing the outer wall
    assert blocked
    assert rollouts.deep[0] and not rollouts.reached[0]


def test_evaluation_cli_prints_one_json_line(capsys):
    directory = policy_directory("haptic_sphere")
    assert main(["--policy", str(directory), "--episodes", "40", "--seed", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("success_rate", "deep_penetration_rate", "timeout_rate", "mean_steps_to_target"):
        assert key in result
    assert result["success_rate"] + result["deep_penetration_rate"] + result[
        "timeout_rate"
    ] == pytest.approx(1.0)
    assert 0.0 < result["behind_wall_share"] < 1.0
    assert result["haptics_blind"]["behind_wall_success_rate"] < result["behind_wall_success_rate"]
    assert SpherePolicy.load(directory).metadata["time_step"] == TASK.time_step


def test_evaluation_cli_reports_a_bad_policy_directory(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--policy", str(tmp_path), "--json"])
    assert "no policy.yaml" in capsys.readouterr().err


def test_shipped_haptic_policy_meets_the_funnel_acceptance():
    result = evaluate_policy(SpherePolicy.load(policy_directory("haptic_sphere")), 1000, 7)
    assert result["success_rate"] >= 0.99
    assert result["deep_penetration_rate"] <= 0.01
    assert result["behind_wall_success_rate"] >= 0.95
    assert result["haptics_blind"]["behind_wall_success_rate"] < 0.5
