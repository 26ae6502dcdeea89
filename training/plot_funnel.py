"""Draw the funnel (docs/funnel.png): both curriculum shapes, and two runs from behind the wall.

    python training/plot_funnel.py [--policy DIR] [--output docs/funnel.png]

A cut through the axis: the shallow and the wide wall, the band where the sphere would be
"deep" (centre within 0.5 r of the wall), and, from one start behind the wall, the trained
policy sliding along the wall to the target next to the haptics-blind straight line.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.policy import SpherePolicy, policy_directory  # noqa: E402
from training.evaluate_funnel import blind_controller, evaluation_task  # noqa: E402
from training.funnel_env import (  # noqa: E402
    SHALLOW_FUNNEL,
    WIDE_FUNNEL,
    FunnelGeometry,
    geometry_rows,
    observe,
    step_spheres,
    wall_penetration,
)

AXIS = np.array([[0.0, 0.0, 1.0]])
START = np.array([[0.5, 0.5, 0.25]])  # a box corner outside the wide cone, facing its wall


def trajectory(controller, task, geometry: FunnelGeometry) -> np.ndarray:
    """(k, 3) sphere centres until the episode ends."""
    rows = geometry_rows(geometry, 1)
    positions = START.copy()
    observations = observe(positions, *wall_penetration(positions, AXIS, rows, task), task)
    path = [positions[0]]
    for _ in range(task.max_episode_steps):
        result = step_spheres(positions, controller(observations), AXIS, rows, task)
        positions, observations = result.positions, result.observations
        path.append(positions[0])
        if result.terminated[0]:
            break
    return np.array(path)


def draw_wall(ax, geometry: FunnelGeometry, style: str, colour: str, label: str) -> None:
    s = np.array([0.0, geometry.length])
    rho = np.array([geometry.throat_radius, geometry.mouth_radius])
    for side in (1, -1):
        ax.plot(side * rho, s, style, color=colour, lw=2.5, label=label if side == 1 else None)


def meridian(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radial and axial coordinates [m] of (k, 3) centres (the funnel axis is z)."""
    return np.hypot(path[:, 0], path[:, 1]), path[:, 2]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=policy_directory("haptic_sphere"))
    parser.add_argument("--output", type=Path, default=Path("docs/funnel.png"))
    args = parser.parse_args(argv)
    policy = SpherePolicy.load(args.policy)
    task = evaluation_task(policy)
    r = task.sphere_radius

    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    # The deep band around the wide wall: centres closer than 0.5 r end the episode.
    grid_x, grid_z = np.meshgrid(np.linspace(-1.2, 1.2, 481), np.linspace(-0.55, 1.15, 341))
    points = np.stack([grid_x.ravel(), np.zeros(grid_x.size), grid_z.ravel()], axis=1)
    depth, _ = wall_penetration(
        points, np.repeat(AXIS, len(points), 0), geometry_rows(WIDE_FUNNEL, len(points)), task
    )
    ax.contourf(
        grid_x,
        grid_z,
        (depth > task.deep_penetration_ratio * r).reshape(grid_x.shape),
        levels=[0.5, 1.5],
        colors=["#f4c7c3"],
    )
    draw_wall(ax, SHALLOW_FUNNEL, "--", "tab:orange", "shallow funnel (curriculum start)")
    draw_wall(ax, WIDE_FUNNEL, "-", "k", "wide funnel (final); shaded: deep band d > r/2")
    ax.add_patch(plt.Rectangle((-0.5, -0.5), 1.0, 1.0, fill=False, ls=":", color="gray"))
    ax.text(-0.49, 0.44, "start box (1 m)", color="gray", fontsize=8)

    learned = trajectory(policy.act, task, WIDE_FUNNEL)
    blind = trajectory(blind_controller(task), task, WIDE_FUNNEL)
    ax.plot(
        *meridian(learned),
        "o-",
        color="tab:blue",
        ms=3,
        label=f"haptic policy: at the target in {len(learned) - 1} steps",
    )
    ax.plot(
        *meridian(blind),
        "x-",
        color="tab:red",
        ms=5,
        label=f"haptics-blind: torn after {len(blind) - 1} steps",
    )
    for path, colour in ((learned[:1], "tab:gray"), (learned[-1:], "tab:blue")):
        ax.add_patch(plt.Circle(np.ravel(meridian(path)), r, fill=False, color=colour))
    ax.plot(0, 0, "*", color="gold", ms=16, mec="k", label="target (throat centre)")
    ax.set_xlabel("radial coordinate [m] (runs: distance from the axis)")
    ax.set_ylabel("axial coordinate s [m] (throat at 0, mouth at +L)")
    ax.set_title(f"Analytic funnel, sphere radius {r} m, step {task.time_step} s")
    ax.set_aspect("equal")
    ax.set_xlim(-1.2, 1.2)
    ax.set_ylim(-0.55, 1.15)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.9)
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    print(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
