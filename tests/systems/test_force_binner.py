"""Eq. 2-3: contact forces binned into the nearest sensor, divided by F_max."""

import numpy as np
import pytest

from systems.force_binner import ContactForceBinner, HapticSensorModel, bin_contact_forces


def random_cloth(rng, num_vertices=200, num_sensors=7, loaded_fraction=0.3):
    vertices = rng.uniform(-0.5, 0.5, (num_vertices, 3))
    forces = rng.normal(0.0, 2.0, (num_vertices, 3))
    forces[rng.random(num_vertices) > loaded_fraction] = 0.0
    sensors = rng.uniform(-0.5, 0.5, (num_sensors, 3))
    return vertices, forces, sensors


def test_total_force_is_kept_across_bins():
    rng = np.random.default_rng(0)
    vertices, forces, sensors = random_cloth(rng)
    binned = bin_contact_forces(vertices, forces, sensors)
    assert binned.shape == sensors.shape
    np.testing.assert_allclose(binned.sum(axis=0), forces.sum(axis=0), atol=1e-12)


def test_each_vertex_goes_to_its_nearest_sensor():
    rng = np.random.default_rng(1)
    vertices, forces, sensors = random_cloth(rng, num_vertices=40, loaded_fraction=1.0)
    for j in range(len(vertices)):
        alone = np.zeros_like(forces)
        alone[j] = forces[j]
        binned = bin_contact_forces(vertices, alone, sensors)
        nearest = min(range(len(sensors)), key=lambda i: np.linalg.norm(vertices[j] - sensors[i]))
        np.testing.assert_array_equal(binned[nearest], forces[j])
        assert not np.delete(binned, nearest, axis=0).any()


def test_no_contact_gives_zero():
    rng = np.random.default_rng(2)
    vertices, _, sensors = random_cloth(rng)
    assert not bin_contact_forces(vertices, np.zeros_like(vertices), sensors).any()


def test_system_reports_the_reaction_on_each_sensor_over_f_max_without_clamping():
    rng = np.random.default_rng(3)
    vertices, forces, sensors = random_cloth(rng)
    f_max = 0.5  # small, so that some sensors exceed 1
    dut = ContactForceBinner(len(vertices), len(sensors), f_max)
    context = dut.CreateDefaultContext()
    dut.get_vertex_positions_input_port().FixValue(context, vertices.ravel())
    dut.get_contact_forces_input_port().FixValue(context, forces.ravel())
    dut.get_sensor_positions_input_port().FixValue(context, sensors.ravel())
    haptic = dut.get_haptic_forces_output_port().Eval(context).reshape(-1, 3)
    # The limb pushes the vertices; each sensor feels the opposite force.
    np.testing.assert_allclose(haptic, -bin_contact_forces(vertices, forces, sensors) / f_max)
    assert np.linalg.norm(haptic, axis=1).max() > 1.0


def test_bad_parameters_are_rejected():
    with pytest.raises(ValueError, match="F_max"):
        ContactForceBinner(10, 2, 0.0)
    with pytest.raises(ValueError, match="at least one"):
        ContactForceBinner(10, 0, 1.0)


def sensor_after(dut, raw: np.ndarray, steps: int, time_step: float):
    """The sensed output after `steps` updates with the input fixed at `raw`."""
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(dut)
    dut.get_haptic_forces_input_port().FixValue(simulator.get_mutable_context(), raw)
    simulator.AdvanceTo(steps * time_step)
    return dut.get_sensed_forces_output_port().Eval(simulator.get_context())


@pytest.mark.parametrize("time_constant", [0.01, 0.05])
def test_sensor_step_response_is_first_order(time_constant):
    time_step = 0.01
    raw = np.array([1.0, -2.0, 0.5, 0.0, 0.0, 3.0])
    for steps in (1, 3, 10, 40):
        dut = HapticSensorModel(2, time_step, time_constant)
        sensed = sensor_after(dut, raw, steps, time_step)
        expected = raw * (1.0 - np.exp(-steps * time_step / time_constant))
        np.testing.assert_allclose(sensed, expected, rtol=1e-12, atol=1e-15)


def test_sensor_without_time_constant_passes_the_input_through():
    dut = HapticSensorModel(1, 0.01, 0.0)
    raw = np.array([0.3, -0.2, 1.5])
    np.testing.assert_allclose(sensor_after(dut, raw, 1, 0.01), raw)


def test_sensor_noise_is_bounded_and_seeded():
    time_step, noise = 0.01, 0.1
    raw = np.zeros(30)
    samples = {}
    for seed in (4, 4, 5):
        dut = HapticSensorModel(10, time_step, 0.02, noise=noise, seed=seed)
        samples.setdefault(seed, []).append(sensor_after(dut, raw, 7, time_step))
    np.testing.assert_array_equal(samples[4][0], samples[4][1])
    assert not np.array_equal(samples[4][0], samples[5][0])
    for sensed in (samples[4][0], samples[5][0]):
        assert np.all(np.abs(sensed) <= noise)
        assert np.abs(sensed).max() > 0.5 * noise  # 30 uniform draws: the range is used


def test_sensor_noise_is_added_after_the_filter_and_does_not_accumulate():
    # Zero-mean noise on the output: over many samples its mean vanishes.
    from pydrake.systems.analysis import Simulator

    dut = HapticSensorModel(100, 0.01, 0.01, noise=0.1, seed=1)
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    dut.get_haptic_forces_input_port().FixValue(context, np.full(300, 0.5))
    simulator.AdvanceTo(1.0)
    sensed = dut.get_sensed_forces_output_port().Eval(context)
    assert abs(sensed.mean() - 0.5) < 0.01
    assert np.all(np.abs(sensed - 0.5) <= 0.1 + 1e-12)


def test_bad_sensor_settings_are_rejected():
    with pytest.raises(ValueError, match="time_constant"):
        HapticSensorModel(1, 0.01, -0.1)
    with pytest.raises(ValueError, match="noise"):
        HapticSensorModel(1, 0.01, 0.01, noise=-1.0)
    with pytest.raises(ValueError, match="time_step"):
        HapticSensorModel(1, 0.0)
