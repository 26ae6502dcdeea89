"""Training end to end, and the exported numpy policy against the torch network."""

import json

import numpy as np
import pytest
import torch
import yaml

from models.policy import SpherePolicy, clip_velocity
from training.funnel_env import SHALLOW_FUNNEL, WIDE_FUNNEL
from training.train import TrainConfig, build_model, export_policy, main, policy_metadata


def test_exported_numpy_policy_matches_the_torch_network(tmp_path):
    config = TrainConfig(steps_per_iteration=100, num_envs=10, critic_batch_size=100)
    model, _ = build_model(config)
    with torch.no_grad():  # random weights of order one, so the comparison is not trivial
        for parameter in model.policy.parameters():
            parameter.normal_(0.0, 0.5)
    dut = export_policy(model, tmp_path, policy_metadata(config, wall_seconds=0.0))

    observations = np.random.default_rng(0).normal(0.0, 0.5, (500, 6)).astype(np.float32)
    with torch.no_grad():
        mean = model.policy.get_distribution(torch.as_tensor(observations)).distribution.mean
    expected = clip_velocity(mean.numpy().astype(np.float64), config.task.action_bound)
    np.testing.assert_allclose(dut.act(observations), expected, atol=1e-5)
    # sb3's own deterministic action, clipped to the box, then to the ball as the env does.
    sb3_actions, _ = model.predict(observations, deterministic=True)
    np.testing.assert_allclose(dut.act(observations), clip_velocity(sb3_actions, 1.0), atol=1e-5)


def test_train_test_mode_writes_a_loadable_policy(tmp_path, capsys):
    assert main(["--test", "--no-progress", "--output", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["directory"] == str(tmp_path)
    dut = SpherePolicy.load(tmp_path)
    metadata = yaml.safe_load((tmp_path / "policy.yaml").read_text())
    assert metadata["training"]["algorithm"].startswith("TRPO")
    assert metadata["funnel_evaluation"]["success_rate"] == summary["success_rate"]
    assert dut.act(np.zeros((4, 6))).shape == (4, 3)


def test_penalty_variant_trains_baseline_2():
    config = TrainConfig(variant="penalty")
    assert config.task.force_penalty_weight > 0
    assert not config.task.terminate_on_deep_penetration


def test_curriculum_goes_from_shallow_to_wide():
    assert SHALLOW_FUNNEL.interpolate(WIDE_FUNNEL, 0.0) == SHALLOW_FUNNEL
    assert SHALLOW_FUNNEL.interpolate(WIDE_FUNNEL, 2.0) == WIDE_FUNNEL
    middle = SHALLOW_FUNNEL.interpolate(WIDE_FUNNEL, 0.5)
    assert middle.length == pytest.approx((SHALLOW_FUNNEL.length + WIDE_FUNNEL.length) / 2)


def test_bad_config_is_rejected():
    with pytest.raises(ValueError, match="variant"):
        TrainConfig(variant="blind")
    with pytest.raises(ValueError, match="multiple"):
        TrainConfig(num_envs=3)
