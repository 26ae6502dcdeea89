"""Pictures of a garment (PNG), for checking a garment description by eye."""

import numpy as np

from models.garments.garment import Garment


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
