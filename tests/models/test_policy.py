"""The policy format: loading, numpy inference, clear errors, the shipped policies."""

import subprocess
import sys

import numpy as np
import pytest
import yaml

from models.policy import (
    FORMAT_VERSION,
    SHIPPED_POLICIES,
    PolicyFormatError,
    SpherePolicy,
    clip_velocity,
    policy_directory,
    weight_names,
)

METADATA = {
    "format_version": FORMAT_VERSION,
    "weights": "weights.npz",
    "architecture": {
        "observation_size": 6,
        "hidden_sizes": [32, 32],
        "activation": "tanh",
        "action_size": 3,
    },
    "action_bound": 1.0,
    "time_step": 0.1,
    "sphere_radius": 0.2,
}
SHAPES = [(32, 6), (32,), (32, 32), (32,), (3, 32), (3,)]


def write_policy(directory, metadata=METADATA, shapes=SHAPES):
    rng = np.random.default_rng(0)
    arrays = {
        name: rng.normal(size=shape).astype(np.float32)
        for name, shape in zip(weight_names(2), shapes, strict=True)
    }
    np.savez(directory / "weights.npz", **arrays)
    (directory / "policy.yaml").write_text(yaml.safe_dump(metadata))
    return arrays


def test_act_is_the_clipped_mlp(tmp_path):
    arrays = write_policy(tmp_path)
    dut = SpherePolicy.load(tmp_path)
    observations = np.random.default_rng(1).normal(size=(50, 6))
    hidden = np.tanh(observations @ arrays["hidden_0_weight"].T + arrays["hidden_0_bias"])
    hidden = np.tanh(hidden @ arrays["hidden_1_weight"].T + arrays["hidden_1_bias"])
    raw = hidden @ arrays["output_weight"].T + arrays["output_bias"]
    np.testing.assert_allclose(dut.act(observations), clip_velocity(raw, 1.0), rtol=1e-6)
    assert np.all(np.linalg.norm(dut.act(observations), axis=1) <= 1.0 + 1e-12)
    assert (dut.action_bound, dut.time_step, dut.sphere_radius) == (1.0, 0.1, 0.2)


def test_clip_velocity_keeps_short_velocities_and_bounds_long_ones():
    short = np.array([[0.1, -0.2, 0.3]])
    np.testing.assert_array_equal(clip_velocity(short, 1.0), short)
    clipped = clip_velocity(np.array([[5.0, 5.0, 0.0]]), 0.5)
    np.testing.assert_allclose(clipped, [[0.5 / np.sqrt(2), 0.5 / np.sqrt(2), 0.0]])


def test_act_rejects_wrong_observation_shape(tmp_path):
    write_policy(tmp_path)
    with pytest.raises(ValueError, match="shape"):
        SpherePolicy.load(tmp_path).act(np.zeros(6))


def test_missing_yaml_is_a_format_error(tmp_path):
    with pytest.raises(PolicyFormatError, match="no policy.yaml"):
        SpherePolicy.load(tmp_path / "nowhere")


def test_missing_weights_is_a_format_error(tmp_path):
    write_policy(tmp_path)
    (tmp_path / "weights.npz").unlink()
    with pytest.raises(PolicyFormatError, match="not found"):
        SpherePolicy.load(tmp_path)


def test_wrong_shapes_are_a_format_error(tmp_path):
    write_policy(tmp_path, shapes=[(32, 5), (32,), (32, 32), (32,), (3, 32), (3,)])
    with pytest.raises(PolicyFormatError, match="hidden_0_weight"):
        SpherePolicy.load(tmp_path)


def test_unknown_format_version_is_a_format_error(tmp_path):
    write_policy(tmp_path, metadata={**METADATA, "format_version": 99})
    with pytest.raises(PolicyFormatError, match="format_version 99"):
        SpherePolicy.load(tmp_path)


def test_missing_entry_and_unknown_activation_are_format_errors(tmp_path):
    write_policy(tmp_path, metadata={k: v for k, v in METADATA.items() if k != "time_step"})
    with pytest.raises(PolicyFormatError, match="time_step"):
        SpherePolicy.load(tmp_path)
    architecture = {**METADATA["architecture"], "activation": "relu"}
    write_policy(tmp_path, metadata={**METADATA, "architecture": architecture})
    with pytest.raises(PolicyFormatError, match="activation"):
        SpherePolicy.load(tmp_path)


def test_weights_with_pickled_objects_are_refused(tmp_path):
    write_policy(tmp_path)
    np.savez(tmp_path / "weights.npz", hidden_0_weight=np.array([object()], dtype=object))
    with pytest.raises(PolicyFormatError, match="cannot read"):
        SpherePolicy.load(tmp_path)


def test_policy_directory_takes_plain_names_only():
    assert policy_directory("haptic_sphere").parts[-2:] == ("policies", "haptic_sphere")
    with pytest.raises(PolicyFormatError, match="plain"):
        policy_directory("../secrets")


@pytest.mark.parametrize("name", SHIPPED_POLICIES)
def test_shipped_policies_load_and_record_their_funnel_score(name):
    dut = SpherePolicy.load(policy_directory(name))
    assert dut.metadata["name"] == name
    assert (
        dut.metadata["training"]["iterations"] * dut.metadata["training"]["steps_per_iteration"]
        == 2_000_000
    )
    assert 0.0 <= dut.metadata["funnel_evaluation"]["success_rate"] <= 1.0
    speeds = np.linalg.norm(dut.act(np.random.default_rng(2).normal(size=(100, 6))), axis=1)
    assert np.all(speeds <= dut.action_bound + 1e-12)


def test_loader_does_not_import_torch():
    code = "import sys, models.policy; sys.exit('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
