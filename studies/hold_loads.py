"""Rerun one trial record and log what loads the garment's holds, step by step.

    python -m studies.hold_loads --records DIR --key KEY --out FILE.csv [--every 0.05]

F_max is a threshold on each sensor's own force, while a hold lets go under the whole load
the garment carries. This rerun logs both, every `--every` seconds [s] of simulated time:
`time` [s]; `largest_sensor_force` [F_max] and `largest_sensor` (its index, 0 leading);
`summed_sensed_force` [F_max], the magnitude of the vector sum of all sensors' forces;
and, for each pinned hold in the garment's order (`Garment.pinned_holds`), `hold_<name>`
[N], the magnitude of the force it exerts on the cloth. The rerun must reproduce the
record in every outcome field.
"""

from __future__ import annotations

import csv
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studies.rerun import parsed_record, record_parser, reproduces


def hold_loads(record: dict, every: float) -> tuple[list[dict], dict]:
    """Rows of the rerun of `record` every `every` [s] (see the module docstring), and the
    rerun's result."""
    from diagrams.dressing import make_garment
    from diagrams.evaluation.spec import spec_scenario
    from diagrams.evaluation.trace import record_spec
    from diagrams.trial import run_trial

    scenario = spec_scenario(record_spec(record))
    garment, _ = make_garment(scenario.garment, np.random.default_rng(scenario.seed))
    names = list(garment.pinned_holds())
    stride = max(int(round(every / scenario.control.time_step)), 1)
    rows: list[dict] = []

    def observe(diagram, context) -> None:
        step = int(round(context.get_time() / scenario.control.time_step))
        if step % stride:
            return
        sensed = diagram.GetOutputPort("sensed_forces").Eval(context).reshape(-1, 3)
        holds = diagram.GetOutputPort("hold_forces").Eval(context).reshape(-1, 3)
        magnitudes = np.linalg.norm(sensed, axis=1)
        row = {
            "time": round(context.get_time(), 6),
            "largest_sensor_force": float(magnitudes.max()),
            "largest_sensor": int(magnitudes.argmax()),
            "summed_sensed_force": float(np.linalg.norm(sensed.sum(axis=0))),
        }
        for name, force in zip(names, holds, strict=True):
            row[f"hold_{name}"] = float(np.linalg.norm(force))
        rows.append(row)

    result = run_trial(scenario, observer=observe).to_dict()
    return rows, result


def main(argv: Sequence[str] | None = None) -> int:
    parser = record_parser(__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="the CSV to write")
    parser.add_argument("--every", type=float, default=0.05, help="logging period [s]")
    args = parser.parse_args(argv)
    if not args.every > 0.0:
        parser.error("--every must be positive")
    record = parsed_record(parser, args)
    rows, result = hold_loads(record, args.every)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    reproduced = reproduces(record, result)
    print(json.dumps({"out": str(args.out), "rows": len(rows), "reproduced": reproduced}))
    return 0 if reproduced else 1


if __name__ == "__main__":
    sys.exit(main())
