"""Checks that a triangle mesh is usable cloth, and its open boundary loops."""

import numpy as np
import trimesh


class GarmentError(ValueError):
    """A garment mesh or garment description that cannot be used as cloth."""


# A triangle counts as degenerate when its height is below this fraction of the mesh's longest
# edge: a needle or a point at any scale the mesh is drawn in (trimesh's own default, 1e-8 m,
# is an absolute length and would pass a needle of a millimetre-scale mesh drawn in metres).
_DEGENERATE_RELATIVE_HEIGHT = 1e-6


def as_trimesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """The arrays as a trimesh, unchanged (no merging, reordering or repair)."""
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)


def boundary_edges(mesh: trimesh.Trimesh) -> np.ndarray:
    """Directed boundary edges (B, 2) of a mesh: the edges that only one triangle uses, in the
    direction of that triangle."""
    return mesh.edges[trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)]


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Open boundary loops of a triangle mesh, each an ordered closed ring of vertex indices.

    faces: (F, 3) int vertex indices. A boundary edge is used by exactly one triangle; each
    ring follows the direction of its triangles' edges and starts at its smallest vertex index.
    Rings are returned sorted by their first vertex. Raises GarmentError where a vertex has
    more than two boundary edges (two openings touching at a point), which makes rings ambiguous.
    """
    faces = np.asarray(faces, dtype=np.int64)
    boundary = boundary_edges(as_trimesh(np.zeros((int(faces.max()) + 1, 3)), faces))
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
    mesh = as_trimesh(vertices, faces)
    longest = float(mesh.edges_unique_length.max())
    degenerate = np.flatnonzero(
        ~mesh.nondegenerate_faces(height=_DEGENERATE_RELATIVE_HEIGHT * longest)
    )
    if len(degenerate):
        raise GarmentError(
            f"{label} has {len(degenerate)} degenerate triangles (zero area or repeated "
            f"vertices), e.g. triangle {int(degenerate[0])} = {faces[degenerate[0]].tolist()}"
        )
    counts = np.bincount(mesh.edges_unique_inverse)
    if np.any(counts > 2):
        example = mesh.edges_unique[np.argmax(counts)]
        raise GarmentError(
            f"{label} is non-manifold: {int(np.sum(counts > 2))} edges are shared by more than "
            f"two triangles, e.g. the edge between vertices {example.tolist()}"
        )
    if not mesh.is_winding_consistent:
        raise GarmentError(
            f"{label} has inconsistent winding: neighbouring triangles traverse a shared edge in "
            "the same direction (or the surface is not orientable)"
        )
    if mesh.body_count > 1:
        labels = trimesh.graph.connected_component_labels(mesh.edges_unique, len(vertices))
        sizes = np.sort(np.bincount(labels))[::-1]
        raise GarmentError(
            f"{label} is in {mesh.body_count} pieces (connected parts of {sizes[:5].tolist()} "
            "vertices); a garment must be one connected piece (were UV seams merged?)"
        )
