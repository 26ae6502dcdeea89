"""The strict success geometry: crossing a loop's plane inside or outside the loop."""

import numpy as np
import pytest

from systems.loop_crossing import (
    loop_coordinates,
    loop_crossing,
    loop_frame,
    loop_plane_coordinates,
)


def ring(radius=0.1, count=24, tilt_deg=0.0, centre=(0.0, 0.0, 0.0), squash=1.0):
    """A loop of `count` vertices of `radius` [m] in a plane tilted about x by `tilt_deg`."""
    angles = np.linspace(0, 2 * np.pi, count, endpoint=False)
    flat = np.column_stack(
        [radius * np.cos(angles), squash * radius * np.sin(angles), np.zeros(count)]
    )
    tilt = np.deg2rad(tilt_deg)
    rotation = np.array(
        [[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]]
    )
    return flat @ rotation.T + np.asarray(centre)


def test_loop_frame_of_a_tilted_ring():
    loop = ring(tilt_deg=30.0, centre=(1.0, 2.0, 3.0))
    centre, normal, radius = loop_frame(loop, np.array([0.0, 0.0, 1.0]))
    assert centre == pytest.approx([1.0, 2.0, 3.0])
    assert normal == pytest.approx([0.0, -np.sin(np.deg2rad(30)), np.cos(np.deg2rad(30))])
    assert radius == pytest.approx(0.1)
    _, flipped, _ = loop_frame(loop, np.array([0.0, 0.0, -1.0]))
    assert flipped == pytest.approx(-normal)


def step(previous, current, loop=None, direction=(0, 0, 1.0), later_loop=None):
    """The crossing of a step from `previous` to `current` [m], each taken relative to its
    own step's loop (`later_loop` for the current one; the same loop when None)."""
    loop = ring() if loop is None else loop
    later_loop = loop if later_loop is None else later_loop
    direction = np.asarray(direction)
    return loop_crossing(
        loop_coordinates(np.asarray(previous), loop, direction),
        loop_coordinates(np.asarray(current), later_loop, direction),
    )


def test_plane_coordinates():
    along, lateral, radius = loop_plane_coordinates(
        np.array([0.03, 0.04, 0.2]), ring(), np.array([0, 0, 1.0])
    )
    assert (along, lateral, radius) == pytest.approx((0.2, 0.05, 0.1))


def test_a_step_through_the_loop_crosses_inside_where_it_meets_the_plane():
    crossing = step([0.02, 0.0, -0.1], [0.06, 0.0, 0.1])
    assert crossing is not None and crossing.inside
    assert crossing.fraction == pytest.approx(0.5)
    assert crossing.radial == pytest.approx(0.04)
    assert crossing.radius == pytest.approx(0.1)


def test_a_hand_passing_outside_a_cuff_crosses_outside():
    """Sliding along the outside of a narrow cuff: the plane is crossed beyond the rim,
    although the end point of the step is close to the axis."""
    crossing = step([0.3, 0.0, -0.01], [0.0, 0.0, 0.01])
    assert crossing is not None and not crossing.inside
    assert crossing.radial == pytest.approx(0.15)


@pytest.mark.parametrize("radial, inside", [(0.099, True), (0.101, False)])
def test_inside_means_within_one_mean_radius(radial, inside):
    assert step([radial, 0.0, -0.01], [radial, 0.0, 0.01]).inside is inside


def test_an_oval_cuff_uses_its_mean_radius():
    """An oval of semi-axes 0.1 and 0.05 m: a crossing 0.09 m out along its long axis is
    beyond the mean radius (about 0.077 m), so it does not count."""
    loop = ring(squash=0.5, count=200)
    _, _, radius = loop_frame(loop, np.array([0, 0, 1.0]))
    assert 0.05 < radius < 0.1
    assert not step([0.09, 0.0, -0.01], [0.09, 0.0, 0.01], loop).inside


@pytest.mark.parametrize(
    "previous, current",
    [
        ([0.0, 0.0, -0.2], [0.0, 0.0, -0.1]),  # both before the plane
        ([0.0, 0.0, 0.1], [0.0, 0.0, 0.2]),  # both beyond
        ([0.0, 0.0, 0.1], [0.0, 0.0, -0.1]),  # backwards through the loop
        ([0.0, 0.0, -0.1], [0.0, 0.0, 0.0]),  # reaching the plane but not past it
    ],
)
def test_no_crossing_unless_from_the_near_to_the_far_side(previous, current):
    assert step(previous, current) is None


def test_the_route_direction_decides_which_side_is_far():
    assert step([0.0, 0.0, 0.1], [0.0, 0.0, -0.1], direction=(0, 0, -1.0)).inside


def test_a_cuff_slipping_back_over_the_hand_in_the_step_it_passes_is_a_pass():
    # The hand 0.2 mm before the cuff moves 3 mm forward while the cuff slips back 1.1 mm
    # (a traced tube trial): its earlier position is beyond the cuff's later plane, so
    # only positions taken against their own step's cuff see the pass.
    before, after = [0.0, 0.0, -0.0002], [0.0, 0.0, 0.0028]
    crossing = step(before, after, later_loop=ring(centre=(0.0, 0.0, -0.0011)))
    assert crossing is not None and crossing.inside
    assert crossing.fraction == pytest.approx(0.0002 / 0.0041)


def test_a_cuff_pulled_over_a_still_hand_is_a_pass():
    hand, cuff_before = [0.0, 0.0, 0.0], ring(centre=(0.0, 0.0, 0.001))
    # Pulled onto the hand: on the plane at the end, not past it.
    assert step(hand, hand, cuff_before, later_loop=ring()) is None
    crossing = step(hand, hand, cuff_before, later_loop=ring(centre=(0.0, 0.0, -0.001)))
    assert crossing is not None and crossing.inside
    assert crossing.fraction == pytest.approx(0.5)
