"""Mesh topology of the XPBD cloth: masses, constraint layout, graph colours and tethers.

Built once per garment (the builder, apart from the step kernels of
`systems.cloth_kernels`, as Newton keeps its model builder apart from its solvers):

- masses: area density times a third of the area of every adjacent triangle, lumped on the
  vertices;
- stretch constraints: the unique mesh edges; bending constraints: distance constraints
  between the two opposite vertices of every pair of adjacent triangles (they also resist
  shear);
- each constraint set sorted by graph colour (constraints of one colour share no
  particle), which fixes the Gauss-Seidel order, keeps consecutive updates independent
  and lets the numpy reference vectorize each colour exactly;
- tethers (long-range attachments, as in PhysX cloth): every free particle that the mesh
  connects to a pinned one, its nearest pinned particle along mesh edges and that
  edge-path length;
- `SubstepConstraints`: both constraint sets as one array in their sweep order (bending
  first), with the per-end XPBD correction shares of one substep length, computed once
  per simulator.

Arrays: positions `(N, 3)` float64 [m]; index arrays int64; the sweep's particle offsets
uint32 `LANES * index` into the step kernels' padded flat positions.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse
from numba import njit
from scipy.sparse.csgraph import dijkstra

# Largest number of graph colours of one constraint set (one bit per colour per particle).
_MAX_COLOURS = 64
# Largest (bending interval x substep x angular frequency of the stiffest bending
# constraint) at which bending is solved less often than every substep.
SOFT_BENDING_LIMIT = 1.0
# Within a step the substep kernels keep the positions padded to (x, y, z, 0) per particle,
# so that the constraint sweep moves a particle with one vector load and one store.
LANES = 4


class ParticleArrays(NamedTuple):
    """What the step kernels read of every particle: mass (N,) [kg], inverse_mass (N,)
    [1/kg] (0 if pinned), pinned_indices (P,) int64 sorted, rest_positions (N, 3) [m]."""

    mass: np.ndarray
    inverse_mass: np.ndarray
    pinned_indices: np.ndarray
    rest_positions: np.ndarray


class TetherArrays(NamedTuple):
    """Tethers (T,): free particle, its anchor (a pinned particle), length [m]."""

    particle: np.ndarray
    anchor: np.ndarray
    length: np.ndarray


class ConstraintSweep(NamedTuple):
    """The distance constraints of one substep in their Gauss-Seidel order (see
    `SubstepConstraints`): offset_i, offset_j (M,) uint32, rest (M,) [m], share_i,
    share_j (M,) [-], num_bending and bending_interval."""

    offset_i: np.ndarray
    offset_j: np.ndarray
    rest: np.ndarray
    share_i: np.ndarray
    share_j: np.ndarray
    num_bending: int
    bending_interval: int


@dataclass(frozen=True)
class ClothTopology:
    """Constraint layout and masses of one cloth mesh, precomputed once.

    Attributes:
        rest_positions: (N, 3) [m] the mesh as given.
        mass: (N,) [kg] lumped vertex masses (area density times a third of the area of
            every adjacent triangle).
        inverse_mass: (N,) [1/kg], 0 for pinned particles.
        pinned_indices: (P,) int64 sorted indices of the pinned particles.
        stretch_i, stretch_j, stretch_rest: (E,) the unique mesh edges [m], by colour.
        stretch_colour_offsets: (n + 1,) colour c owns `offsets[c]:offsets[c + 1]`.
        bending_i, bending_j, bending_rest, bending_colour_offsets: the same for the
            opposite-vertex pairs of adjacent triangles.
        tether_particle, tether_anchor, tether_length: (T,) free particle, its nearest
            pinned particle along mesh edges, and that edge-path length [m].
    """

    rest_positions: np.ndarray
    mass: np.ndarray
    inverse_mass: np.ndarray
    pinned_indices: np.ndarray
    stretch_i: np.ndarray
    stretch_j: np.ndarray
    stretch_rest: np.ndarray
    stretch_colour_offsets: np.ndarray
    bending_i: np.ndarray
    bending_j: np.ndarray
    bending_rest: np.ndarray
    bending_colour_offsets: np.ndarray
    tether_particle: np.ndarray
    tether_anchor: np.ndarray
    tether_length: np.ndarray

    @property
    def num_particles(self) -> int:
        return self.rest_positions.shape[0]

    @property
    def particles(self) -> ParticleArrays:
        return ParticleArrays(
            self.mass, self.inverse_mass, self.pinned_indices, self.rest_positions
        )

    @property
    def tethers(self) -> TetherArrays:
        return TetherArrays(self.tether_particle, self.tether_anchor, self.tether_length)


def mesh_edges_with_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E, 2) int64, each row sorted (rows in lexicographic
    order), of triangles `faces` (F, 3), and how many triangles use each (E,) (1 on an
    open boundary)."""
    faces = np.asarray(faces, dtype=np.int64)
    pairs = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0, return_counts=True)


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (E, 2) int64 of `faces` (see `mesh_edges_with_counts`)."""
    return mesh_edges_with_counts(faces)[0]


def bending_pairs(faces: np.ndarray) -> np.ndarray:
    """Opposite-vertex pairs (B, 2) int64 of every two triangles sharing an edge.

    Pairs that are mesh edges themselves or repeat are dropped; at an edge shared by more
    than two triangles, consecutive triangles are paired.
    """
    half_edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    opposite = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    keys = np.sort(half_edges, axis=1)
    order = np.lexsort((keys[:, 1], keys[:, 0]))
    keys, opposite = keys[order], opposite[order]
    same = np.all(keys[1:] == keys[:-1], axis=1)
    pairs = np.stack([opposite[:-1][same], opposite[1:][same]], axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    if pairs.size == 0:
        return np.zeros((0, 2), np.int64)
    pairs = np.unique(np.sort(pairs, axis=1), axis=0).astype(np.int64)
    edges = mesh_edges(faces)
    stride = int(max(pairs.max(), edges.max())) + 1
    is_edge = np.isin(pairs[:, 0] * stride + pairs[:, 1], edges[:, 0] * stride + edges[:, 1])
    return pairs[~is_edge]


@njit(cache=True)
def _greedy_colours(pairs: np.ndarray, num_particles: int) -> np.ndarray:
    """Colour of each constraint (smallest colour free at both of its particles); -1 if
    more than 64 colours would be needed."""
    used = np.zeros(num_particles, np.int64)
    colours = np.empty(pairs.shape[0], np.int64)
    for c in range(pairs.shape[0]):
        i, j = pairs[c, 0], pairs[c, 1]
        taken = used[i] | used[j]
        colour = 0
        while colour < _MAX_COLOURS and (taken >> colour) & 1:
            colour += 1
        if colour == _MAX_COLOURS:
            colours[c] = -1
            continue
        colours[c] = colour
        used[i] |= np.int64(1) << colour
        used[j] |= np.int64(1) << colour
    return colours


def colour_sorted(
    pairs: np.ndarray, vertices: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Constraint pairs (M, 2) sorted by graph colour: (i, j, rest lengths, offsets)."""
    colours = _greedy_colours(pairs, vertices.shape[0])
    if np.any(colours < 0):
        raise ValueError(f"the cloth mesh needs more than {_MAX_COLOURS} constraint colours")
    order = np.argsort(colours, kind="stable")
    counts = np.bincount(colours, minlength=int(colours.max(initial=-1)) + 1)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    sorted_pairs = pairs[order]
    i = np.ascontiguousarray(sorted_pairs[:, 0])
    j = np.ascontiguousarray(sorted_pairs[:, 1])
    return i, j, np.linalg.norm(vertices[i] - vertices[j], axis=1), offsets


def geodesic_tethers(
    vertices: np.ndarray, edges: np.ndarray, pinned: np.ndarray, inverse_mass: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(particle, nearest pinned anchor, edge-path length [m]) of every free particle that
    the mesh connects to a pinned one."""
    if pinned.size == 0:
        empty = np.zeros(0, np.int64)
        return empty, empty.copy(), np.zeros(0)
    lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    num = vertices.shape[0]
    graph = scipy.sparse.coo_matrix((lengths, (edges[:, 0], edges[:, 1])), shape=(num, num))
    distance, _, source = dijkstra(
        graph.tocsr(), directed=False, indices=pinned, min_only=True, return_predecessors=True
    )
    particle = np.flatnonzero(np.isfinite(distance) & (inverse_mass > 0))
    return particle.astype(np.int64), source[particle].astype(np.int64), distance[particle]


def build_topology(
    vertices: np.ndarray, faces: np.ndarray, pinned_indices: np.ndarray, area_density: float
) -> ClothTopology:
    """Precompute the constraints, colours, tethers and masses of a triangle mesh.

    Args:
        vertices: (N, 3) [m] rest positions.
        faces: (F, 3) integer vertex indices.
        pinned_indices: (P,) indices of particles pinned to their targets.
        area_density: [kg/m^2].

    Raises:
        ValueError: for empty, non-finite or out-of-range input, or triangles of zero area.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    pinned = np.unique(np.asarray(pinned_indices, dtype=np.int64).reshape(-1))
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] == 0:
        raise ValueError(f"vertices must have shape (N, 3) with N > 0, got {vertices.shape}")
    if not np.all(np.isfinite(vertices)):
        raise ValueError("vertices contain non-finite values")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] == 0:
        raise ValueError(f"faces must have shape (F, 3) with F > 0, got {faces.shape}")
    if not np.issubdtype(faces.dtype, np.integer):
        raise ValueError(f"faces must be integers, got {faces.dtype}")
    faces = faces.astype(np.int64)
    num = vertices.shape[0]
    if faces.min() < 0 or faces.max() >= num:
        raise ValueError(f"faces index vertices outside [0, {num})")
    if pinned.size and (pinned[0] < 0 or pinned[-1] >= num):
        raise ValueError(f"pinned indices outside [0, {num})")
    if not area_density > 0:
        raise ValueError(f"area_density must be > 0, got {area_density}")

    corners = vertices[faces]
    areas = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    if np.any(areas <= 1e-12):
        raise ValueError(f"{int(np.sum(areas <= 1e-12))} degenerate (zero-area) triangles")
    mass = area_density * np.bincount(faces.reshape(-1), np.repeat(areas / 3.0, 3), minlength=num)
    if np.any(mass <= 0):
        raise ValueError(f"{int(np.sum(mass <= 0))} vertices belong to no triangle")
    inverse_mass = 1.0 / mass
    inverse_mass[pinned] = 0.0

    edges = mesh_edges(faces)
    stretch = colour_sorted(edges, vertices)
    bending = colour_sorted(bending_pairs(faces), vertices)
    tether = geodesic_tethers(vertices, edges, pinned, inverse_mass)
    return ClothTopology(
        rest_positions=vertices.copy(),
        mass=mass,
        inverse_mass=inverse_mass,
        pinned_indices=pinned,
        stretch_i=stretch[0],
        stretch_j=stretch[1],
        stretch_rest=stretch[2],
        stretch_colour_offsets=stretch[3],
        bending_i=bending[0],
        bending_j=bending[1],
        bending_rest=bending[2],
        bending_colour_offsets=bending[3],
        tether_particle=tether[0],
        tether_anchor=tether[1],
        tether_length=tether[2],
    )


@dataclass(frozen=True)
class SubstepConstraints:
    """The bending then the stretch constraints of a `ClothTopology` in their Gauss-Seidel
    order (each set by colour), with the XPBD correction shares of one substep length.

    Attributes (`sweep`, a `ConstraintSweep` the step kernel takes as it is):
        offset_i, offset_j: (M,) uint32 offsets `LANES * particle index` of the two ends in
            the padded flat positions of a step (unsigned: no negative-index handling in
            the hot loop).
        rest: (M,) [m] rest lengths.
        share_i, share_j: (M,) [-] `w_i / (w_i + w_j + alpha / h^2)` and the same for j, the
            part of the correction each end takes (0 where both ends are pinned); for the
            bending constraints `alpha_bend / (k h^2)` (see `substep_constraints`).
        num_bending: the first `num_bending` constraints are the bending ones.
        bending_interval: k, the bending constraints are solved in substeps 0, k, 2k, ...
        substep, substeps, stretch_compliance, bending_compliance, max_bending_interval:
            [s], [-], [m/N], [m/N], [-] what the shares were computed for.
    """

    sweep: ConstraintSweep
    substep: float
    substeps: int
    stretch_compliance: float
    bending_compliance: float
    max_bending_interval: int

    @property
    def bending_interval(self) -> int:
        return self.sweep.bending_interval

    def matches(
        self,
        substep: float,
        substeps: int,
        stretch_compliance: float,
        bending_compliance: float,
        max_bending_interval: int,
    ) -> bool:
        """Whether the shares are those of `substeps` substeps of `substep` [s], these
        compliances [m/N] and this largest bending interval."""
        return (
            self.substep == substep
            and self.substeps == substeps
            and self.stretch_compliance == stretch_compliance
            and self.bending_compliance == bending_compliance
            and self.max_bending_interval == max_bending_interval
        )


def soft_bending_interval(
    topology: ClothTopology,
    substep: float,
    bending_compliance: float,
    substeps: int,
    max_interval: int,
) -> int:
    """The largest k <= `max_interval` dividing `substeps` for which the bending constraints
    can be solved once every k substeps of `substep` [s]: k h times the angular frequency
    `sqrt((w_i + w_j) / alpha_bend)` [1/s] of the stiffest bending constraint stays within
    `SOFT_BENDING_LIMIT`. Beyond it the once-every-k impulse no longer approximates k small
    ones (a jacket's bending at 1e-2 m/N gains energy at k = 2); 1 for rigid bending."""
    if max_interval < 1:
        raise ValueError(f"max_interval must be >= 1, got {max_interval}")
    if bending_compliance <= 0 or topology.bending_i.shape[0] == 0:
        return 1
    inverse_mass = topology.inverse_mass
    stiffest = np.max(inverse_mass[topology.bending_i] + inverse_mass[topology.bending_j])
    frequency = np.sqrt(stiffest / bending_compliance)
    for k in range(min(max_interval, substeps), 1, -1):
        if substeps % k == 0 and frequency * k * substep <= SOFT_BENDING_LIMIT:
            return k
    return 1


def substep_constraints(
    topology: ClothTopology,
    substep: float,
    stretch_compliance: float,
    bending_compliance: float,
    substeps: int = 1,
    max_bending_interval: int = 1,
) -> SubstepConstraints:
    """Precompute the constraint sweep of `topology` for substeps of `substep` [s] and the
    compliances [m/N] (computed once per simulator rather than once per step), with the
    bending constraints solved once every `soft_bending_interval` substeps.

    A bending constraint solved once every k substeps must deliver the impulse of k
    substeps in one: its shares use `alpha_bend / (k h^2)` (in the soft limit the
    correction is then k times that of one substep, and so is the velocity change
    `correction / h`). With `alpha_bend / (k h)^2`, the impulse would be k times too large
    and pump energy into the cloth.
    """
    if LANES * topology.num_particles > np.iinfo(np.uint32).max:
        raise ValueError(f"at most {np.iinfo(np.uint32).max // LANES} particles")
    interval = soft_bending_interval(
        topology, substep, bending_compliance, substeps, max_bending_interval
    )
    inverse_mass = topology.inverse_mass
    bending = _correction_weights(
        inverse_mass,
        topology.bending_i,
        topology.bending_j,
        bending_compliance / (interval * substep**2),
    )
    stretch = _correction_weights(
        inverse_mass, topology.stretch_i, topology.stretch_j, stretch_compliance / substep**2
    )
    sweep = ConstraintSweep(
        offset_i=LANES * np.concatenate([topology.bending_i, topology.stretch_i]).astype(np.uint32),
        offset_j=LANES * np.concatenate([topology.bending_j, topology.stretch_j]).astype(np.uint32),
        rest=np.concatenate([topology.bending_rest, topology.stretch_rest]),
        share_i=np.concatenate([bending[0], stretch[0]]),
        share_j=np.concatenate([bending[1], stretch[1]]),
        num_bending=int(topology.bending_i.shape[0]),
        bending_interval=int(interval),
    )
    return SubstepConstraints(
        sweep=sweep,
        substep=float(substep),
        substeps=int(substeps),
        stretch_compliance=float(stretch_compliance),
        bending_compliance=float(bending_compliance),
        max_bending_interval=int(max_bending_interval),
    )


@njit(cache=True)
def _correction_weights(inverse_mass, con_i, con_j, alpha_tilde):
    """Shares `w_i / (w_i + w_j + alpha / h^2)` of the XPBD correction each end of every
    distance constraint takes (0 where both ends are pinned and rigid)."""
    share_i = np.empty(con_i.shape[0])
    share_j = np.empty(con_i.shape[0])
    for c in range(con_i.shape[0]):
        wi = inverse_mass[con_i[c]]
        wj = inverse_mass[con_j[c]]
        denominator = wi + wj + alpha_tilde
        share_i[c] = wi / denominator if denominator > 0.0 else 0.0
        share_j[c] = wj / denominator if denominator > 0.0 else 0.0
    return share_i, share_j
