"""The command line: `python -m models.garments inspect|render ...`."""

import argparse
import json
import sys

from models.garments.checks import GarmentError
from models.garments.descriptions import load_garment
from models.garments.garment import Garment
from models.garments.render import render_garment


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
        prog="python -m models.garments", description="Inspect and draw garments."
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
