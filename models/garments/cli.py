"""The command line: `python -m models.garments inspect|render ...`."""

import argparse
import json
import sys

import numpy as np

from models.garments.checks import GarmentError, as_trimesh
from models.garments.descriptions import load_garment
from models.garments.garment import Garment
from models.garments.render import render_garment

# A pin set of fewer vertices holds the cloth at a point or a line: it swings about it.
MIN_PIN_VERTICES = 3


def garment_summary(garment: Garment) -> dict:
    """Counts, loops (number, name, vertex count, centroid [m], open or seam, vertex
    indices), pins, route, edge lengths [m] (min, median, max) and warnings."""
    boundary = set(garment.boundary_loop_names())
    lengths = as_trimesh(garment.vertices, garment.faces).edges_unique_length
    warnings = [
        f"pin set '{name}' has {len(indices)} vertices: the cloth swings about it"
        for name, indices in garment.pin_sets.items()
        if len(indices) < MIN_PIN_VERTICES
    ]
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
                "indices": ring.tolist(),
            }
            for number, (name, ring) in enumerate(garment.loops.items())
        ],
        "pin_sets": {name: len(indices) for name, indices in garment.pin_sets.items()},
        "route": garment.route,
        "pinned": garment.pinned,
        "material": garment.material,
        "edge_lengths": {
            "min": float(lengths.min()),
            "median": float(np.median(lengths)),
            "max": float(lengths.max()),
        },
        "warnings": warnings,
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
    lengths = {key: 1e3 * value for key, value in summary["edge_lengths"].items()}
    print(
        f"edge lengths [mm]: min {lengths['min']:.1f}, median {lengths['median']:.1f}, "
        f"max {lengths['max']:.1f}"
    )
    for loop in summary["loops"]:
        print(f"loop {loop['name']} vertices: {loop['indices']}")
    for warning in summary["warnings"]:
        print(f"warning: {warning}")


def main(argv: list[str] | None = None, extensions: dict | None = None, render_in_task=None) -> int:
    """The command line. `extensions`: name -> (add its subparser to `commands`, run it on
    the parsed arguments -> exit status), for commands that need more than this package
    (`check`, which simulates the garment in a task, lives in diagrams/). `render_in_task`:
    runs `render --task` on the parsed arguments -> exit status (it poses the garment with
    the task's limb, as `check` does, so it too lives in diagrams/)."""
    parser = argparse.ArgumentParser(
        prog="python -m models.garments", description="Inspect, draw and check garments."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    extensions = extensions or {}
    for add_command, _ in extensions.values():
        add_command(commands)
    inspect = commands.add_parser("inspect", help="print vertex/face counts and the loops")
    inspect.add_argument("garment", help="an .obj or .yaml file, or tube|jacket|shorts|tshirt")
    inspect.add_argument("--json", action="store_true", help="print one JSON object")
    render = commands.add_parser("render", help="draw the garment and its loops into a PNG")
    render.add_argument("garment", help="an .obj or .yaml file, or tube|jacket|shorts|tshirt")
    render.add_argument("--output", required=True, help="PNG path")
    render.add_argument(
        "--task", default=None, help="draw it posed with this task's limb at its start pose"
    )
    render.add_argument(
        "--seed", type=int, default=None, help="with --task: the trial seed of the start pose"
    )
    arguments = parser.parse_args(argv)
    if getattr(arguments, "seed", None) is not None and arguments.command == "render":
        if arguments.task is None:
            parser.error("render --seed needs --task (the seed draws that task's start pose)")
    if arguments.command in extensions:
        return extensions[arguments.command][1](arguments)
    if arguments.command == "render" and arguments.task is not None:
        if render_in_task is None:
            parser.error("render --task needs `python -m models.garments` (it builds the task)")
        return render_in_task(arguments)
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
