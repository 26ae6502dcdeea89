"""Numerical kernels of the position-based-dynamics (XPBD) cloth; no Drake types.

Model (after Macklin et al., "Small steps in physics simulation", 2019, and the constraint
set of PhysX cloth): every time step `dt` [s] is split into `substeps` substeps of length
`h = dt / substeps`, each with one Gauss-Seidel sweep:

1. pinned particles move to their targets, interpolated linearly over the step;
2. free particles: `v += g h`, `v *= exp(-damping h)`, `x += v h`;
3. bending: distance constraints between the two opposite vertices of every pair of
   adjacent triangles (they also resist shear), XPBD with lambda starting at 0,
   `dlambda = -C / (w_i + w_j + alpha_bend / (k h^2))`, solved in every k-th substep
   only (k = 1, every substep, by default; a larger k is allowed only for soft bending,
   see `soft_bending_interval`; the k in the compliance keeps the impulse that of k
   substeps);
4. stretch: the same on the mesh edges with `alpha_stretch`. Bending and stretch
   constraints are each sorted by graph colour (constraints of one colour share no
   particle), which fixes the Gauss-Seidel order, keeps consecutive updates independent
   (fast), and lets the numpy reference vectorize each colour exactly. The compiled step
   sweeps both sets as one array (`SubstepConstraints`, bending first) whose per-end
   shares `w_i / (w_i + w_j + alpha / h^2)` are computed once per simulator;
5. tethers (long-range attachments, as in PhysX cloth): a free particle that the mesh
   connects to a pinned particle stays within its rest geodesic (shortest edge path)
   distance of the nearest pinned particle, which stops stretch accumulating down a
   hanging garment;
6. self-collision (optional): particle pairs closer than `self_collision_distance` are
   pushed apart (Jacobi, averaged per particle). Candidate pairs come from a uniform grid
   built once per step, with a search radius that covers the motion during the step up to
   a closing speed of half a collision distance per step;
   pairs closer than 3 collision distances in the rest mesh are never candidates;
7. capsule collision: every free particle is pushed out of every capsule to the distance
   `radius + thickness` from its axis (only particles that can reach the capsule during
   the step, chosen once per step, are examined), the capsule being interpolated linearly
   between its pose at the start and at the end of the step (so it moves a small fraction
   of its radius per substep and cannot tunnel), then Coulomb friction at position level:
   the tangential displacement relative to the capsule surface is removed if it is below
   `friction * penetration` (static), else shortened by that amount (kinetic). Overlap
   that already existed at the substep's start (a limb placed into the cloth) is removed
   without velocity, so it does not fling the cloth;
8. `v = (x - x_before_substep) / h`.

Contact forces: a capsule correction `dx` [m] of particle `i` in a substep changes its
velocity by `dx / h`, an impulse `m_i dx / h` [N s]. The contact force [N] reported for the
step is the sum of those impulses over the substeps (normal and friction parts, not the
velocity-free removal of pre-existing overlap) divided by `dt`: the mean force the limb
exerts on the particle during the step. A particle resting on a static capsule under
gravity thus reports `m_i g`.

Arrays: positions/velocities `(N, 3)` float64 [m], [m/s]; capsules `(K, 7)` rows
`[a (3), b (3), radius]` [m] in the world frame; index arrays int64. Within a step the
substep kernels work on positions and velocities padded to `(x, y, z, 0)` per particle
(flat `(LANES N,)`, 32-byte aligned), so that a constraint moves each end with one vector
load and store, and on unsigned offsets (no negative-index handling in the hot loops).
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.extending import intrinsic
from scipy.sparse.csgraph import dijkstra

# Largest number of graph colours of one constraint set (one bit per colour per particle).
_MAX_COLOURS = 64
# Self-collision ignores pairs closer than this many collision distances in the rest mesh.
SELF_COLLISION_EXCLUSION = 3.0
# Largest (bending interval x substep x angular frequency of the stiffest bending
# constraint) at which bending is solved less often than every substep.
SOFT_BENDING_LIMIT = 1.0
# The self-collision grid grows its cells so that it never has more cells than this many
# per particle (a cloth spread over a large volume).
_MAX_CELLS_PER_PARTICLE = 16
# Within a step the substep kernels keep the positions padded to (x, y, z, 0) per particle,
# so that the constraint sweep moves a particle with one vector load and one store.
LANES = 4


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


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (E, 2) int64, each row sorted, of triangles `faces` (F, 3)."""
    pairs = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0).astype(np.int64)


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


def tethers(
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
    tether = tethers(vertices, edges, pinned, inverse_mass)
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

    Attributes:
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

    offset_i: np.ndarray
    offset_j: np.ndarray
    rest: np.ndarray
    share_i: np.ndarray
    share_j: np.ndarray
    num_bending: int
    bending_interval: int
    substep: float
    substeps: int
    stretch_compliance: float
    bending_compliance: float
    max_bending_interval: int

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
    return SubstepConstraints(
        offset_i=LANES * np.concatenate([topology.bending_i, topology.stretch_i]).astype(np.uint32),
        offset_j=LANES * np.concatenate([topology.bending_j, topology.stretch_j]).astype(np.uint32),
        rest=np.concatenate([topology.bending_rest, topology.stretch_rest]),
        share_i=np.concatenate([bending[0], stretch[0]]),
        share_j=np.concatenate([bending[1], stretch[1]]),
        num_bending=int(topology.bending_i.shape[0]),
        bending_interval=interval,
        substep=float(substep),
        substeps=int(substeps),
        stretch_compliance=float(stretch_compliance),
        bending_compliance=float(bending_compliance),
        max_bending_interval=int(max_bending_interval),
    )


@njit(cache=True)
def max_edge_strain(
    positions: np.ndarray, edge_i: np.ndarray, edge_j: np.ndarray, rest_lengths: np.ndarray
) -> float:
    """Largest edge strain `length / rest_length - 1` [-] of positions (N, 3) [m]; NaN if
    any edge length is NaN."""
    worst = -1.0
    for e in range(edge_i.shape[0]):
        i, j = edge_i[e], edge_j[e]
        dx = positions[i, 0] - positions[j, 0]
        dy = positions[i, 1] - positions[j, 1]
        dz = positions[i, 2] - positions[j, 2]
        strain = np.sqrt(dx * dx + dy * dy + dz * dz) / rest_lengths[e] - 1.0
        if not strain <= worst:
            worst = strain
    return worst


# reassoc lets the sum below be split over vector lanes (its order does not matter).
@njit(cache=True, fastmath={"reassoc"})
def is_finite_and_slow(positions: np.ndarray, velocities: np.ndarray, max_speed: float) -> bool:
    """True if positions (N, 3) [m] and velocities (N, 3) [m/s] are finite and no particle
    is faster than max_speed [m/s]."""
    x = positions.reshape(-1)
    v = velocities.reshape(-1)
    one, two, three = np.uint64(1), np.uint64(2), np.uint64(3)
    # A NaN or infinity anywhere makes the sum non-finite: one test at the end instead of
    # a branch per value.
    total = 0.0
    fastest2 = 0.0
    for i in range(np.uint64(positions.shape[0])):
        k = three * i
        speed2 = v[k] * v[k] + v[k + one] * v[k + one] + v[k + two] * v[k + two]
        fastest2 = max(fastest2, speed2)
        total += speed2 + x[k] + x[k + one] + x[k + two]
    return np.isfinite(total) and fastest2 <= max_speed * max_speed


@njit(cache=True)
def self_collision_search_radius(
    velocities: np.ndarray, inverse_mass: np.ndarray, dt: float, distance: float
) -> float:
    """Radius [m] within which self-collision candidate pairs are gathered for one step.

    Two particles approach by at most about twice the fastest speed times `dt`; the radius
    adds that to the collision distance, but only between 0.25 and 0.5 collision distances
    (the search costs about the square of the radius): pairs closing faster than
    `distance / (2 dt)` (0.5 m/s for 1 cm and 10 ms) are caught a step late.
    """
    fastest = 0.0
    for i in range(velocities.shape[0]):
        if inverse_mass[i] > 0.0:
            speed2 = velocities[i, 0] ** 2 + velocities[i, 1] ** 2 + velocities[i, 2] ** 2
            if speed2 > fastest:  # a rarely taken branch: no chain of max latencies
                fastest = speed2
    margin = 2.0 * np.sqrt(fastest) * dt
    return distance + min(max(margin, 0.25 * distance), 0.5 * distance)


@njit(cache=True)
def self_collision_pairs(
    positions: np.ndarray,
    rest_positions: np.ndarray,
    search_radius: float,
    exclusion_distance: float,
) -> np.ndarray:
    """Particle pairs (M, 2), i < j, closer than `search_radius` [m] now and at least
    `exclusion_distance` [m] apart in the rest mesh, found with a uniform grid.

    Cells are at least `search_radius` wide, so a pair lies in neighbouring cells; particles
    are sorted by cell (x fastest), so the 3 neighbouring cells along x are one contiguous
    run and a query scans 5 runs (its own row and the 4 rows after it) of a sorted copy of
    the positions.
    """
    num = positions.shape[0]
    low = positions[0].copy()
    high = positions[0].copy()
    for i in range(1, num):
        for d in range(3):
            low[d] = min(low[d], positions[i, d])
            high[d] = max(high[d], positions[i, d])
    cell = search_radius
    volume_cells = 1.0
    for d in range(3):
        volume_cells *= (high[d] - low[d]) / cell + 1.0
    if volume_cells > _MAX_CELLS_PER_PARTICLE * num:
        cell *= (volume_cells / (_MAX_CELLS_PER_PARTICLE * num)) ** (1.0 / 3.0)
    inverse_cell = 1.0 / cell
    dims = np.empty(3, np.int64)
    for d in range(3):
        dims[d] = np.int64((high[d] - low[d]) * inverse_cell) + 1
    nx, ny, nz = dims[0], dims[1], dims[2]
    # Unsigned indices spare the hot loops numba's negative-index handling.
    one, two, three = np.uint64(1), np.uint64(2), np.uint64(3)
    unum = np.uint64(num)
    cell_index = np.empty((num, 3), np.int64)
    flat = np.empty(num, np.uint64)
    # Counting sort, particles of a cell in index order: starts[c + 2] counts cell c; after
    # the prefix sum starts[c + 1] is where cell c begins and serves as its fill cursor,
    # which leaves it at the end of cell c, so starts[c] is where cell c begins. int32 halves
    # the cache footprint of this, the largest array of the search.
    starts = np.zeros(nx * ny * nz + 2, np.int32)
    for i in range(unum):
        for d in range(3):
            cell_index[i, d] = min(np.int64((positions[i, d] - low[d]) * inverse_cell), dims[d] - 1)
        flat[i] = np.uint64((cell_index[i, 2] * ny + cell_index[i, 1]) * nx + cell_index[i, 0])
        starts[flat[i] + two] += 1
    for c in range(one, np.uint64(nx * ny * nz + 1)):
        starts[c + one] += starts[c]
    order = np.empty(num, np.uint64)
    for i in range(unum):
        cursor = flat[i] + one
        order[np.uint64(starts[cursor])] = i
        starts[cursor] += 1
    # Everything the query reads, in sorted order (sequential access), flat (N * 3).
    sorted_cells = np.empty((num, 3), np.int64)
    sorted_positions = np.empty(3 * num)
    sorted_rest = np.empty(3 * num)
    for k in range(unum):
        for d in range(3):
            sorted_cells[k, d] = cell_index[order[k], d]
            sorted_positions[three * k + np.uint64(d)] = positions[order[k], d]
            sorted_rest[three * k + np.uint64(d)] = rest_positions[order[k], d]

    radius2 = search_radius * search_radius
    exclusion2 = exclusion_distance * exclusion_distance
    capacity = 4 * num
    pairs = np.empty((capacity, 2), np.int64)
    count = 0
    for a in range(unum):
        cx, cy, cz = sorted_cells[a, 0], sorted_cells[a, 1], sorted_cells[a, 2]
        x0 = np.uint64(max(cx - 1, 0))
        x1 = np.uint64(min(cx + 1, nx - 1))
        a3 = three * a
        px, py, pz = sorted_positions[a3], sorted_positions[a3 + one], sorted_positions[a3 + two]
        qx, qy, qz = sorted_rest[a3], sorted_rest[a3 + one], sorted_rest[a3 + two]
        # Visiting only b > a yields each pair once; rows before a's own row in the sort
        # order (lower z, or the same z and lower y) hold only b < a and are skipped.
        for z in range(cz, min(cz + 2, nz)):
            for y in range(cy if z == cz else max(cy - 1, 0), min(cy + 2, ny)):
                row = np.uint64((z * ny + y) * nx)
                begin = max(np.uint64(starts[row + x0]), a + one)
                for b in range(begin, np.uint64(starts[row + x1 + one])):
                    b3 = three * b
                    dx = px - sorted_positions[b3]
                    dy = py - sorted_positions[b3 + one]
                    dz = pz - sorted_positions[b3 + two]
                    if dx * dx + dy * dy + dz * dz >= radius2:
                        continue
                    rx = qx - sorted_rest[b3]
                    ry = qy - sorted_rest[b3 + one]
                    rz = qz - sorted_rest[b3 + two]
                    if rx * rx + ry * ry + rz * rz < exclusion2:
                        continue
                    if count == capacity:
                        grown = np.empty((2 * capacity, 2), np.int64)
                        grown[:count] = pairs[:count]
                        pairs = grown
                        capacity *= 2
                    i, j = order[a], order[b]
                    pairs[count, 0] = min(i, j)
                    pairs[count, 1] = max(i, j)
                    count += 1
    return pairs[:count].copy()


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


class _Lanes:
    """LLVM IR for a particle's LANES doubles (numba has no vector types): loads, stores
    and the scalar and lane-wise operations the projections below need."""

    def __init__(self, context, builder, array_type, array_value):
        self.builder = builder
        self.data = context.make_array(array_type)(context, builder, array_value).data
        self.double = ir.DoubleType()
        self.vector = ir.VectorType(self.double, LANES)
        module = builder.module
        self.fma = cgutils.get_or_insert_function(
            module, ir.FunctionType(self.double, [self.double] * 3), "llvm.fma.f64"
        )
        self.fma_lanes = cgutils.get_or_insert_function(
            module, ir.FunctionType(self.vector, [self.vector] * 3), f"llvm.fma.v{LANES}f64"
        )
        self.sqrt = cgutils.get_or_insert_function(
            module, ir.FunctionType(self.double, [self.double]), "llvm.sqrt.f64"
        )

    def pointer(self, offset):
        return self.builder.bitcast(self.builder.gep(self.data, [offset]), self.vector.as_pointer())

    def load(self, pointer):
        # 8-byte alignment declared: correct for any array, fast for 32-byte aligned rows.
        return self.builder.load(pointer, align=8)

    def store(self, value, pointer):
        self.builder.store(value, pointer, align=8)

    def components(self, value):
        return [
            self.builder.extract_element(value, ir.Constant(ir.IntType(32), k)) for k in range(3)
        ]

    def splat(self, value):
        undefined = ir.Constant(self.vector, None)
        first = self.builder.insert_element(undefined, value, ir.Constant(ir.IntType(32), 0))
        zeros = ir.Constant(ir.VectorType(ir.IntType(32), LANES), [0] * LANES)
        return self.builder.shuffle_vector(first, undefined, zeros)

    def constant(self, value):
        return ir.Constant(self.double, value)


def _flat_positions(x) -> bool:
    return isinstance(x, types.Array) and x.ndim == 1 and x.layout == "C"


@intrinsic
def _project_distance(typingctx, x, i, j, rest, share_i, share_j):
    """XPBD projection of one distance constraint with lambda starting at 0: the particles
    at offsets i and j (multiples of LANES) of the padded flat positions x move by their
    shares of `(rest - length)` along it, each with one 4-lane load and store.

    The arithmetic is that of the scalar loop it replaced as compiled with FMA (x86-64
    since Haswell), so results are bit for bit the same; the sweep takes 9% less time:
    `length2 = fma(dz, dz, fma(dx, dx, dy * dy))`, `s = rest / sqrt(length2) - 1`,
    `x_i = fma(share_i * s, d, x_i)`, `x_j = fma(-share_j * s, d, x_j)`; nothing moves if
    `length2 < 1e-24`.
    """
    if not _flat_positions(x):
        return None

    def codegen(context, builder, signature, args):
        x_value, i_value, j_value, rest_value, share_i_value, share_j_value = args
        lanes = _Lanes(context, builder, signature.args[0], x_value)
        pointer_i, pointer_j = lanes.pointer(i_value), lanes.pointer(j_value)
        end_i, end_j = lanes.load(pointer_i), lanes.load(pointer_j)
        d = builder.fsub(end_i, end_j)
        dx, dy, dz = lanes.components(d)
        length2 = builder.call(
            lanes.fma, [dz, dz, builder.call(lanes.fma, [dx, dx, builder.fmul(dy, dy)])]
        )
        degenerate = builder.fcmp_ordered("<", length2, lanes.constant(1e-24))
        with builder.if_then(builder.not_(degenerate), likely=True):
            ratio = builder.fdiv(rest_value, builder.call(lanes.sqrt, [length2]))
            s = builder.fadd(ratio, lanes.constant(-1.0))
            step_i = lanes.splat(builder.fmul(share_i_value, s))
            step_j = lanes.splat(builder.fneg(builder.fmul(share_j_value, s)))
            lanes.store(builder.call(lanes.fma_lanes, [step_i, d, end_i]), pointer_i)
            lanes.store(builder.call(lanes.fma_lanes, [step_j, d, end_j]), pointer_j)
        return context.get_dummy_value()

    return types.void(x, i, j, rest, share_i, share_j), codegen


@intrinsic
def _pull_tether(typingctx, x, i, anchor, length):
    """Move the particle at offset i (a multiple of LANES) of the padded flat positions x
    back to `length` [m] from the one at offset `anchor` if it is farther, with one 4-lane
    load and store. Bit for bit the scalar code's (no fused operations):
    `distance2 = (dx * dx + dy * dy) + dz * dz`, `x_i += (length / sqrt(distance2) - 1) d`.
    """
    if not _flat_positions(x):
        return None

    def codegen(context, builder, signature, args):
        x_value, i_value, anchor_value, length_value = args
        lanes = _Lanes(context, builder, signature.args[0], x_value)
        pointer_i = lanes.pointer(i_value)
        end_i = lanes.load(pointer_i)
        d = builder.fsub(end_i, lanes.load(lanes.pointer(anchor_value)))
        dx, dy, dz = lanes.components(d)
        distance2 = builder.fadd(
            builder.fadd(builder.fmul(dx, dx), builder.fmul(dy, dy)), builder.fmul(dz, dz)
        )
        slack = builder.fcmp_ordered("<=", distance2, builder.fmul(length_value, length_value))
        with builder.if_then(builder.not_(slack), likely=False):
            ratio = builder.fdiv(length_value, builder.call(lanes.sqrt, [distance2]))
            s = lanes.splat(builder.fadd(ratio, lanes.constant(-1.0)))
            lanes.store(builder.fadd(end_i, builder.fmul(s, d)), pointer_i)
        return context.get_dummy_value()

    return types.void(x, i, anchor, length), codegen


@njit(cache=True)
def _solve_distance_constraints(x, offset_i, offset_j, rest, share_i, share_j, first):
    """One Gauss-Seidel sweep of XPBD distance constraints `first:` (see
    `_project_distance`) over the padded flat positions x (LANES N,) [m]."""
    for c in range(np.uint64(first), np.uint64(offset_i.shape[0])):
        _project_distance(
            x, np.uint64(offset_i[c]), np.uint64(offset_j[c]), rest[c], share_i[c], share_j[c]
        )


@njit(cache=True)
def _solve_tethers(x, particle, anchor, length):
    """Pull each tethered particle back within its tether length of its anchor (see
    `_pull_tether`; `x`: the padded flat positions (LANES N,) [m])."""
    lanes = np.uint64(LANES)
    for t in range(np.uint64(particle.shape[0])):
        _pull_tether(x, lanes * np.uint64(particle[t]), lanes * np.uint64(anchor[t]), length[t])


@njit(cache=True)
def _separate_pairs(x, inverse_mass, pairs, distance, shift, count):
    """Jacobi pass pushing candidate pairs apart to `distance`, averaged per particle.

    `x` is the padded flat positions (LANES N,) [m]; `shift` (LANES N,) and `count` (N,)
    are zero on entry and left zero on return (only the pairs' particles are touched, so
    the pass costs nothing for the rest of the cloth)."""
    one, two, lanes = np.uint64(1), np.uint64(2), np.uint64(LANES)
    for p in range(np.uint64(pairs.shape[0])):
        i = np.uint64(pairs[p, 0])
        j = np.uint64(pairs[p, 1])
        i4 = lanes * i
        j4 = lanes * j
        dx = x[i4] - x[j4]
        dy = x[i4 + one] - x[j4 + one]
        dz = x[i4 + two] - x[j4 + two]
        length2 = dx * dx + dy * dy + dz * dz
        if length2 >= distance * distance or length2 < 1e-24:
            continue
        wi = inverse_mass[i]
        wj = inverse_mass[j]
        if wi + wj <= 0.0:
            continue
        length = np.sqrt(length2)
        s = (distance - length) / ((wi + wj) * length)
        shift[i4] += wi * s * dx
        shift[i4 + one] += wi * s * dy
        shift[i4 + two] += wi * s * dz
        shift[j4] -= wj * s * dx
        shift[j4 + one] -= wj * s * dy
        shift[j4 + two] -= wj * s * dz
        count[i] += 1
        count[j] += 1
    for p in range(np.uint64(pairs.shape[0])):
        for end in range(2):
            i = np.uint64(pairs[p, end])
            if count[i] > 0:
                for d in range(3):
                    k = lanes * i + np.uint64(d)
                    x[k] += shift[k] / count[i]
                    shift[k] = 0.0
                count[i] = 0


@njit(cache=True)
def _axis_normal(sx, sy, sz):
    """Unit normal of segment direction (sx, sy, sz) nearest to +z (x for a vertical
    segment, z for a point): where a particle exactly on a capsule axis leaves."""
    length2 = sx * sx + sy * sy + sz * sz
    if length2 <= 1e-24:
        return 0.0, 0.0, 1.0
    inverse = 1.0 / np.sqrt(length2)
    ux, uy, uz = sx * inverse, sy * inverse, sz * inverse
    nx, ny, nz = -uz * ux, -uz * uy, 1.0 - uz * uz
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    if norm < 1e-9:
        return 1.0, 0.0, 0.0
    return nx / norm, ny / norm, nz / norm


@njit(cache=True)
def capsule_candidates(
    positions: np.ndarray,
    velocities: np.ndarray,
    inverse_mass: np.ndarray,
    capsules_start: np.ndarray,
    capsules_end: np.ndarray,
    thickness: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Free particles that may touch each capsule during a step: (K, N) indices, the first
    `counts[k]` of row k valid, and counts (K,).

    A candidate lies, at the step's start, in the bounding box of the capsule's start and end
    poses grown by radius + thickness + a margin: the fastest particle's travel in the step
    plus 1 cm (cloth dragged by another capsule at up to 1 m/s more than that).
    """
    num = positions.shape[0]
    fastest2 = 0.0
    for i in range(num):
        speed2 = velocities[i, 0] ** 2 + velocities[i, 1] ** 2 + velocities[i, 2] ** 2
        if speed2 > fastest2:
            fastest2 = speed2
    margin = np.sqrt(fastest2) * dt + 0.01
    num_caps = capsules_start.shape[0]
    candidates = np.empty((num_caps, num), np.int64)
    counts = np.zeros(num_caps, np.int64)
    # boxes[k] = [low (3), high (3)]; one pass over the particles tests every box.
    boxes = np.empty((num_caps, 6))
    for k in range(num_caps):
        grow = max(capsules_start[k, 6], capsules_end[k, 6]) + thickness + margin
        for d in range(3):
            ends = (
                capsules_start[k, d],
                capsules_start[k, 3 + d],
                capsules_end[k, d],
                capsules_end[k, 3 + d],
            )
            boxes[k, d] = min(ends) - grow
            boxes[k, 3 + d] = max(ends) + grow
    # Most particles are far from the limb: one test against the union of the boxes first.
    union = np.empty(6)
    for d in range(3):
        union[d] = np.min(boxes[:, d]) if num_caps > 0 else np.inf
        union[3 + d] = np.max(boxes[:, 3 + d]) if num_caps > 0 else -np.inf
    for i in range(num):
        if inverse_mass[i] <= 0.0:
            continue
        x, y, z = positions[i, 0], positions[i, 1], positions[i, 2]
        if not (
            (x >= union[0])
            & (y >= union[1])
            & (z >= union[2])
            & (x <= union[3])
            & (y <= union[4])
            & (z <= union[5])
        ):
            continue
        for k in range(num_caps):
            inside = (
                (x >= boxes[k, 0])
                & (y >= boxes[k, 1])
                & (z >= boxes[k, 2])
                & (x <= boxes[k, 3])
                & (y <= boxes[k, 4])
                & (z <= boxes[k, 5])
            )
            candidates[k, counts[k]] = i
            counts[k] += inside
    return candidates, counts


@njit(cache=True)
def _collide_capsules(
    x_flat,
    x0_flat,
    mass,
    inverse_mass,
    caps_now,
    caps_before,
    thickness,
    friction,
    impulses,
    candidates,
    num_candidates,
):
    """Push the candidate particles of every capsule (see `capsule_candidates`) out of it
    with friction; add m * correction to impulses, leaving out (and from the velocity) the
    overlap already present at the substep's start. Positions, substep start and impulses
    are padded flat (LANES N,) arrays."""
    one, two, lanes = np.uint64(1), np.uint64(2), np.uint64(LANES)
    num_caps = caps_now.shape[0]
    for k in range(num_caps):
        ax, ay, az = caps_now[k, 0], caps_now[k, 1], caps_now[k, 2]
        sx, sy, sz = caps_now[k, 3] - ax, caps_now[k, 4] - ay, caps_now[k, 5] - az
        reach = caps_now[k, 6] + thickness
        length2 = sx * sx + sy * sy + sz * sz
        inverse_length2 = 1.0 / length2 if length2 > 1e-24 else 0.0
        bx, by, bz = caps_before[k, 0], caps_before[k, 1], caps_before[k, 2]
        tx_, ty_, tz_ = caps_before[k, 3] - bx, caps_before[k, 4] - by, caps_before[k, 5] - bz
        before2 = tx_ * tx_ + ty_ * ty_ + tz_ * tz_
        inverse_before2 = 1.0 / before2 if before2 > 1e-24 else 0.0
        reach_before = caps_before[k, 6] + thickness
        for c in range(np.uint64(num_candidates[k])):
            i = np.uint64(candidates[k, c])
            ix, iy, iz = lanes * i, lanes * i + one, lanes * i + two
            x, y, z = x_flat[ix], x_flat[iy], x_flat[iz]
            px, py, pz = x - ax, y - ay, z - az
            u = min(max((px * sx + py * sy + pz * sz) * inverse_length2, 0.0), 1.0)
            nx, ny, nz = px - u * sx, py - u * sy, pz - u * sz
            dist2 = nx * nx + ny * ny + nz * nz
            if dist2 >= reach * reach:
                continue
            dist = np.sqrt(dist2)
            if dist > 1e-9:
                nx, ny, nz = nx / dist, ny / dist, nz / dist
            else:
                nx, ny, nz = _axis_normal(sx, sy, sz)
            penetration = reach - dist
            # Overlap that already existed at the substep's start (a capsule placed into the
            # cloth) is removed without giving the particle velocity or contact force.
            qx = x0_flat[ix] - bx
            qy = x0_flat[iy] - by
            qz = x0_flat[iz] - bz
            u0 = min(max((qx * tx_ + qy * ty_ + qz * tz_) * inverse_before2, 0.0), 1.0)
            qx, qy, qz = qx - u0 * tx_, qy - u0 * ty_, qz - u0 * tz_
            overlap = reach_before - np.sqrt(qx * qx + qy * qy + qz * qz)
            carried = min(max(overlap, 0.0), penetration)
            x0_flat[ix] += carried * nx
            x0_flat[iy] += carried * ny
            x0_flat[iz] += carried * nz
            x += penetration * nx
            y += penetration * ny
            z += penetration * nz
            if friction > 0.0:
                # Slip relative to the capsule's surface point under the particle.
                rx = x - x0_flat[ix] - (ax + u * sx - bx - u * tx_)
                ry = y - x0_flat[iy] - (ay + u * sy - by - u * ty_)
                rz = z - x0_flat[iz] - (az + u * sz - bz - u * tz_)
                normal_part = rx * nx + ry * ny + rz * nz
                rx -= normal_part * nx
                ry -= normal_part * ny
                rz -= normal_part * nz
                slip = np.sqrt(rx * rx + ry * ry + rz * rz)
                limit = friction * (penetration - carried)
                scale = 1.0 if slip <= limit else limit / slip
                x -= scale * rx
                y -= scale * ry
                z -= scale * rz
            impulses[ix] += mass[i] * (x - x_flat[ix] - carried * nx)
            impulses[iy] += mass[i] * (y - x_flat[iy] - carried * ny)
            impulses[iz] += mass[i] * (z - x_flat[iz] - carried * nz)
            x_flat[ix] = x
            x_flat[iy] = y
            x_flat[iz] = z


@njit(cache=True)
def _finish_and_predict(x, v, x0, gravity_h, decay, h, finish, predict):
    """If `finish`, end a substep: velocities [m/s] from the displacement since the
    substep's start `x0` [m]. If `predict`, start the next: remember the positions `x`
    [m], apply gravity and damping, move. All three are padded flat (LANES N,); the
    padding lane stays 0. `v` is read only when not finishing (a step's first prediction)
    and written only when not predicting (its last finish): within a step the velocity is
    `(x - x0) / h`, so storing it would only cost memory traffic.

    Pinned particles are predicted too (branch-free loops): their positions are set to
    their targets before anything reads them, and their velocities come from the next
    finish."""
    inverse_h = 1.0 / h
    lanes = np.uint64(LANES)
    gravity_lanes = np.zeros(LANES)
    gravity_lanes[:3] = gravity_h
    for i in range(np.uint64(x.shape[0]) // lanes):
        for d in range(LANES):
            k = lanes * i + np.uint64(d)
            velocity = (x[k] - x0[k]) * inverse_h if finish else v[k]
            if predict:
                velocity = (velocity + gravity_lanes[d]) * decay
                x0[k] = x[k]
                x[k] += velocity * h
            else:
                v[k] = velocity


@njit(cache=True)
def _padded_lanes(num: int) -> np.ndarray:
    """An uninitialized (LANES num,) array starting on a 32-byte boundary, so that no
    particle's lanes straddle a cache line (6% of the sweep's time otherwise)."""
    buffer = np.empty(LANES * num + LANES)
    skip = ((-buffer.ctypes.data) % 32) // 8
    return buffer[skip : skip + LANES * num]


@njit(cache=True)
def step_cloth(
    positions: np.ndarray,
    velocities: np.ndarray,
    contact_forces: np.ndarray,
    mass: np.ndarray,
    inverse_mass: np.ndarray,
    offset_i: np.ndarray,
    offset_j: np.ndarray,
    con_rest: np.ndarray,
    share_i: np.ndarray,
    share_j: np.ndarray,
    num_bending: int,
    bending_interval: int,
    tether_particle: np.ndarray,
    tether_anchor: np.ndarray,
    tether_length: np.ndarray,
    pinned_indices: np.ndarray,
    pin_start: np.ndarray,
    pin_end: np.ndarray,
    capsules_start: np.ndarray,
    capsules_end: np.ndarray,
    rest_positions: np.ndarray,
    gravity: np.ndarray,
    dt: float,
    substeps: int,
    damping: float,
    friction: float,
    thickness: float,
    self_collision_distance: float,
) -> int:
    """Advance the cloth by one step `dt` [s] in place (see the module docstring).

    Args:
        positions, velocities: (N, 3) [m], [m/s], updated in place.
        contact_forces: (N, 3) [N] output, the mean force the capsules exert on each
            particle during the step.
        mass, inverse_mass, tether_*: from `ClothTopology`.
        offset_i, offset_j, con_rest, share_i, share_j, num_bending: the `SubstepConstraints` of
            the topology for substeps of `dt / substeps`, the compliances of the cloth and
            `bending_interval`.
        bending_interval: the bending constraints (the first `num_bending`) are solved in
            substeps 0, k, 2k, ... of the step; `substeps` must be a multiple of it.
        pinned_indices: (P,) int64; pin_start, pin_end: (P, 3) [m] their targets at the
            start and end of the step.
        capsules_start, capsules_end: (K, 7) capsules at the start and end of the step.
        rest_positions: (N, 3) [m], for the self-collision exclusion.
        gravity: (3,) [m/s^2].
        substeps: >= 1. damping: [1/s].
        friction: Coulomb coefficient [-]. thickness: [m] gap kept from capsule surfaces.
        self_collision_distance: [m]; 0 turns self-collision off.

    Returns:
        The number of self-collision candidate pairs used in this step.
    """
    num = positions.shape[0]
    h = dt / substeps
    decay = np.exp(-damping * h)
    gravity_h = gravity * h
    caps_before = capsules_start.copy()
    caps_now = np.empty_like(capsules_start)

    pairs = np.zeros((0, 2), np.int64)
    if self_collision_distance > 0.0:
        radius = self_collision_search_radius(velocities, inverse_mass, dt, self_collision_distance)
        exclusion = SELF_COLLISION_EXCLUSION * self_collision_distance
        pairs = self_collision_pairs(positions, rest_positions, radius, exclusion)
    count = np.zeros(num, np.int64)
    candidates, num_candidates = capsule_candidates(
        positions, velocities, inverse_mass, capsules_start, capsules_end, thickness, dt
    )

    # The substep kernels' arrays, all padded to LANES per particle.
    x = _padded_lanes(num)
    x0 = _padded_lanes(num)
    v = _padded_lanes(num)
    impulses = np.zeros(LANES * num)
    shift = np.zeros(LANES * num)
    for i in range(num):
        for d in range(3):
            x[LANES * i + d] = positions[i, d]
            v[LANES * i + d] = velocities[i, d]
        for d in range(3, LANES):
            x[LANES * i + d] = 0.0
            v[LANES * i + d] = 0.0
    _finish_and_predict(x, v, x0, gravity_h, decay, h, False, True)
    for sub in range(substeps):
        fraction = (sub + 1) / substeps
        for k in range(capsules_start.shape[0]):
            for d in range(7):
                caps_now[k, d] = (1.0 - fraction) * capsules_start[k, d] + fraction * (
                    capsules_end[k, d]
                )
        for p in range(pinned_indices.shape[0]):
            i = pinned_indices[p]
            for d in range(3):
                x[LANES * i + d] = (1.0 - fraction) * pin_start[p, d] + fraction * pin_end[p, d]

        first = 0 if sub % bending_interval == 0 else num_bending
        _solve_distance_constraints(x, offset_i, offset_j, con_rest, share_i, share_j, first)
        _solve_tethers(x, tether_particle, tether_anchor, tether_length)
        if pairs.shape[0] > 0:
            _separate_pairs(x, inverse_mass, pairs, self_collision_distance, shift, count)
        if capsules_start.shape[0] > 0:
            _collide_capsules(
                x,
                x0,
                mass,
                inverse_mass,
                caps_now,
                caps_before,
                thickness,
                friction,
                impulses,
                candidates,
                num_candidates,
            )
            caps_before[:, :] = caps_now

        _finish_and_predict(x, v, x0, gravity_h, decay, h, True, sub + 1 < substeps)

    for i in range(num):
        for d in range(3):
            positions[i, d] = x[LANES * i + d]
            velocities[i, d] = v[LANES * i + d]
            # Impulses are +0 or non-zero (they start at +0 and are sums), so the division
            # can be skipped for the particles out of contact, most of them.
            impulse = impulses[LANES * i + d]
            contact_forces[i, d] = impulse / (h * dt) if impulse != 0.0 else 0.0
    return pairs.shape[0]
