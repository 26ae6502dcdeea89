"""Eq. 2-3: contact forces binned into the nearest sensor, divided by F_max."""

import numpy as np
import pytest

from systems.force_binner import ContactForceBinner, bin_contact_forces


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
