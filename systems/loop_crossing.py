"""Where a moving point crosses a garment loop: the geometry of the strict success test.

A route's last loop (a cuff, a leg opening) is a ring of cloth vertices. Its plane is the
least-squares plane through them, oriented along the route; its centre is their centroid
and its radius the mean distance of the vertices from the centroid within the plane. The
hand passes out through the loop when, between two control steps, it goes from the near
side of the loop's plane to the far side at a point within one mean radius of the centre.
A hand that crosses the plane further out (sliding along the outside of a narrow cuff) has
not passed through, however close it comes to the loop's axis afterwards.

The loop moves with the cloth, so each position is taken relative to the loop of its own
step (`loop_coordinates`): a cuff that slips back over the hand in the step the hand
passes it is a pass, although the hand's earlier position already lies beyond the cuff's
later plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.guide_path import fit_loop_plane


@dataclass(frozen=True)
class LoopCoordinates:
    """A point relative to a loop at one instant: `along` [m] its signed distance beyond the
    loop's plane (positive: past it along the route), `offset` (3,) [m] its offset from the
    loop's centre within the plane (world axes), `radius` [m] the loop's mean radius."""

    along: float
    offset: np.ndarray
    radius: float


@dataclass(frozen=True)
class LoopCrossing:
    """A pass from the near to the far side of a loop's plane between two steps.

    `fraction` [-]: where along the step the signed distance reaches 0 (0 at the earlier
    step, 1 at the later); `radial` [m]: the distance from the loop's centre there;
    `radius` [m]: the loop's mean radius there. `inside`: within one mean radius of the
    centre. Both are interpolated linearly between the two steps' coordinates.
    """

    fraction: float
    radial: float
    radius: float

    @property
    def inside(self) -> bool:
        return self.radial <= self.radius


def loop_frame(
    loop_points: np.ndarray, direction: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre (3,) [m], unit normal (3,) oriented along `direction` (3,), and mean radius
    [m] in its plane of a loop of vertices `loop_points` (n >= 3, 3) [m]."""
    centroid, normal = fit_loop_plane(loop_points, direction)
    rim = loop_points - centroid
    rim -= np.outer(rim @ normal, normal)
    return centroid, normal, float(np.linalg.norm(rim, axis=1).mean())


def loop_coordinates(
    point: np.ndarray, loop_points: np.ndarray, direction: np.ndarray
) -> LoopCoordinates:
    """Where `point` (3,) [m] lies relative to the loop `loop_points` (n >= 3, 3) [m]
    crossed along `direction` (3,)."""
    centroid, normal, radius = loop_frame(loop_points, direction)
    offset = np.asarray(point, dtype=float) - centroid
    along = float(offset @ normal)
    return LoopCoordinates(along, offset - along * normal, radius)


def loop_plane_coordinates(
    point: np.ndarray, loop_points: np.ndarray, direction: np.ndarray
) -> tuple[float, float, float]:
    """Where `point` (3,) [m] lies relative to a loop (n, 3) [m] crossed along `direction`
    (3,): signed distance [m] beyond the loop's plane (positive: past it along the route),
    distance [m] from the loop's axis (the normal through its centre), mean radius [m]."""
    coordinates = loop_coordinates(point, loop_points, direction)
    return coordinates.along, float(np.linalg.norm(coordinates.offset)), coordinates.radius


def loop_crossing(before: LoopCoordinates, after: LoopCoordinates) -> LoopCrossing | None:
    """The pass through a loop between two steps, given the point's coordinates relative to
    each step's own loop (`loop_coordinates`); None unless it is on or before the plane at
    the earlier step and strictly beyond it at the later one."""
    if not (before.along <= 0.0 < after.along):
        return None
    fraction = before.along / (before.along - after.along)
    offset = before.offset + fraction * (after.offset - before.offset)
    return LoopCrossing(
        fraction=fraction,
        radial=float(np.linalg.norm(offset)),
        radius=before.radius + fraction * (after.radius - before.radius),
    )
