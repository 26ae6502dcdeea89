"""Garments: the four generated garments of the paper's tasks, and any OBJ garment a user brings.

A `Garment` is a triangle mesh of cloth (vertices [m], faces) plus the named vertex loops and
pin sets that the dressing tasks refer to: guide paths are splines through loop centroids, and
the cloth is pinned at pin sets (or whole loops).

Canonical frame of the generated garments (metres, z up, gravity along -z):
- The wearer faces -y: the front of a top or of the shorts is on the -y side, the back on +y.
- The wearer's left is +x: `left_*` sleeves, armholes and legs are on the +x side.
- Tops (`make_tshirt`, `make_jacket`): origin on the body's axis at the height of the neck
  points (where the shoulder seams meet the collar); the body hangs in z < 0, the shoulders
  slope down to the shoulder tips, the sleeves point outwards and downwards (roughly the pose
  on a hanger).
- Shorts: origin at the centre of the waistband; the legs hang in z < 0.
- Tube: its axis is the x axis, centred at the origin; `entry` is the ring at -x, `exit` at +x.
Scenarios pose a garment with `transformed(scale, translation, rpy_deg)`.

Imported OBJ garments keep the file's own frame, scaled and posed as the caller says
(`load_obj_garment`) or as a garment description YAML says (`load_garment_description`); their
open boundary loops are named `loop_0, loop_1, ...` by vertex count, largest first, ties broken
by centroid x, then y, then z (after scale and pose).

Every garment satisfies `Garment.validate()`: finite vertices, every triangle non-degenerate,
every edge in one or two triangles, consistent winding, one connected piece, every loop a closed
ring of mesh edges, every pin set, route and pinned name known.

Command line::

    python -m models.garments inspect FILE.obj|FILE.yaml|tube|jacket|shorts|tshirt [--json]
    python -m models.garments render FILE.obj|FILE.yaml|tube|jacket|shorts|tshirt --output PNG
"""

import argparse
import io
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import trimesh

__all__ = [
    "GENERATORS",
    "Garment",
    "GarmentDescription",
    "GarmentError",
    "GarmentPose",
    "VertexSelection",
    "boundary_loops",
    "check_cloth_mesh",
    "load_garment",
    "load_garment_description",
    "load_obj_garment",
    "make_jacket",
    "make_shorts",
    "make_tshirt",
    "make_tube",
    "render_garment",
    "rotation_from_rpy_deg",
]


class GarmentError(ValueError):
    """A garment mesh or garment description that cannot be used as cloth."""


# A triangle counts as degenerate when twice its area is below this fraction of its longest
# edge squared (its height is below 1e-6 of its longest edge): a needle or a point.
_DEGENERATE_RELATIVE_HEIGHT = 1e-6


# ---------------------------------------------------------------------------------------------
# Mesh checks and loops (plain functions on arrays)
# ---------------------------------------------------------------------------------------------


def _undirected_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E, 2) with a < b, and how many triangles use each (E,)."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(edges, axis=0, return_counts=True)


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Open boundary loops of a triangle mesh, each an ordered closed ring of vertex indices.

    faces: (F, 3) int vertex indices. A boundary edge is used by exactly one triangle; each
    ring follows the direction of its triangles' edges and starts at its smallest vertex index.
    Rings are returned sorted by their first vertex. Raises GarmentError where a vertex has
    more than two boundary edges (two openings touching at a point), which makes rings ambiguous.
    """
    faces = np.asarray(faces, dtype=np.int64)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, inverse, counts = np.unique(
        np.sort(directed, axis=1), axis=0, return_inverse=True, return_counts=True
    )
    boundary = directed[counts[inverse.ravel()] == 1]
    if len(boundary) == 0:
        return []
    starts, per_vertex = np.unique(boundary[:, 0], return_counts=True)
    if np.any(per_vertex > 1):
        pinch = starts[per_vertex > 1]
        raise GarmentError(
            f"the mesh has {len(pinch)} boundary vertices where openings touch (more than two "
            f"boundary edges, e.g. vertex {int(pinch[0])}); its boundary loops are ambiguous"
        )
    successor = dict(zip(boundary[:, 0].tolist(), boundary[:, 1].tolist(), strict=True))
    loops = []
    remaining = set(successor)
    while remaining:
        first = min(remaining)
        ring = [first]
        vertex = successor[first]
        while vertex != first:
            if vertex not in successor:
                raise GarmentError(f"the boundary at vertex {vertex} does not close into a loop")
            ring.append(vertex)
            vertex = successor[vertex]
        remaining.difference_update(ring)
        loops.append(np.array(ring, dtype=np.int64))
    return loops


def check_cloth_mesh(vertices: np.ndarray, faces: np.ndarray, *, label: str = "mesh") -> None:
    """Raise GarmentError unless the mesh can be simulated as one piece of cloth.

    vertices: (N, 3) [m]; faces: (F, 3) int vertex indices. Checks, in this order: non-empty,
    shapes, finite coordinates, indices in range, every vertex used, no degenerate triangle,
    every edge in at most two triangles, consistent winding (each interior edge used once in
    each direction), one connected piece.
    """
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.size == 0 or faces.size == 0:
        raise GarmentError(f"{label} is empty ({len(vertices)} vertices, {len(faces)} triangles)")
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise GarmentError(f"{label}: vertices must have shape (N, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise GarmentError(f"{label}: faces must be integers of shape (F, 3), got {faces.shape}")
    bad_rows = np.flatnonzero(~np.isfinite(vertices).all(axis=1))
    if len(bad_rows):
        raise GarmentError(
            f"{label} has {len(bad_rows)} non-finite vertices (NaN or inf), e.g. vertex "
            f"{int(bad_rows[0])}"
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise GarmentError(f"{label}: face indices must lie in [0, {len(vertices)})")
    unused = np.setdiff1d(np.arange(len(vertices)), faces.ravel())
    if len(unused):
        raise GarmentError(f"{label} has {len(unused)} vertices that no triangle uses")
    corners = vertices[faces]
    double_area = np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    longest_squared = np.max(
        [np.sum((corners[:, a] - corners[:, b]) ** 2, axis=1) for a, b in ((0, 1), (1, 2), (2, 0))],
        axis=0,
    )
    degenerate = np.flatnonzero(
        (double_area <= _DEGENERATE_RELATIVE_HEIGHT * longest_squared) | (longest_squared == 0)
    )
    if len(degenerate):
        raise GarmentError(
            f"{label} has {len(degenerate)} degenerate triangles (zero area or repeated "
            f"vertices), e.g. triangle {int(degenerate[0])} = {faces[degenerate[0]].tolist()}"
        )
    edges, counts = _undirected_edges(faces)
    if np.any(counts > 2):
        example = edges[np.argmax(counts)]
        raise GarmentError(
            f"{label} is non-manifold: {int(np.sum(counts > 2))} edges are shared by more than "
            f"two triangles, e.g. the edge between vertices {example.tolist()}"
        )
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    if len(np.unique(directed, axis=0)) != len(directed):
        raise GarmentError(
            f"{label} has inconsistent winding: neighbouring triangles traverse a shared edge in "
            "the same direction (or the surface is not orientable)"
        )
    adjacency = scipy.sparse.coo_matrix(
        (np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(len(vertices),) * 2
    )
    pieces, labels = scipy.sparse.csgraph.connected_components(adjacency, directed=False)
    if pieces > 1:
        sizes = np.sort(np.bincount(labels))[::-1]
        raise GarmentError(
            f"{label} is in {pieces} pieces (connected parts of {sizes[:5].tolist()} vertices); "
            "a garment must be one connected piece (were UV seams merged?)"
        )


def rotation_from_rpy_deg(rpy_deg) -> np.ndarray:
    """Rotation matrix (3, 3) of roll, pitch, yaw [deg] about fixed x, y, z: Rz @ Ry @ Rx.

    This is Drake's RollPitchYaw convention.
    """
    roll, pitch, yaw = np.deg2rad(np.asarray(rpy_deg, dtype=float).reshape(3))
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))  # fmt: skip
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


# ---------------------------------------------------------------------------------------------
# The garment
# ---------------------------------------------------------------------------------------------


@dataclass
class Garment:
    """A cloth mesh with named loops and pin sets.

    Attributes:
        name: what the garment is (`tshirt`, a file stem ...).
        vertices: (N, 3) float64 [m] rest positions, in the garment's frame.
        faces: (F, 3) int64 vertex indices, consistently wound.
        loops: name -> (n,) int64 ordered closed ring of vertex indices: an open boundary
            (cuff, collar, waistband) or a sewn seam (armhole). Consecutive entries, and the
            last and the first, are joined by mesh edges.
        pin_sets: name -> (m,) int64 vertex indices that a task may hold fixed.
        route: default route of the limb, loop names in the order it passes through them.
        pinned: default pins, names of pin sets and/or loops.
        material: cloth parameter overrides from a garment description (field name of the
            cloth simulator's parameters -> value); empty for the generated garments.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    loops: dict[str, np.ndarray]
    pin_sets: dict[str, np.ndarray] = field(default_factory=dict)
    route: list[str] = field(default_factory=list)
    pinned: list[str] = field(default_factory=list)
    material: dict[str, float | int | bool] = field(default_factory=dict)

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int64)
        self.loops = {k: np.asarray(v, dtype=np.int64) for k, v in self.loops.items()}
        self.pin_sets = {k: np.asarray(v, dtype=np.int64) for k, v in self.pin_sets.items()}
        self.route = list(self.route)
        self.pinned = list(self.pinned)
        self.material = dict(self.material)

    @property
    def num_vertices(self) -> int:
        return len(self.vertices)

    def validate(self) -> None:
        """Raise GarmentError unless the mesh is usable cloth and every name resolves."""
        label = f"garment '{self.name}'"
        check_cloth_mesh(self.vertices, self.faces, label=label)
        edges, _ = _undirected_edges(self.faces)
        edge_keys = set((edges[:, 0] * self.num_vertices + edges[:, 1]).tolist())
        for loop_name, ring in self.loops.items():
            if ring.ndim != 1 or len(ring) < 3 or ring.min() < 0 or ring.max() >= self.num_vertices:
                raise GarmentError(f"{label}: loop '{loop_name}' is not a ring of vertex indices")
            if len(np.unique(ring)) != len(ring):
                raise GarmentError(f"{label}: loop '{loop_name}' visits a vertex twice")
            pairs = np.sort(np.stack([ring, np.roll(ring, -1)], axis=1), axis=1)
            keys = pairs[:, 0] * self.num_vertices + pairs[:, 1]
            missing = [int(i) for i, key in enumerate(keys.tolist()) if key not in edge_keys]
            if missing:
                raise GarmentError(
                    f"{label}: loop '{loop_name}' is not closed along mesh edges (no edge "
                    f"between vertices {pairs[missing[0]].tolist()})"
                )
        for set_name, indices in self.pin_sets.items():
            if indices.ndim != 1 or len(indices) == 0:
                raise GarmentError(f"{label}: pin set '{set_name}' is empty")
            if indices.min() < 0 or indices.max() >= self.num_vertices:
                raise GarmentError(f"{label}: pin set '{set_name}' has out-of-range indices")
        unknown_route = [name for name in self.route if name not in self.loops]
        if unknown_route:
            raise GarmentError(
                f"{label}: route names unknown loops {unknown_route}; loops are "
                f"{sorted(self.loops)}"
            )
        self.pinned_indices()

    def loop_centroid(self, name: str, positions: np.ndarray | None = None) -> np.ndarray:
        """Mean position (3,) [m] of the loop's vertices, at `positions` (N, 3) or at rest."""
        if name not in self.loops:
            raise GarmentError(
                f"garment '{self.name}' has no loop '{name}'; it has {sorted(self.loops)}"
            )
        points = self.vertices if positions is None else np.asarray(positions).reshape(-1, 3)
        return points[self.loops[name]].mean(axis=0)

    def pinned_indices(self, names: list[str] | None = None) -> np.ndarray:
        """Sorted unique vertex indices (m,) of the named pin sets and loops (default: pinned)."""
        names = self.pinned if names is None else names
        chosen = [np.zeros(0, dtype=np.int64)]
        for name in names:
            if name in self.pin_sets:
                chosen.append(self.pin_sets[name])
            elif name in self.loops:
                chosen.append(self.loops[name])
            else:
                raise GarmentError(
                    f"garment '{self.name}': cannot pin '{name}': pin sets are "
                    f"{sorted(self.pin_sets)}, loops are {sorted(self.loops)}"
                )
        return np.unique(np.concatenate(chosen))

    def boundary_loop_names(self) -> list[str]:
        """Names of the loops that are open boundaries (every edge used by one triangle)."""
        edges, counts = _undirected_edges(self.faces)
        n = self.num_vertices
        boundary_keys = set((edges[counts == 1, 0] * n + edges[counts == 1, 1]).tolist())
        names = []
        for name, ring in self.loops.items():
            pairs = np.sort(np.stack([ring, np.roll(ring, -1)], axis=1), axis=1)
            if set((pairs[:, 0] * n + pairs[:, 1]).tolist()) <= boundary_keys:
                names.append(name)
        return names

    def transformed(self, scale: float = 1.0, translation=(0.0, 0.0, 0.0), rpy_deg=(0.0, 0.0, 0.0)):
        """A copy with vertices `R @ (scale * v) + translation`, R from `rpy_deg` (Drake's RPY)."""
        scale = float(scale)
        if not np.isfinite(scale) or scale <= 0:
            raise GarmentError(f"garment scale must be a positive number, got {scale}")
        translation = np.asarray(translation, dtype=float)
        if translation.shape != (3,) or not np.all(np.isfinite(translation)):
            raise GarmentError(f"garment translation must be 3 finite numbers, got {translation}")
        rotation = rotation_from_rpy_deg(rpy_deg)
        return Garment(
            name=self.name,
            vertices=scale * self.vertices @ rotation.T + translation,
            faces=self.faces.copy(),
            loops={k: v.copy() for k, v in self.loops.items()},
            pin_sets={k: v.copy() for k, v in self.pin_sets.items()},
            route=self.route,
            pinned=self.pinned,
            material=self.material,
        )


# ---------------------------------------------------------------------------------------------
# Generated garments
# ---------------------------------------------------------------------------------------------


class _MeshBuilder:
    """Collects points and quads/triangles; `build` drops unused points and reindexes."""

    def __init__(self):
        self._points: list[np.ndarray] = []
        self._count = 0
        self._faces: list[np.ndarray] = []

    def add_points(self, points: np.ndarray) -> np.ndarray:
        """Append points (..., 3) [m]; returns their indices, shape (...)."""
        points = np.asarray(points, dtype=float)
        flat = points.reshape(-1, 3)
        self._points.append(flat)
        indices = np.arange(self._count, self._count + len(flat)).reshape(points.shape[:-1])
        self._count += len(flat)
        return indices

    def point(self, index) -> np.ndarray:
        return np.concatenate(self._points)[index]

    def add_quads(self, a, b, c, d) -> None:
        """Quads a-b-c-d (arrays of indices), counter-clockwise seen from the outside."""
        a, b, c, d = (np.asarray(x, dtype=np.int64).ravel() for x in (a, b, c, d))
        self._faces.append(np.stack([a, b, c], axis=1))
        self._faces.append(np.stack([a, c, d], axis=1))

    def add_ring_strip(self, ring_from: np.ndarray, ring_to: np.ndarray) -> None:
        """Quads between two closed rings of equal length (same direction)."""
        self.add_quads(ring_from, np.roll(ring_from, -1), np.roll(ring_to, -1), ring_to)

    def relax(self, indices: np.ndarray, iterations: int, rate: float = 0.5) -> None:
        """Laplacian smoothing of the given points towards their mesh neighbours' mean.

        Boundary points stay fixed, so openings and seams to be sewn keep their shape.
        """
        points = np.concatenate(self._points)
        faces = self.faces()
        edges, _ = _undirected_edges(faces)
        count = len(points)
        adjacency = scipy.sparse.coo_matrix(
            (np.ones(2 * len(edges)), (edges.ravel(), edges[:, ::-1].ravel())), shape=(count, count)
        ).tocsr()
        fixed = np.zeros(count, dtype=bool)
        for ring in boundary_loops(faces):
            fixed[ring] = True
        degree = np.asarray(adjacency.sum(axis=1)).ravel()
        indices = np.asarray(indices)
        free = indices[~fixed[indices] & (degree[indices] > 0)]
        for _ in range(iterations):
            mean = (adjacency @ points)[free] / degree[free, None]
            points[free] += rate * (mean - points[free])
        self._points = [points]

    def faces(self) -> np.ndarray:
        return np.concatenate(self._faces)

    def build(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(vertices (N, 3), faces (F, 3), old index -> new index map, -1 for dropped points)."""
        points = np.concatenate(self._points)
        faces = self.faces()
        used = np.unique(faces)
        remap = np.full(len(points), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        return points[used], remap[faces], remap


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _ellipse_ring(half_x: float, half_y: float, count: int) -> np.ndarray:
    """(count, 2) points of an ellipse, equally spaced in arc length, from +x counter-clockwise.

    With `count` a multiple of 4 the ring holds the four axis points (+x, +y, -x, -y at indices
    0, count/4, count/2, 3 count/4) and is mirror symmetric in x and y.
    """
    if count % 4:
        raise ValueError(f"ellipse ring size must be a multiple of 4, got {count}")
    theta = np.linspace(0.0, np.pi / 2.0, 2049)
    dense = np.stack([half_x * np.cos(theta), half_y * np.sin(theta)], axis=1)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    quarter = count // 4
    # Sample the first quadrant and mirror it, so the symmetry is exact.
    first = np.interp(np.arange(quarter + 1) * arc[-1] / quarter, arc, theta)
    angles = np.empty(count)
    angles[: quarter + 1] = first
    angles[quarter : 2 * quarter + 1] = np.pi - first[::-1]
    angles[2 * quarter :] = 2.0 * np.pi - angles[2 * quarter : 0 : -1]
    return np.stack([half_x * np.cos(angles), half_y * np.sin(angles)], axis=1)


def _ring_perimeter(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(points - np.roll(points, -1, axis=0), axis=1)))


def _add_tube_from_ring(
    builder: _MeshBuilder,
    ring: np.ndarray,
    direction,
    length: float,
    end_radius: float,
    edge_length: float,
    *,
    shape_length: float,
    start_radius: float | None = None,
    centre_shift=(0.0, 0.0, 0.0),
    quick_start: bool = False,
) -> np.ndarray:
    """Grow a tube from an existing closed ring of points; returns the indices of its end ring.

    ring: (n,) indices ordered opposite to the boundary direction of the faces already attached
    to it (so the winding stays consistent). The tube runs `length` [m] along `direction`; its
    cross-section morphs from the ring's shape to a circle perpendicular to `direction` over
    `shape_length` [m], while the circle's radius goes linearly from `start_radius` (default:
    the ring's perimeter over 2 pi) to `end_radius` [m] and its centre moves from the ring's
    centroid by `centre_shift` [m] (3,) over the morph. `quick_start` makes the morph start
    steeply (so tubes that share a seam, like the legs at the crotch, part at once).
    """
    direction = np.asarray(direction, dtype=float)
    direction /= np.linalg.norm(direction)
    start = builder.point(ring)
    centre = start.mean(axis=0)
    up = np.array([0.0, 0.0, 1.0]) if abs(direction[2]) < 0.9 else np.array([0.0, -1.0, 0.0])
    e1 = up - up.dot(direction) * direction
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(direction, e1)
    # Angle of each ring point on the target circle: its arc-length fraction around the ring,
    # starting from the point furthest along e1, turning the way the ring turns about direction.
    segment = np.linalg.norm(start - np.roll(start, 1, axis=0), axis=1)
    first = int(np.argmax((start - centre) @ e1))
    fraction = np.roll(np.cumsum(np.roll(segment, -first)) - segment[first], first)
    fraction = fraction / np.sum(segment)
    turn = np.sum(np.cross(start - centre, np.roll(start, -1, axis=0) - start) @ direction)
    angle = 2.0 * np.pi * fraction * np.sign(turn)
    circle = np.cos(angle)[:, None] * e1 + np.sin(angle)[:, None] * e2
    if start_radius is None:
        start_radius = np.sum(segment) / (2.0 * np.pi)
    centre_shift = np.asarray(centre_shift, dtype=float)
    rows = max(2, int(round(length / edge_length)))
    previous = ring
    for row in range(1, rows + 1):
        s = length * row / rows
        t = min(1.0, s / shape_length)
        blend = 1.0 - (1.0 - t) ** 2 if quick_start else float(_smoothstep(t))
        radius = start_radius + (end_radius - start_radius) * s / length
        target = centre + centre_shift + radius * circle
        points = (1.0 - blend) * start + blend * target + s * direction
        current = builder.add_points(points)
        builder.add_ring_strip(previous, current)
        previous = current
    return previous


def _garment_from_builder(
    name: str,
    builder: _MeshBuilder,
    boundary_names: dict[str, int],
    seams: dict[str, np.ndarray],
    pin_sets: dict[str, np.ndarray],
    route: list[str],
    pinned: list[str],
) -> Garment:
    """Finish a generated garment: name each boundary loop by a vertex it must contain."""
    vertices, faces, remap = builder.build()
    loops = boundary_loops(faces)
    named: dict[str, np.ndarray] = {}
    for loop_name, marker in boundary_names.items():
        (ring,) = [ring for ring in loops if remap[marker] in ring]
        named[loop_name] = ring
    if len(loops) != len(boundary_names):
        raise AssertionError(f"{name}: {len(loops)} boundary loops, expected {boundary_names}")
    named.update({k: remap[v] for k, v in seams.items()})
    garment = Garment(
        name=name,
        vertices=vertices,
        faces=faces,
        loops=named,
        pin_sets={k: remap[v] for k, v in pin_sets.items()},
        route=route,
        pinned=pinned,
    )
    garment.validate()
    return garment


def make_tube(resolution: float = 66.0, *, radius: float = 0.12, length: float = 0.6) -> Garment:
    """A cloth tube (an isolated sleeve) along the x axis, centred at the origin.

    resolution [1/m]: mesh edges per metre (edge length about 1 / resolution). radius, length
    [m]. Loops `entry` (x = -length/2) and `exit` (x = +length/2); default route entry -> exit,
    pinned at the entry ring, so that the tube drapes from it according to its orientation and
    the straight path from entry to exit runs through the draped cloth (the paper's task).
    """
    edge = 1.0 / resolution
    around = max(8, 4 * int(round(2.0 * np.pi * radius / edge / 4.0)))
    rings = max(2, int(round(length / edge))) + 1
    phi = 2.0 * np.pi * np.arange(around) / around
    x = np.linspace(-length / 2.0, length / 2.0, rings)
    points = np.stack(
        np.broadcast_arrays(x[:, None], radius * np.cos(phi), radius * np.sin(phi)), axis=-1
    )
    builder = _MeshBuilder()
    index = builder.add_points(points)
    for row in range(rings - 1):
        builder.add_ring_strip(index[row], index[row + 1])
    return _garment_from_builder(
        "tube",
        builder,
        boundary_names={"entry": index[0, 0], "exit": index[-1, 0]},
        seams={},
        pin_sets={},
        route=["entry", "exit"],
        pinned=["entry"],
    )


@dataclass
class _TorsoShape:
    """Dimensions [m] of the body of a top (T-shirt, jacket), see `_build_torso`."""

    half_width: float  # x half axis of the body's elliptical cross-section
    half_depth: float  # y half axis
    length: float  # from the neck points down to the hem
    armhole_depth: float  # from the shoulder tip down to the bottom of the armhole
    armhole_half_width: float  # y half width of the armhole at its bottom
    shoulder_tip_x: float
    shoulder_drop: float  # how far the shoulder tip lies below the neck point
    neck_half_width: float  # x of the neck points
    neck_front: tuple[float, float]  # (depth in -y, drop in -z) of the front neckline
    neck_back: tuple[float, float]  # (depth in +y, drop in -z) of the back neckline
    front_gap: float = 0.0  # width of the front opening (0: closed body)


@dataclass
class _Torso:
    """Index bookkeeping of a built torso (indices into the builder's points)."""

    hem_marker: int
    collar_marker: int
    left_armhole_marker: int
    right_armhole_marker: int
    left_shoulder: np.ndarray
    right_shoulder: np.ndarray
    collar: np.ndarray


def _build_torso(builder: _MeshBuilder, shape: _TorsoShape, edge: float) -> _Torso:
    """The body of a top: an elliptical tube closed over the shoulders, with two armholes.

    Lattice: columns around the body (column 0 at +x, counter-clockwise seen from above, so
    column M/4 is the back centre and 3M/4 the front centre), rows from the hem up. Below the
    armholes every column is present; above, the side columns are cut out (the armholes), and
    the remaining front and back columns rise to a top curve (shoulder seam, neckline, shoulder
    seam). Front and back share their top vertices along the shoulder seams, which sews them.
    With `front_gap` > 0 the cells around the front centre are left out in every row.
    """
    around = 4 * int(
        round(_ring_perimeter(_ellipse_ring(shape.half_width, shape.half_depth, 400)) / edge / 4)
    )
    quarter = around // 4
    ring_xy = _ellipse_ring(shape.half_width, shape.half_depth, around)
    armhole_bottom_z = -shape.shoulder_drop - shape.armhole_depth
    lower_rows = max(2, int(round((shape.length + armhole_bottom_z) / edge)))
    # Armhole: columns -k..k at the side; k from the armhole's half width.
    k_arm = int(np.argmin(np.abs(ring_xy[: quarter + 1, 1] - shape.armhole_half_width)))
    k_arm = max(1, min(k_arm, quarter - 3))
    # Top curve of the back columns k_arm .. 2q - k_arm: shoulder, neckline, shoulder; the
    # shoulder columns are shared with the front (column c <-> around - c).
    shoulder_length = np.hypot(shape.shoulder_tip_x - shape.neck_half_width, shape.shoulder_drop)
    back_columns = 2 * quarter - 2 * k_arm
    neck_length = np.pi * 0.5 * (shape.neck_half_width + shape.neck_back[0])
    k_shoulder = int(round(back_columns * shoulder_length / (2 * shoulder_length + neck_length)))
    k_shoulder = max(1, min(k_shoulder, (back_columns - 2) // 2))

    def top_point(column: int) -> np.ndarray:
        """Point of the top curve over a front or back column (mirrored in y for the front)."""
        front = column > 2 * quarter
        c = around - column if front else column  # the back column it mirrors
        tip = np.array([shape.shoulder_tip_x, 0.0, -shape.shoulder_drop])
        neck = np.array([shape.neck_half_width, 0.0, 0.0])
        mirror = np.array([-1.0, 1.0, 1.0])
        if c <= k_arm + k_shoulder:  # left shoulder seam
            return tip + (neck - tip) * (c - k_arm) / k_shoulder
        if c >= 2 * quarter - k_arm - k_shoulder:  # right shoulder seam
            return mirror * (tip + (neck - tip) * (2 * quarter - k_arm - c) / k_shoulder)
        u = (c - k_arm - k_shoulder) / (2 * quarter - 2 * k_arm - 2 * k_shoulder)
        depth, drop = shape.neck_front if front else shape.neck_back
        phi = np.pi * u
        side = -1.0 if front else 1.0
        return np.array(
            [shape.neck_half_width * np.cos(phi), side * depth * np.sin(phi), -drop * np.sin(phi)]
        )

    front_lo = 3 * quarter - int(round(shape.front_gap / 2 / edge)) if shape.front_gap else None
    front_hi = 3 * quarter + int(round(shape.front_gap / 2 / edge)) if shape.front_gap else None
    upper_columns = [
        c
        for c in range(k_arm, around - k_arm + 1)
        if not 2 * quarter - k_arm < c < 2 * quarter + k_arm
        and (front_lo is None or not front_lo < c < front_hi)
    ]
    # Each upper column rises from the chest ring to its top point: straight in x and z, while
    # y follows a quarter circle (a full chest turning in over the shoulder). Rows sit at equal
    # arc length along each column.
    t = np.linspace(0.0, 1.0, 401)[:, None]
    bend = 1.0 - np.sqrt(1.0 - t * t)
    curves = {}
    for column in upper_columns:
        base = np.array([*ring_xy[column % around], armhole_bottom_z])
        top = top_point(column)
        weights = np.hstack([t, bend, t])
        curves[column] = base + (top - base) * weights
    lengths = {c: np.linalg.norm(np.diff(curve, axis=0), axis=1) for c, curve in curves.items()}
    mean_length = np.mean([np.sum(step) for step in lengths.values()])
    upper_rows = max(3, int(round(mean_length / edge)))
    index = np.full((lower_rows + upper_rows + 1, around), -1, dtype=np.int64)
    hem_z = -shape.length
    for row in range(lower_rows + 1):
        z = hem_z + (armhole_bottom_z - hem_z) * row / lower_rows
        index[row] = builder.add_points(np.column_stack([ring_xy, np.full(around, z)]))
    shoulder_back = list(range(k_arm, k_arm + k_shoulder + 1)) + list(
        range(2 * quarter - k_arm - k_shoulder, 2 * quarter - k_arm + 1)
    )
    for column in upper_columns:
        arc = np.concatenate([[0.0], np.cumsum(lengths[column])])
        wanted = arc[-1] * np.arange(1, upper_rows + 1) / upper_rows
        points = np.stack([np.interp(wanted, arc, curves[column][:, k]) for k in range(3)], axis=1)
        rows = lower_rows + np.arange(1, upper_rows + 1)
        mirror_column = around - column
        if column > 2 * quarter and mirror_column in shoulder_back:
            # The top vertex is the back column's: the shoulder seam.
            index[rows[:-1], column % around] = builder.add_points(points[:-1])
            index[rows[-1], column % around] = index[rows[-1], mirror_column]
        else:
            index[rows, column % around] = builder.add_points(points)
    # Cells: (row, column) -> quad of its four corners, where all four exist and the cell is
    # not in the front opening.
    rows, cols = np.meshgrid(np.arange(index.shape[0] - 1), np.arange(around), indexing="ij")
    a = index[rows, cols]
    b = index[rows, (cols + 1) % around]
    c = index[rows + 1, (cols + 1) % around]
    d = index[rows + 1, cols]
    keep = (a >= 0) & (b >= 0) & (c >= 0) & (d >= 0)
    if front_lo is not None:
        keep &= ~((cols >= front_lo) & (cols < front_hi))
    builder.add_quads(a[keep], b[keep], c[keep], d[keep])
    # Relax the shoulders: where the neckline meets the shoulder seam the columns run nearly
    # along the collar, so the lattice alone leaves slivers there.
    upper = index[lower_rows - 2 :]
    builder.relax(np.unique(upper[upper >= 0]), iterations=30)
    top = index[-1]
    left = [top[c] for c in range(k_arm, k_arm + k_shoulder + 1)]
    right = [top[c] for c in range(2 * quarter - k_arm - k_shoulder, 2 * quarter - k_arm + 1)]
    collar = [top[c] for c in upper_columns if top[c] not in left[:-1] + right[1:]]
    return _Torso(
        hem_marker=int(index[0, quarter]),
        collar_marker=int(top[quarter]),
        left_armhole_marker=int(index[lower_rows, 0]),
        right_armhole_marker=int(index[lower_rows, 2 * quarter]),
        left_shoulder=np.array(left),
        right_shoulder=np.array(right),
        collar=np.unique(collar),
    )


def _boundary_ring_through(builder: _MeshBuilder, marker: int) -> np.ndarray:
    """The current boundary ring containing `marker`, reversed (ready to grow a tube from)."""
    (ring,) = [ring for ring in boundary_loops(builder.faces()) if marker in ring]
    return ring[::-1].copy()


def _make_top(
    shape: _TorsoShape,
    resolution: float,
    sleeve_length: float,
    sleeve_end_radius: float,
    sleeve_angle_deg: float,
    opening_names: tuple[str, str],
) -> tuple[_MeshBuilder, _Torso, dict[str, np.ndarray], dict[str, int]]:
    """Torso plus two sleeves; returns the builder, torso, seam rings and sleeve-end markers.

    Sleeves of `sleeve_length` [m] point outwards, `sleeve_angle_deg` below horizontal, and
    end in a circle of `sleeve_end_radius` [m]; `opening_names` name the (left, right) ends.
    """
    edge = 1.0 / resolution
    builder = _MeshBuilder()
    torso = _build_torso(builder, shape, edge)
    seams = {}
    ends = {}
    angle = np.deg2rad(sleeve_angle_deg)
    for side, marker, sign in (
        ("left", torso.left_armhole_marker, 1.0),
        ("right", torso.right_armhole_marker, -1.0),
    ):
        ring = _boundary_ring_through(builder, marker)
        seams[f"{side}_armhole"] = ring
        end = _add_tube_from_ring(
            builder,
            ring,
            direction=(sign * np.cos(angle), 0.0, -np.sin(angle)),
            length=sleeve_length,
            end_radius=sleeve_end_radius,
            edge_length=edge,
            shape_length=min(sleeve_length, 0.15),
            centre_shift=(sign * 0.04, 0.0, 0.0),
        )
        ends[opening_names[0 if side == "left" else 1]] = int(end[0])
    return builder, torso, seams, ends


def make_tshirt(resolution: float = 50.0) -> Garment:
    """A T-shirt (size M): closed body, crew collar, two short sleeves. Canonical frame.

    resolution [1/m]: mesh edges per metre. Body 0.72 m long, 1.10 m around; sleeves 0.20 m.
    Loops: `waist_hem`, `collar`, `left_sleeve_opening`, `right_sleeve_opening` (open) and
    `left_armhole`, `right_armhole` (seams). Pin sets `left_shoulder`, `right_shoulder` (the
    shoulder seams). Default: pinned at the right shoulder; the arm goes up through the body and
    out of the sleeve nearest the pinned shoulder (waist_hem -> right_armhole ->
    right_sleeve_opening).
    """
    shape = _TorsoShape(
        half_width=0.23,
        half_depth=0.11,
        length=0.72,
        armhole_depth=0.21,
        armhole_half_width=0.07,
        shoulder_tip_x=0.21,
        shoulder_drop=0.05,
        neck_half_width=0.09,
        neck_front=(0.08, 0.07),
        neck_back=(0.06, 0.02),
    )
    builder, torso, seams, ends = _make_top(
        shape,
        resolution,
        sleeve_length=0.20,
        sleeve_end_radius=0.07,
        sleeve_angle_deg=30.0,
        opening_names=("left_sleeve_opening", "right_sleeve_opening"),
    )
    return _garment_from_builder(
        "tshirt",
        builder,
        boundary_names={"waist_hem": torso.hem_marker, "collar": torso.collar_marker, **ends},
        seams=seams,
        pin_sets={"left_shoulder": torso.left_shoulder, "right_shoulder": torso.right_shoulder},
        route=["waist_hem", "right_armhole", "right_sleeve_opening"],
        pinned=["right_shoulder"],
    )


def make_jacket(resolution: float = 40.0) -> Garment:
    """A jacket: body open at the front, two long sleeves sewn at the armholes. Canonical frame.

    resolution [1/m]: mesh edges per metre. Body 0.74 m long, front edges 0.14 m apart; sleeves
    0.62 m. Loops: `front_opening` (one open loop: hem, both front edges and the neckline, as
    in a real jacket), `left_cuff`, `right_cuff` (open), `left_armhole`, `right_armhole`
    (seams). Pin sets `shoulders` (both shoulder seams), `collar` (the neckline). Default:
    pinned at the shoulders; the arm enters through the front and goes out of the right sleeve
    (front_opening -> right_armhole -> right_cuff).
    """
    shape = _TorsoShape(
        half_width=0.25,
        half_depth=0.13,
        length=0.74,
        armhole_depth=0.23,
        armhole_half_width=0.08,
        shoulder_tip_x=0.23,
        shoulder_drop=0.05,
        neck_half_width=0.09,
        neck_front=(0.10, 0.12),
        neck_back=(0.06, 0.02),
        front_gap=0.14,
    )
    builder, torso, seams, ends = _make_top(
        shape,
        resolution,
        sleeve_length=0.62,
        sleeve_end_radius=0.065,
        sleeve_angle_deg=45.0,
        opening_names=("left_cuff", "right_cuff"),
    )
    return _garment_from_builder(
        "jacket",
        builder,
        boundary_names={"front_opening": torso.hem_marker, **ends},
        seams=seams,
        pin_sets={
            "shoulders": np.concatenate([torso.left_shoulder, torso.right_shoulder]),
            "collar": torso.collar,
        },
        route=["front_opening", "right_armhole", "right_cuff"],
        pinned=["shoulders"],
    )


def make_shorts(
    resolution: float = 50.0,
    *,
    waist_half_width: float = 0.19,
    waist_half_depth: float = 0.13,
    rise: float = 0.28,
    inseam: float = 0.20,
    leg_opening_radius: float = 0.095,
) -> Garment:
    """Shorts: a waistband, the seat down to the crotch, two leg tubes. Canonical frame.

    resolution [1/m]: mesh edges per metre; dimensions [m]. The seat is an elliptical tube
    from the waistband (z = 0) down to the crotch (z = -rise); each leg starts from half of it
    closed by the crotch seam, which the two legs share. Loops: `waistband`,
    `left_leg_opening`, `right_leg_opening`. Pin sets `waistband_front`, `waistband_back`,
    `waistband_left`, `waistband_right` (arcs of the waistband, like hands or clips holding it
    open). Default: pinned at all four; the foot goes in at the waistband and out of the right
    leg (waistband -> right_leg_opening).
    """
    edge = 1.0 / resolution
    seat_half_width = waist_half_width * 1.06
    seat_half_depth = waist_half_depth * 1.08
    perimeter = _ring_perimeter(_ellipse_ring(seat_half_width, seat_half_depth, 400))
    around = 4 * int(round(perimeter / edge / 4))
    quarter = around // 4
    rows = max(2, int(round(rise / edge)))
    builder = _MeshBuilder()
    index = np.empty((rows + 1, around), dtype=np.int64)
    for row in range(rows + 1):  # row 0 at the crotch, the last row is the waistband
        t = row / rows
        half_x = seat_half_width + (waist_half_width - seat_half_width) * t * t
        half_y = seat_half_depth + (waist_half_depth - seat_half_depth) * t * t
        ring = _ellipse_ring(half_x, half_y, around)
        index[row] = builder.add_points(np.column_stack([ring, np.full(around, -rise * (1 - t))]))
    for row in range(rows):
        builder.add_ring_strip(index[row], index[row + 1])
    # Crotch seam: from the front centre (column 3q) to the back centre (column q) along x = 0.
    bottom = index[0]
    crotch_count = max(1, int(round(2 * seat_half_depth / edge)) - 1)
    y = np.linspace(-seat_half_depth, seat_half_depth, crotch_count + 2)[1:-1]
    crotch = builder.add_points(np.column_stack([np.zeros_like(y), y, np.full_like(y, -rise)]))
    # Rings run clockwise seen from above (counter-clockwise about the legs' downward axis),
    # opposite to the seat's bottom boundary.
    left_arc = bottom[np.arange(quarter, -quarter - 1, -1) % around]  # back, +x, front
    right_arc = bottom[np.arange(3 * quarter, quarter - 1, -1)]  # front, -x, back
    leg_rings = {
        "left": np.concatenate([left_arc, crotch]),
        "right": np.concatenate([right_arc, crotch[::-1]]),
    }
    ends = {}
    splay = np.deg2rad(5.0)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        end = _add_tube_from_ring(
            builder,
            leg_rings[side],
            direction=(sign * np.sin(splay), 0.0, -np.cos(splay)),
            length=inseam,
            end_radius=leg_opening_radius,
            edge_length=edge,
            shape_length=inseam,
            start_radius=leg_opening_radius,
            centre_shift=(sign * 0.05, 0.0, 0.0),
            quick_start=True,
        )
        ends[f"{side}_leg_opening"] = int(end[0])
    waistband = index[-1]
    arc = max(1, int(round(around / 24)))

    def waist_arc(column: int) -> np.ndarray:
        return waistband[np.arange(column - arc, column + arc + 1) % around]

    return _garment_from_builder(
        "shorts",
        builder,
        boundary_names={"waistband": waistband[0], **ends},
        seams={},
        pin_sets={
            "waistband_left": waist_arc(0),
            "waistband_back": waist_arc(quarter),
            "waistband_right": waist_arc(2 * quarter),
            "waistband_front": waist_arc(3 * quarter),
        },
        route=["waistband", "right_leg_opening"],
        pinned=["waistband_front", "waistband_back", "waistband_left", "waistband_right"],
    )


GENERATORS = {
    "tube": make_tube,
    "jacket": make_jacket,
    "shorts": make_shorts,
    "tshirt": make_tshirt,
}


# ---------------------------------------------------------------------------------------------
# OBJ import and garment descriptions
# ---------------------------------------------------------------------------------------------

# OBJ statements that define geometry; everything else (groups, materials, smoothing, and the
# non-standard `ms`, `ts`, `tm`, `ny` lines of some exporters) is skipped.
_OBJ_GEOMETRY_STATEMENTS = ("v", "vt", "vn", "f")


def _read_obj_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and triangles (F, 3) of an OBJ file, with UV/normal seams merged."""
    if not path.is_file():
        raise GarmentError(f"garment mesh not found: {path}")
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as error:
        raise GarmentError(f"cannot read garment mesh {path}: {error}") from error
    statements = [line.split() for line in text.splitlines()]
    statements = [words for words in statements if words and words[0] in _OBJ_GEOMETRY_STATEMENTS]
    vertex_lines = [words[1:] for words in statements if words[0] == "v"]
    if not vertex_lines or not any(words[0] == "f" for words in statements):
        raise GarmentError(f"garment mesh {path} is empty: it has no vertices or no faces")
    try:
        if any(len(coordinates) < 3 for coordinates in vertex_lines):
            raise ValueError("every vertex line needs 3 coordinates")
        vertex_rows = np.array([coordinates[:3] for coordinates in vertex_lines], dtype=float)
    except ValueError as error:
        raise GarmentError(f"garment mesh {path} has a malformed vertex line: {error}") from error
    if not np.all(np.isfinite(vertex_rows)):
        bad = int(np.flatnonzero(~np.isfinite(vertex_rows).all(axis=1))[0])
        raise GarmentError(
            f"garment mesh {path} has non-finite vertices (NaN or inf), e.g. vertex {bad}"
        )
    try:
        mesh = trimesh.load(
            io.StringIO("\n".join(" ".join(words) for words in statements)),
            file_type="obj",
            process=False,
            force="mesh",
        )
    except Exception as error:  # trimesh raises many types for malformed files
        raise GarmentError(f"cannot parse garment mesh {path}: {error}") from error
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise GarmentError(f"garment mesh {path} is empty: it has no triangles")
    # UV seams split vertices; merging them by position sews the panels back together.
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _numbered_loops(vertices: np.ndarray, faces: np.ndarray) -> dict[str, np.ndarray]:
    """Boundary loops named loop_0, loop_1 ... by vertex count desc, then centroid x, y, z."""
    rings = boundary_loops(faces)
    order = sorted(rings, key=lambda ring: (-len(ring), *vertices[ring].mean(axis=0).tolist()))
    return {f"loop_{number}": ring for number, ring in enumerate(order)}


def load_obj_garment(
    path,
    scale: float = 1.0,
    translation=(0.0, 0.0, 0.0),
    rpy_deg=(0.0, 0.0, 0.0),
) -> Garment:
    """Import an OBJ garment: merge UV seams, scale and pose it, find its open boundary loops.

    The vertices become `R @ (scale * v) + translation` [m], R from roll-pitch-yaw `rpy_deg`
    [deg] (Drake's convention). Loops are `loop_0, loop_1, ...` ordered by vertex count,
    largest first, ties by centroid x, then y, then z (after the pose). No route, pins or pin
    sets (a garment description adds them). Raises GarmentError for a missing, empty,
    non-finite, degenerate, non-manifold or multi-piece mesh.
    """
    path = Path(path)
    vertices, faces = _read_obj_mesh(path)
    check_cloth_mesh(vertices, faces, label=f"garment mesh {path}")
    posed = Garment(name=path.stem, vertices=vertices, faces=faces, loops={}).transformed(
        scale, translation, rpy_deg
    )
    posed.loops = _numbered_loops(posed.vertices, posed.faces)
    posed.validate()
    return posed


@dataclass
class GarmentPose:
    """Where the garment's file frame goes: translation [m] and roll-pitch-yaw [deg]."""

    translation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class VertexSelection:
    """A named vertex set: explicit vertex indices (of the merged mesh) and/or every vertex
    inside an axis-aligned box [m] in the posed frame (`box_min`, `box_max`, 3 numbers each)."""

    indices: list[int] = field(default_factory=list)
    box_min: list[float] = field(default_factory=list)
    box_max: list[float] = field(default_factory=list)


@dataclass
class GarmentDescription:
    """A garment description file (YAML) for a user's own garment.

    mesh: OBJ path, relative to the YAML file. scale [-], pose: applied as in
    `load_obj_garment`. pin_sets: named vertex sets. pinned: loop numbers (the `loop_<n>`
    numbering of `load_obj_garment`) and/or pin set names. route: loop numbers in the order the
    limb passes through them. material: overrides of the cloth simulator's parameters, by
    field name (kept on `Garment.material`). name: defaults to the mesh file's stem.
    """

    mesh: str = ""
    name: str = ""
    scale: float = 1.0
    pose: GarmentPose = field(default_factory=GarmentPose)
    pin_sets: dict[str, VertexSelection] = field(default_factory=dict)
    pinned: list[int | str] = field(default_factory=list)
    route: list[int | str] = field(default_factory=list)
    material: dict[str, float | int | bool] = field(default_factory=dict)


def _select_vertices(name: str, selection: VertexSelection, vertices: np.ndarray) -> np.ndarray:
    chosen = [np.asarray(selection.indices, dtype=np.int64)]
    if np.any(chosen[0] < 0) or np.any(chosen[0] >= len(vertices)):
        raise GarmentError(f"pin set '{name}': vertex indices must lie in [0, {len(vertices)})")
    if selection.box_min or selection.box_max:
        if len(selection.box_min) != 3 or len(selection.box_max) != 3:
            raise GarmentError(f"pin set '{name}': box_min and box_max need 3 numbers each")
        inside = np.all(
            (vertices >= np.array(selection.box_min)) & (vertices <= np.array(selection.box_max)),
            axis=1,
        )
        chosen.append(np.flatnonzero(inside))
    indices = np.unique(np.concatenate(chosen))
    if len(indices) == 0:
        raise GarmentError(f"pin set '{name}' selects no vertex")
    return indices


def load_garment_description(yaml_path) -> Garment:
    """Load a garment description YAML (see `GarmentDescription`) into a Garment."""
    from pydrake.common.yaml import yaml_load_typed

    yaml_path = Path(yaml_path)
    if not yaml_path.is_file():
        raise GarmentError(f"garment description not found: {yaml_path}")
    try:
        description = yaml_load_typed(schema=GarmentDescription, filename=str(yaml_path))
    except (RuntimeError, ValueError, TypeError) as error:
        raise GarmentError(f"garment description {yaml_path}: {error}") from error
    except AssertionError as error:  # pydrake's yaml asserts where it expected a mapping
        raise GarmentError(
            f"garment description {yaml_path}: expected a mapping (key: value) but found "
            f"{error}; see GarmentDescription for the layout"
        ) from error
    if not description.mesh:
        raise GarmentError(f"garment description {yaml_path}: 'mesh' (an OBJ path) is required")
    if len(description.pose.translation) != 3 or len(description.pose.rpy_deg) != 3:
        raise GarmentError(
            f"garment description {yaml_path}: pose translation and rpy_deg need 3 numbers each"
        )
    garment = load_obj_garment(
        yaml_path.parent / description.mesh,
        scale=description.scale,
        translation=description.pose.translation,
        rpy_deg=description.pose.rpy_deg,
    )
    if description.name:
        garment.name = description.name
    try:
        garment.pin_sets = {
            name: _select_vertices(name, selection, garment.vertices)
            for name, selection in description.pin_sets.items()
        }

        def loop_name(entry: int | str, what: str) -> str:
            name = f"loop_{entry}" if isinstance(entry, int) else entry
            if name not in garment.loops and name not in garment.pin_sets:
                raise GarmentError(
                    f"{what} names '{entry}', but the mesh has loops 0..{len(garment.loops) - 1}"
                    f" ({', '.join(sorted(garment.loops))}) and pin sets "
                    f"{sorted(garment.pin_sets)}"
                )
            return name

        garment.pinned = [loop_name(entry, "pinned") for entry in description.pinned]
        garment.route = [loop_name(entry, "route") for entry in description.route]
        garment.material = dict(description.material)
        garment.validate()
    except GarmentError as error:
        raise GarmentError(f"garment description {yaml_path}: {error}") from error
    return garment


def load_garment(spec: str) -> Garment:
    """A generated garment by name (`tube`, `jacket`, `shorts`, `tshirt`), an OBJ file at its
    own frame and scale, or a garment description YAML."""
    if spec in GENERATORS:
        return GENERATORS[spec]()
    path = Path(spec)
    if path.suffix.lower() in (".yaml", ".yml"):
        return load_garment_description(path)
    if path.suffix.lower() == ".obj":
        return load_obj_garment(path)
    raise GarmentError(
        f"'{spec}' is neither a generated garment ({', '.join(GENERATORS)}) nor an .obj or "
        ".yaml file"
    )


# ---------------------------------------------------------------------------------------------
# Pictures
# ---------------------------------------------------------------------------------------------


def render_garment(
    garment: Garment,
    path,
    positions: np.ndarray | None = None,
    title: str | None = None,
    pinned: np.ndarray | None = None,
) -> None:
    """Draw the garment, shaded, from the front and from a three-quarter view, into a PNG.

    positions: (N, 3) [m] vertex positions to draw (default: the rest shape). Loops are drawn
    as coloured lines, pinned vertices (default `garment.pinned_indices()`) as black dots.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    points = garment.vertices if positions is None else np.asarray(positions).reshape(-1, 3)
    pinned = garment.pinned_indices() if pinned is None else pinned
    triangles = points[garment.faces]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    light = np.array([-0.4, -0.8, 0.6])
    light /= np.linalg.norm(light)
    # Two-sided diffuse shading: cloth is seen from both sides.
    intensity = 0.35 + 0.65 * np.abs(normals @ light)
    base = np.array([0.35, 0.55, 0.85])
    colours = np.clip(intensity[:, None] * base, 0.0, 1.0)
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2.0, np.max(high - low) / 2.0 * 1.05
    views = (
        (8, -90, "front (looking along +y)"),
        (25, -50, "three-quarter view"),
        (88, -90, "from above"),
    )
    figure = plt.figure(figsize=(16, 5.8), dpi=100)
    for column, (elevation, azimuth, label) in enumerate(views):
        axes = figure.add_subplot(1, len(views), column + 1, projection="3d")
        # Draw in insertion order, so loops and pins stay visible over the cloth.
        axes.computed_zorder = False
        axes.add_collection3d(
            Poly3DCollection(
                triangles, facecolors=colours, edgecolors=(0, 0, 0, 0.08), linewidths=0.2
            )
        )
        cmap = plt.get_cmap("tab10")
        for number, (name, ring) in enumerate(garment.loops.items()):
            closed = points[np.append(ring, ring[0])]
            axes.plot(*closed.T, color=cmap(number % 10), linewidth=2.0, label=name)
        if len(pinned):
            axes.scatter(*points[pinned].T, color="black", s=6, label="pinned", depthshade=False)
        axes.set_xlim(centre[0] - half, centre[0] + half)
        axes.set_ylim(centre[1] - half, centre[1] + half)
        axes.set_zlim(centre[2] - half, centre[2] + half)
        axes.set_box_aspect((1, 1, 1))
        axes.view_init(elev=elevation, azim=azimuth)
        axes.set_xlabel("x [m]")
        axes.set_ylabel("y [m]")
        axes.set_zlabel("z [m]")
        axes.set_title(label, fontsize=9)
        if column == len(views) - 1:
            axes.legend(loc="upper left", fontsize=7, bbox_to_anchor=(1.0, 1.0))
    figure.suptitle(
        title or f"{garment.name}: {garment.num_vertices} vertices, {len(garment.faces)} triangles"
    )
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


def garment_summary(garment: Garment) -> dict:
    """Counts, loops (number, name, vertex count, centroid [m], open or seam), pins, route."""
    boundary = set(garment.boundary_loop_names())
    return {
        "name": garment.name,
        "vertices": garment.num_vertices,
        "faces": len(garment.faces),
        "loops": [
            {
                "number": number,
                "name": name,
                "vertex_count": len(ring),
                "centroid": [round(float(c), 6) for c in garment.loop_centroid(name)],
                "kind": "boundary" if name in boundary else "seam",
            }
            for number, (name, ring) in enumerate(garment.loops.items())
        ],
        "pin_sets": {name: len(indices) for name, indices in garment.pin_sets.items()},
        "route": garment.route,
        "pinned": garment.pinned,
        "material": garment.material,
    }


def _print_summary(summary: dict) -> None:
    print(f"{summary['name']}: {summary['vertices']} vertices, {summary['faces']} faces")
    print(f"{'loop':>4}  {'name':<22} {'vertices':>8}  {'kind':<8}  centroid [m]")
    for loop in summary["loops"]:
        x, y, z = loop["centroid"]
        print(
            f"{loop['number']:>4}  {loop['name']:<22} {loop['vertex_count']:>8}  "
            f"{loop['kind']:<8}  ({x:+.4f}, {y:+.4f}, {z:+.4f})"
        )
    for name, count in summary["pin_sets"].items():
        print(f"pin set {name}: {count} vertices")
    if summary["route"]:
        print(f"route: {' -> '.join(summary['route'])}")
    if summary["pinned"]:
        print(f"pinned: {', '.join(summary['pinned'])}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m models.garments", description=__doc__.split("\n")[0]
    )
    commands = parser.add_subparsers(dest="command", required=True)
    inspect = commands.add_parser("inspect", help="print vertex/face counts and the loops")
    inspect.add_argument("garment", help="an .obj or .yaml file, or tube|jacket|shorts|tshirt")
    inspect.add_argument("--json", action="store_true", help="print one JSON object")
    render = commands.add_parser("render", help="draw the garment and its loops into a PNG")
    render.add_argument("garment", help="an .obj or .yaml file, or tube|jacket|shorts|tshirt")
    render.add_argument("--output", required=True, help="PNG path")
    arguments = parser.parse_args(argv)
    try:
        garment = load_garment(arguments.garment)
    except GarmentError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if arguments.command == "inspect":
        summary = garment_summary(garment)
        if arguments.json:
            print(json.dumps(summary))
        else:
            _print_summary(summary)
    else:
        render_garment(garment, arguments.output)
        print(f"wrote {arguments.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
