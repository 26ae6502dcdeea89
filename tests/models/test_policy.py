"""The policy format: loading, numpy inference in both frames, symmetry by construction,
clear errors, the shipped policies."""

import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from models.policy import (
    FORMAT_VERSION,
    SHIPPED,
    PolicyFormatError,
    SpherePolicy,
    canonical_frame,
    clip_velocity,
    policy_directory,
    weight_names,
)

METADATA = {
    "format_version": FORMAT_VERSION,
    "frame": "world",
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
CANONICAL = {**METADATA, "frame": "canonical"}
SHAPES = {
    "world": [(32, 6), (32,), (32, 32), (32,), (3, 32), (3,)],
    "canonical": [(32, 3), (32,), (32, 32), (32,), (2, 32), (2,)],
}


def write_policy(directory, metadata=METADATA, shapes=None, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    shapes = shapes or SHAPES[metadata["frame"]]
    arrays = {
        name: (scale * rng.normal(size=shape)).astype(np.float32)
        for name, shape in zip(weight_names(2), shapes, strict=True)
    }
    np.savez(directory / "weights.npz", **arrays)
    (directory / "policy.yaml").write_text(yaml.safe_dump(metadata))
    return arrays


def random_observations(rng, n=400):
    """Generic observations and every degenerate case, some only near it."""
    observations = rng.normal(size=(n, 6))
    k = n // 8
    observations[:k, :3] = 0.0  # zero offset (a trailing sensor)
    observations[k : 2 * k, 3:] = 0.0  # free space
    parallel = observations[2 * k : 3 * k, :3] * rng.normal(size=(k, 1))
    observations[2 * k : 3 * k, 3:] = parallel  # force along the offset, either sign
    observations[3 * k : 4 * k, 3:] = parallel + 1e-7 * rng.normal(size=(k, 3))  # nearly
    observations[4 * k : 4 * k + 5] = 0.0
    observations[4 * k + 5 : 5 * k, :3] = 1e-8 * rng.normal(size=(k - 5, 3))  # nearly zero
    return observations


def random_canonical_policy(tmp_path, seed):
    directory = tmp_path / f"policy_{seed}"
    directory.mkdir()
    write_policy(directory, CANONICAL, seed=seed, scale=1.5)
    return SpherePolicy.load(directory)


def test_world_act_is_the_clipped_mlp(tmp_path):
    arrays = write_policy(tmp_path)
    dut = SpherePolicy.load(tmp_path)
    observations = np.random.default_rng(1).normal(size=(50, 6))
    hidden = np.tanh(observations @ arrays["hidden_0_weight"].T + arrays["hidden_0_bias"])
    hidden = np.tanh(hidden @ arrays["hidden_1_weight"].T + arrays["hidden_1_bias"])
    raw = hidden @ arrays["output_weight"].T + arrays["output_bias"]
    np.testing.assert_allclose(dut.act(observations), clip_velocity(raw, 1.0), rtol=1e-6)
    assert np.all(np.linalg.norm(dut.act(observations), axis=1) <= 1.0 + 1e-12)
    assert (dut.action_bound, dut.time_step, dut.sphere_radius) == (1.0, 0.1, 0.2)


@pytest.mark.parametrize("seed", range(4))
def test_canonical_policy_is_equivariant_for_any_weights(tmp_path, seed):
    dut = random_canonical_policy(tmp_path, seed)
    rng = np.random.default_rng(10 + seed)
    observations = random_observations(rng)
    velocities = dut.act(observations)
    assert np.abs(velocities).max() > 0.1, "random weights must give a nontrivial field"
    rotations = Rotation.random(20, random_state=seed).as_matrix()
    reflections = rotations * np.array([1.0, 1.0, -1.0])  # det -1: a mirror too
    for matrix in [*rotations, *reflections]:
        rotated = np.hstack([observations[:, :3] @ matrix.T, observations[:, 3:] @ matrix.T])
        np.testing.assert_allclose(dut.act(rotated), velocities @ matrix.T, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_canonical_policy_is_exactly_still_at_zero_input(tmp_path, seed):
    dut = random_canonical_policy(tmp_path, seed)
    assert np.linalg.norm(dut.network(np.zeros((1, 3)))) > 0.1, "the bare MLP is not zero"
    np.testing.assert_array_equal(dut.act(np.zeros((3, 6))), 0.0)


def test_canonical_degenerate_cases_move_along_the_only_defined_axis(tmp_path):
    dut = random_canonical_policy(tmp_path, 0)
    rng = np.random.default_rng(3)
    offsets, forces = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    cases = {
        "zero offset": (np.zeros_like(forces), forces, forces),
        "zero force": (offsets, np.zeros_like(offsets), offsets),
        "force along the offset": (offsets, -0.3 * offsets, offsets),
    }
    for name, (offset, force, axis) in cases.items():
        velocities = dut.act(np.hstack([offset, force]))
        assert np.linalg.norm(velocities, axis=1).min() > 1e-6, name
        np.testing.assert_allclose(np.cross(velocities, axis), 0.0, atol=1e-12, err_msg=name)


def test_canonical_velocity_stays_in_the_plane_of_offset_and_force(tmp_path):
    dut = random_canonical_policy(tmp_path, 1)
    observations = np.random.default_rng(4).normal(size=(100, 6))
    normals = np.cross(observations[:, :3], observations[:, 3:])
    np.testing.assert_allclose(np.einsum("ij,ij->i", dut.act(observations), normals), 0, atol=1e-12)


def test_canonical_velocity_is_continuous_as_the_force_turns_parallel(tmp_path):
    dut = random_canonical_policy(tmp_path, 2)
    offset, across = np.array([0.3, -0.2, 0.5]), np.array([0.0, 0.5, 0.2])
    parallel = np.hstack([offset, 0.4 * offset])
    near = np.hstack([offset, 0.4 * offset + 1e-7 * across])
    np.testing.assert_allclose(dut.act(near[None]), dut.act(parallel[None]), atol=1e-5)


def test_canonical_frame_is_orthonormal_with_the_force_in_the_first_quadrant():
    observations = np.random.default_rng(5).normal(size=(200, 6))
    inputs, e1, e2 = canonical_frame(observations)
    np.testing.assert_allclose(np.einsum("ij,ij->i", e1, e2), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(e1, axis=1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(e2, axis=1), 1.0)
    np.testing.assert_allclose(inputs[:, 0], np.linalg.norm(observations[:, :3], axis=1))
    np.testing.assert_allclose(
        np.hypot(inputs[:, 1], inputs[:, 2]), np.linalg.norm(observations[:, 3:], axis=1)
    )
    assert np.all(inputs[:, 2] >= 0)


def test_unknown_or_missing_frame_is_refused(tmp_path):
    write_policy(tmp_path, metadata={**METADATA, "frame": "polar"}, shapes=SHAPES["world"])
    with pytest.raises(PolicyFormatError, match="unknown frame 'polar'"):
        SpherePolicy.load(tmp_path)
    metadata = {key: value for key, value in METADATA.items() if key != "frame"}
    write_policy(tmp_path, metadata=metadata, shapes=SHAPES["world"])
    with pytest.raises(PolicyFormatError, match="unknown frame None"):
        SpherePolicy.load(tmp_path)


def test_weights_of_the_other_frame_are_refused(tmp_path):
    write_policy(tmp_path, metadata=CANONICAL, shapes=SHAPES["world"])
    with pytest.raises(PolicyFormatError, match="frame canonical"):
        SpherePolicy.load(tmp_path)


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


def test_policy_directory_takes_plain_names_and_seeds_only():
    assert policy_directory("haptic_sphere").parts[-3:] == ("policies", "haptic_sphere", "seed_0")
    assert policy_directory("haptic_sphere", 2).name == "seed_2"
    with pytest.raises(PolicyFormatError, match="plain"):
        policy_directory("../secrets")
    with pytest.raises(PolicyFormatError, match="seed"):
        policy_directory("haptic_sphere", -1)


def test_a_directory_of_seeds_loads_seed_0(tmp_path):
    (tmp_path / "seed_0").mkdir()
    write_policy(tmp_path / "seed_0", CANONICAL)
    assert SpherePolicy.load(tmp_path).metadata == SpherePolicy.load(tmp_path / "seed_0").metadata


@pytest.mark.parametrize(("name", "seed"), SHIPPED)
def test_shipped_policies_load_and_record_their_funnel_score(name, seed):
    dut = SpherePolicy.load(policy_directory(name, seed))
    assert dut.metadata["name"] == name
    assert dut.metadata["frame"] == "canonical"
    assert dut.metadata["training"]["seed"] == seed
    assert (
        dut.metadata["training"]["iterations"] * dut.metadata["training"]["steps_per_iteration"]
        == 2_000_000
    )
    assert 0.0 <= dut.metadata["funnel_evaluation"]["success_rate"] <= 1.0
    speeds = np.linalg.norm(dut.act(np.random.default_rng(2).normal(size=(100, 6))), axis=1)
    assert np.all(speeds <= dut.action_bound + 1e-12)
    assert not (policy_directory(name).parent / "policy.yaml").exists(), "one copy per seed"


def test_loader_does_not_import_torch():
    code = "import sys, models.policy; sys.exit('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
