"""Fine-tuning on the cloth: the start is the shipped policy, friction is drawn per episode,
and a run checkpoints, resumes and exports a loadable policy."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from stable_baselines3.common.vec_env import DummyVecEnv

from diagrams.dressing_env import DressingEnv
from models.policy import POLICY_FILE, SpherePolicy, policy_directory
from tests.diagrams.fake_trials import fake_trial
from training.finetune_on_cloth import (
    START_POLICY,
    FinetuneConfig,
    RandomFriction,
    build_model,
    evaluate_both,
    load_start_weights,
    main,
)

# A short trial, and an explicit F_max: no probe test per friction.
SHORT = "timing: {settle: 0.2, interpolation: 0.2, control: 0.3}\nf_max: 6.0"


def test_the_actor_starts_as_the_shipped_policy():
    directory = policy_directory(START_POLICY)
    start = SpherePolicy.load(directory)
    config = FinetuneConfig(scenario_text=SHORT, workers=1).resolved(start.metadata)
    env = DummyVecEnv([lambda: DressingEnv(task="tube", scenario_text=SHORT)])
    dut = build_model(config, start, env)
    before = dut.policy.action_net.output.weight.detach().clone()
    load_start_weights(dut, directory)
    assert not torch.equal(before, dut.policy.action_net.output.weight)
    rng = np.random.default_rng(0)
    observations = np.hstack([rng.normal(size=(200, 3)), 0.3 * rng.normal(size=(200, 3))])
    with torch.no_grad():
        mean = dut.policy.action_net(torch.as_tensor(observations, dtype=torch.float32))
    np.testing.assert_allclose(mean.numpy(), start.act(observations), atol=2e-5)
    env.close()


def test_each_episode_draws_its_friction_from_the_sweeps_values_by_the_seed():
    frictions = np.linspace(0.3, 0.6, 7)
    dut = RandomFriction(DressingEnv(task="tube", scenario_text=SHORT), frictions)
    first = [dut.reset(seed=4)[1]["friction"] for _ in range(1)]
    first += [dut.reset()[1]["friction"] for _ in range(5)]
    again = [dut.reset(seed=4)[1]["friction"]] + [dut.reset()[1]["friction"] for _ in range(5)]
    assert first == again
    assert len(set(first)) > 1
    assert set(first) <= set(frictions)


def read_rows(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def test_a_run_checkpoints_resumes_and_exports_the_shipped_format(tmp_path):
    arguments = [
        "--task", "tube", "--scenario_text", SHORT, "--workers", "1",
        "--steps-per-iteration", "48", "--output", str(tmp_path / "policy"),
        "--results", str(tmp_path / "results"), "--no-progress",
    ]  # fmt: skip
    assert main([*arguments, "--iterations", "1"]) == 0
    state = json.loads((tmp_path / "results" / "checkpoint" / "state.json").read_text())
    assert (state["iteration"], state["timesteps"]) == (1, 48)
    assert len(read_rows(tmp_path / "results" / "learning_curve.csv")) == 1
    assert (tmp_path / "results" / "learning_curve.png").is_file()

    # Run again with a larger budget of iterations: it goes on from the checkpoint.
    assert main([*arguments, "--iterations", "2"]) == 0
    rows = read_rows(tmp_path / "results" / "learning_curve.csv")
    assert [(int(r["iteration"]), int(r["timesteps"])) for r in rows] == [(1, 48), (2, 96)]

    exported = SpherePolicy.load(tmp_path / "policy")
    start = SpherePolicy.load(policy_directory(START_POLICY))
    assert exported.frame == start.frame
    metadata = yaml.safe_load((tmp_path / "policy" / POLICY_FILE).read_text())
    assert metadata["name"] == "haptic_sphere_cloth"
    assert metadata["started_from"]["policy"] == START_POLICY
    assert metadata["cloth_finetuning"]["iterations_done"] == 2
    frictions = metadata["cloth_finetuning"]["frictions"]
    assert (len(frictions), min(frictions), max(frictions)) == (26, 0.0, 1.0)
    observations = np.random.default_rng(1).normal(size=(50, 6))
    assert np.all(np.linalg.norm(exported.act(observations), axis=1) <= start.action_bound + 1e-9)


def policy_recording_trial(spec):
    """A fake trial (no cloth) that records which policy its scenario names."""
    return {**fake_trial(spec), "scenario_text": spec.scenario_text}


def test_the_evaluation_runs_sweep_and_table_for_both_policies(tmp_path):
    summaries = evaluate_both(
        FinetuneConfig(),
        tmp_path,
        workers=1,
        trials={"friction": 1, "table1": 1},
        trial_fn=policy_recording_trial,
    )
    assert sorted(Path(out).name for out in summaries) == [
        "friction_haptic_sphere",
        "friction_haptic_sphere_cloth",
        "table1_haptic_sphere",
        "table1_haptic_sphere_cloth",
    ]
    cloth = [
        json.loads(line)
        for line in open(tmp_path / "friction_haptic_sphere_cloth" / "trials.jsonl")
    ]
    assert len(cloth) == 26 and all(
        r["scenario_text"] == "policy: haptic_sphere_cloth" for r in cloth
    )


def test_bad_settings_are_clear_errors(tmp_path):
    with pytest.raises(SystemExit):
        main(["--task", "sock", "--results", str(tmp_path)])
    start = SpherePolicy.load(policy_directory(START_POLICY))
    with pytest.raises(ValueError, match="multiple of workers"):
        FinetuneConfig(steps_per_iteration=51, workers=2).resolved(start.metadata)
