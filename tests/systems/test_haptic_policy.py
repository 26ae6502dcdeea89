"""The sphere-policy controller (one batched call) and the linear baseline."""

import numpy as np
import pytest

from systems.haptic_policy import (
    HapticSpherePolicy,
    LinearController,
    clamp_to_unit_magnitude,
)

POLICY_NAME = "haptic_sphere"


class RecordingPolicy:
    """A torch-free stand-in: a fixed linear map, recording every batch it is given."""

    def __init__(self):
        self.calls = []
        self.weights = np.random.default_rng(0).normal(size=(6, 3))

    def act(self, observations):
        self.calls.append(np.array(observations))
        return np.tanh(observations @ self.weights)


def fix_inputs(dut, context, positions, forces, target):
    dut.get_sensor_positions_input_port().FixValue(context, positions.ravel())
    dut.get_haptic_forces_input_port().FixValue(context, forces.ravel())
    dut.get_leading_target_input_port().FixValue(context, target)


def sample_inputs(num_sensors=5):
    rng = np.random.default_rng(4)
    positions = rng.uniform(-0.3, 0.3, (num_sensors, 3))
    forces = rng.normal(0.0, 1.0, (num_sensors, 3))  # some magnitudes above 1
    return positions, forces, np.array([0.1, 0.5, -0.2])


def test_clamp_to_unit_magnitude():
    vectors = np.array([[0.3, 0.0, 0.0], [3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(
        clamp_to_unit_magnitude(vectors), [[0.3, 0, 0], [0.6, 0.8, 0], [0, 0, 0]]
    )


def test_one_batched_call_with_the_paper_observation_rows():
    positions, forces, target = sample_inputs()
    policy, length_scale = RecordingPolicy(), 0.25
    dut = HapticSpherePolicy(policy, len(positions), length_scale)
    context = dut.CreateDefaultContext()
    fix_inputs(dut, context, positions, forces, target)
    velocities = dut.get_sensor_velocities_output_port().Eval(context).reshape(-1, 3)
    assert len(policy.calls) == 1
    observations = policy.calls[0]
    assert observations.shape == (len(positions), 6)
    np.testing.assert_allclose(observations[0, :3], (target - positions[0]) / length_scale)
    assert not observations[1:, :3].any(), "trailing sensors target their own positions"
    np.testing.assert_allclose(observations[:, 3:], clamp_to_unit_magnitude(forces))
    np.testing.assert_allclose(velocities, length_scale * policy.act(observations))


def test_equals_the_shipped_policy_row_by_row():
    policy_module = pytest.importorskip("models.policy", reason="models/policy.py not there yet")
    directory = policy_module.policy_directory(POLICY_NAME)
    if not directory.is_dir():
        pytest.skip(f"no shipped policy at {directory} yet")
    policy = policy_module.SpherePolicy.load(directory)
    positions, forces, target = sample_inputs(num_sensors=8)
    length_scale = 0.2
    dut = HapticSpherePolicy(policy, len(positions), length_scale)
    context = dut.CreateDefaultContext()
    fix_inputs(dut, context, positions, forces, target)
    velocities = dut.get_sensor_velocities_output_port().Eval(context).reshape(-1, 3)
    clamped = clamp_to_unit_magnitude(forces)
    for i in range(len(positions)):
        goal = target if i == 0 else positions[i]
        row = np.concatenate([(goal - positions[i]) / length_scale, clamped[i]])
        expected = length_scale * policy.act(row[None, :])[0]
        np.testing.assert_allclose(velocities[i], expected, rtol=1e-10, atol=1e-12)


def test_linear_controller_moves_the_leader_only_without_overshoot():
    positions, _, target = sample_inputs()
    speed, time_step = 0.2, 0.01
    dut = LinearController(len(positions), speed, time_step)
    context = dut.CreateDefaultContext()
    dut.get_sensor_positions_input_port().FixValue(context, positions.ravel())
    dut.get_leading_target_input_port().FixValue(context, target)
    velocities = dut.get_sensor_velocities_output_port().Eval(context).reshape(-1, 3)
    offset = target - positions[0]
    np.testing.assert_allclose(velocities[0], speed * offset / np.linalg.norm(offset))
    assert not velocities[1:].any()
    near = target - 0.1 * speed * time_step * offset / np.linalg.norm(offset)
    positions[0] = near
    dut.get_sensor_positions_input_port().FixValue(context, positions.ravel())
    velocities = dut.get_sensor_velocities_output_port().Eval(context).reshape(-1, 3)
    np.testing.assert_allclose(positions[0] + time_step * velocities[0], target, atol=1e-15)


def test_wrong_policy_output_shape_is_reported():
    class Broken:
        def act(self, observations):
            return np.zeros((1, 3))

    positions, forces, target = sample_inputs()
    dut = HapticSpherePolicy(Broken(), len(positions), 0.2)
    context = dut.CreateDefaultContext()
    fix_inputs(dut, context, positions, forces, target)
    with pytest.raises(ValueError, match="policy.act returned shape"):
        dut.get_sensor_velocities_output_port().Eval(context)
