"""Funnel evaluation: rollouts, the blind reference, the behind-the-wall split, the CLI."""

import json

import numpy as np
import pytest
import yaml

from models.policy import SHIPPED_SEEDS, SpherePolicy, policy_directory, weight_names
from training.evaluate_funnel import ACCEPTANCE, blind_controller, main, run_episodes
from training.funnel_env import WIDE_FUNNEL, FunnelTask, geometry_rows, straight_path_blocked
from training.train import TrainConfig, policy_metadata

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


CHECKS = (
    "zero_input_speed",
    "median_heading_error_deg",
    "rotation_error",
    "success_rate",
    "deep_penetration_rate",
    "behind_wall_success_rate",
    "zero_offset_velocity_into_force",
    "trailing_success_rate",
)


def write_biased_policy(directory):
    """A world-frame policy that drifts along +x whatever it observes: no symmetry at all."""
    metadata = policy_metadata(TrainConfig(frame="world"), wall_seconds=0.0)
    shapes = [(32, 6), (32,), (32, 32), (32,), (3, 32), (3,)]
    arrays = {
        name: np.zeros(shape, np.float32)
        for name, shape in zip(weight_names(2), shapes, strict=True)
    }
    arrays["output_bias"] = np.array([0.8, 0.0, 0.0], np.float32)
    np.savez(directory / "weights.npz", **arrays)
    (directory / "policy.yaml").write_text(yaml.safe_dump(metadata))


def test_acceptance_checks_fail_a_biased_policy(tmp_path, capsys):
    write_biased_policy(tmp_path)
    args = ["--policy", str(tmp_path), "--episodes", "100", "--checks", "--json"]
    assert main(args) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["passed"] is False
    assert set(result["checks"]) == set(CHECKS)
    for name, check in result["checks"].items():
        assert check["threshold"] == ACCEPTANCE[name][1]
        assert check["pass"] is False, name
    assert result["checks"]["zero_input_speed"]["value"] == pytest.approx(0.8)
    # Some of the forces point against +x, and the drift pushes into them.
    assert result["checks"]["zero_offset_velocity_into_force"]["value"] > 0.5


def write_pushing_policy(directory):
    """A canonical policy that heads for its target and, at zero offset, pushes into the force:
    ``u1 = 2 tanh(tanh(offset . e1)) - tanh(tanh(force . e1))``, ``u2 = 0``."""
    metadata = policy_metadata(TrainConfig(), wall_seconds=0.0)
    arrays = {
        "hidden_0_weight": np.zeros((32, 3), np.float32),
        "hidden_0_bias": np.zeros(32, np.float32),
        "hidden_1_weight": np.zeros((32, 32), np.float32),
        "hidden_1_bias": np.zeros(32, np.float32),
        "output_weight": np.zeros((2, 32), np.float32),
        "output_bias": np.zeros(2, np.float32),
    }
    arrays["hidden_0_weight"][0, 0] = arrays["hidden_0_weight"][1, 1] = 1.0
    arrays["hidden_1_weight"][0, 0] = arrays["hidden_1_weight"][1, 1] = 1.0
    arrays["output_weight"][0, :2] = [2.0, -1.0]
    np.savez(directory / "weights.npz", **arrays)
    (directory / "policy.yaml").write_text(yaml.safe_dump(metadata))


def test_zero_offset_checks_fail_a_policy_that_pushes_into_the_force(tmp_path, capsys):
    write_pushing_policy(tmp_path)
    policy = SpherePolicy.load(tmp_path)
    force = np.array([[0.0, 0.0, 0.0, 0.0, 0.3, 0.0]])
    assert policy.act(force)[0, 1] == pytest.approx(-np.tanh(np.tanh(0.3)))  # into the force
    args = ["--policy", str(tmp_path), "--episodes", "100", "--checks", "--json"]
    assert main(args) == 1
    checks = json.loads(capsys.readouterr().out)["checks"]
    # The symmetry checks of issue 11 cannot see it ...
    for name in ("zero_input_speed", "median_heading_error_deg", "rotation_error"):
        assert checks[name]["pass"], name
    # ... the zero-offset ones do: worst at the largest force, and the wall goes deep.
    dut = checks["zero_offset_velocity_into_force"]
    assert dut["pass"] is False
    assert dut["value"] == pytest.approx(np.tanh(np.tanh(1.0)), rel=1e-6)
    assert dut["at_force"] == pytest.approx(1.0)
    assert checks["trailing_success_rate"]["pass"] is False


def test_a_trailing_sphere_that_holds_still_always_goes_deep(capsys):
    directory = policy_directory("haptic_sphere")
    assert main(["--policy", str(directory), "--episodes", "60", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["haptics_blind"]["trailing_success_rate"] == 0.0
    assert result["haptics_blind"]["trailing_mean_yield_ratio"] is None


@pytest.mark.parametrize("seed", SHIPPED_SEEDS["haptic_sphere"])
def test_shipped_haptic_policy_meets_the_funnel_acceptance(seed, capsys):
    directory = policy_directory("haptic_sphere", seed)
    assert main(["--policy", str(directory), "--checks", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert all(check["pass"] for check in result["checks"].values())
    assert result["haptics_blind"]["behind_wall_success_rate"] < 0.5


@pytest.mark.parametrize("seed", SHIPPED_SEEDS["force_penalty"])
def test_shipped_penalty_policy_meets_the_checks_that_apply(seed, capsys):
    directory = policy_directory("force_penalty", seed)
    main(["--policy", str(directory), "--checks", "--json"])
    checks = json.loads(capsys.readouterr().out)["checks"]
    assert checks["behind_wall_success_rate"]["pass"] is None  # required of the proposed only
    for name in (
        "zero_input_speed",
        "median_heading_error_deg",
        "rotation_error",
        "zero_offset_velocity_into_force",
        "trailing_success_rate",
    ):
        assert checks[name]["pass"], name
