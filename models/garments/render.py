"""Pictures of a garment (PNG), for checking a garment description by eye.

Cloth, loops, pins and limb are triangles of one matplotlib collection, which sorts them by
depth (painter's algorithm): a loop or limb behind the cloth is hidden by it. Loops are thin
tubes and pins small octahedra, so that they have a depth of their own.
"""

import numpy as np
import trimesh

from models.garments.garment import Garment

CLOTH_COLOUR = np.array([0.35, 0.55, 0.85])
LIMB_COLOUR = np.array([0.85, 0.62, 0.45])
# Light from the front left and above: the front view (looking along +y) is lit.
_LIGHT = np.array([-0.4, -0.8, 0.6]) / np.linalg.norm([-0.4, -0.8, 0.6])
# (elevation, azimuth) [deg] and title of each panel.
_VIEWS = (
    (8, -90, "front (looking along +y)"),
    (25, -50, "three-quarter view"),
    (88, -90, "from above"),
)


def _shaded(triangles: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """RGB (T, 3) of triangles (T, 3, 3) [m] lit two-sided (cloth is seen from both sides)."""
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    intensity = 0.35 + 0.65 * np.abs(normals @ _LIGHT)
    return np.clip(intensity[:, None] * colour, 0.0, 1.0)


def _segment_mesh(a: np.ndarray, b: np.ndarray, radius: float, sections: int) -> np.ndarray:
    """Triangles (T, 3, 3) [m] of a capsule of `radius` [m] around segment a-b (a sphere
    where a == b)."""
    length = float(np.linalg.norm(b - a))
    if length < 1e-9:
        mesh = trimesh.creation.icosphere(subdivisions=1, radius=radius)
    else:
        mesh = trimesh.creation.capsule(height=length, radius=radius, count=[sections, 4])
        mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], (b - a) / length))
    return mesh.vertices[mesh.faces] + (a + b) / 2.0


def _octahedra(centres: np.ndarray, size: float) -> np.ndarray:
    """Triangles (8 P, 3, 3) [m] of an octahedron of half-diagonal `size` at each centre."""
    axes = np.vstack([np.eye(3), -np.eye(3)]) * size
    faces = [(0, 1, 2), (1, 3, 2), (3, 4, 2), (4, 0, 2), (1, 0, 5), (3, 1, 5), (4, 3, 5), (0, 4, 5)]
    corners = axes[np.array(faces)]
    return (centres[:, None, None, :] + corners[None]).reshape(-1, 3, 3)


def render_garment(
    garment: Garment,
    path,
    positions: np.ndarray | None = None,
    title: str | None = None,
    pinned: np.ndarray | None = None,
    capsules: np.ndarray | None = None,
) -> None:
    """Draw the garment, shaded, from the front, a three-quarter view and above, into a PNG.

    positions: (N, 3) [m] vertex positions to draw (default: the rest shape). Loops are drawn
    as coloured tubes, pinned vertices (default `garment.pinned_indices()`) as black markers,
    `capsules` (K, 7) rows `[a (3), b (3), radius]` [m] (a limb) in skin colour.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    points = garment.vertices if positions is None else np.asarray(positions).reshape(-1, 3)
    pinned = garment.pinned_indices() if pinned is None else pinned
    capsules = np.zeros((0, 7)) if capsules is None else np.asarray(capsules).reshape(-1, 7)
    cloth = points[garment.faces]
    shown = np.vstack([points, *(np.vstack([c[:3], c[3:6]]) for c in capsules)])
    low, high = shown.min(axis=0), shown.max(axis=0)
    centre, half = (low + high) / 2.0, np.max(high - low) / 2.0 * 1.05
    marker = 0.004 * half / 0.5  # 4 mm tubes on a garment a metre across

    triangles, colours, legend = [cloth], [_shaded(cloth, CLOTH_COLOUR)], []
    cmap = plt.get_cmap("tab10")
    for number, (name, ring) in enumerate(garment.loops.items()):
        colour = np.array(cmap(number % 10)[:3])
        ring_points = points[ring]
        tubes = [
            _segment_mesh(a, b, marker, 4)
            for a, b in zip(ring_points, np.roll(ring_points, -1, axis=0), strict=True)
        ]
        triangles.append(np.concatenate(tubes))
        colours.append(np.tile(colour, (len(triangles[-1]), 1)))
        legend.append(Line2D([], [], color=colour, linewidth=2.0, label=name))
    if len(pinned):
        triangles.append(_octahedra(points[pinned], 1.5 * marker))
        colours.append(np.zeros((len(triangles[-1]), 3)))
        legend.append(Line2D([], [], color="black", marker="D", linestyle="", label="pinned"))
    for capsule in capsules:
        limb = _segment_mesh(capsule[:3], capsule[3:6], capsule[6], 12)
        triangles.append(limb)
        colours.append(_shaded(limb, LIMB_COLOUR))
    if len(capsules):
        legend.append(Line2D([], [], color=LIMB_COLOUR, linewidth=6.0, label="limb"))
    triangles, colours = np.concatenate(triangles), np.concatenate(colours)
    edges = np.zeros((len(triangles), 4))
    edges[: len(cloth), 3] = 0.08  # the cloth's mesh lines, faintly

    figure = plt.figure(figsize=(16, 5.8), dpi=100)
    for column, (elevation, azimuth, label) in enumerate(_VIEWS):
        axes = figure.add_subplot(1, len(_VIEWS), column + 1, projection="3d")
        axes.add_collection3d(
            Poly3DCollection(triangles, facecolors=colours, edgecolors=edges, linewidths=0.2)
        )
        axes.set_xlim(centre[0] - half, centre[0] + half)
        axes.set_ylim(centre[1] - half, centre[1] + half)
        axes.set_zlim(centre[2] - half, centre[2] + half)
        axes.set_box_aspect((1, 1, 1))
        axes.view_init(elev=elevation, azim=azimuth)
        axes.set_xlabel("x [m]")
        axes.set_ylabel("y [m]")
        axes.set_zlabel("z [m]")
        axes.set_title(label, fontsize=9)
        if column == len(_VIEWS) - 1:
            axes.legend(handles=legend, loc="upper left", fontsize=7, bbox_to_anchor=(1.0, 1.0))
    figure.suptitle(
        title or f"{garment.name}: {garment.num_vertices} vertices, {len(garment.faces)} triangles"
    )
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
