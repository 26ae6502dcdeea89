"""Where a moving point crosses a garment loop: the geometry of the strict success test.

A route's last loop (a cuff, a leg opening) is a ring of cloth vertices. Its plane is the
least-squares plane through them, oriented along the route; its centre is their centroid
and its radius the mean distance of the vertices from the centroid within the plane. The
hand passes out through the loop when, between two control steps, it crosses that plane
from the near side to the far side at a point within one mean radius of the centre. A hand
that crosses the plane further out (sliding along the outside of a narrow cuff) has not
passed through, however close it comes to the loop's axis afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.guide_path import fit_loop_plane


@dataclass(frozen=True)
class LoopCrossing:
    """A crossing of a loop's plane from the near to the far side.

    `point` (3,) [m]: where the straight step between the two positions meets the plane;
    `fraction` [-]: how far along the step it lies (0 at the earlier position, 1 at the
    later); `radial` [m]: its distance from the loop's centre; `radius` [m]: the loop's
    mean radius. `inside`: within one mean radius of the centre.
    """

    point: np.ndarray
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


def loop_plane_coordinates(
    point: np.ndarray, loop_points: np.ndarray, direction: np.ndarray
) -> tuple[float, float, float]:
    """Where `point` (3,) [m] lies relative to a loop (n, 3) [m] crossed along `direction`
    (3,): signed distance [m] beyond the loop's plane (positive: past it along the route),
    distance [m] from the loop's axis (the normal through its centre), mean radius [m]."""
    centroid, normal, radius = loop_frame(loop_points, direction)
    offset = point - centroid
    along = float(offset @ normal)
    return along, float(np.linalg.norm(offset - along * normal)), radius


def loop_crossing(
    previous: np.ndarray, current: np.ndarray, loop_points: np.ndarray, direction: np.ndarray
) -> LoopCrossing | None:
    """The crossing of the plane of the loop `loop_points` (n >= 3, 3) [m], oriented along
    `direction` (3,), by the straight step from `previous` to `current` (3,) [m]; None
    unless `previous` is on or before the plane and `current` strictly beyond it."""
    centroid, normal, radius = loop_frame(loop_points, direction)
    before = float((np.asarray(previous) - centroid) @ normal)
    after = float((np.asarray(current) - centroid) @ normal)
    if not (before <= 0.0 < after):
        return None
    fraction = before / (before - after)
    point = previous + fraction * (current - previous)
    return LoopCrossing(
        point=point,
        fraction=fraction,
        radial=float(np.linalg.norm(point - centroid)),
        radius=radius,
    )
