"""Rerun one trial record and count the jumps of the hand's target during control.

    python -m studies.target_jumps --records DIR --key KEY [--jump 0.05]

The guide path gives the leading sensor a target each control step. A target that moves
more than `--jump` [m] from one step to the next has jumped: once, where the path's choice
of point changes for good, but many times where it alternates between points on either side
of a loop. Prints one JSON line: the trial, the rerun's outcome and whether it reproduces
the record in every outcome field, the control steps, the jumps, and the first and last
jump times [s].
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

import numpy as np

from studies.rerun import parsed_record, record_parser, reproduces


def target_jumps(record: dict, jump: float) -> tuple[int, list[float], dict]:
    """The control steps of the rerun of `record`, the times [s] at which the leading
    target moved more than `jump` [m] since the step before, and the rerun's result."""
    from diagrams.evaluation.spec import spec_scenario
    from diagrams.evaluation.trace import record_spec
    from diagrams.trial import run_trial

    scenario = spec_scenario(record_spec(record))
    control_start = scenario.timing.settle + scenario.timing.interpolation
    previous: np.ndarray | None = None
    times: list[float] = []
    steps = 0

    def observe(diagram, context) -> None:
        nonlocal previous, steps
        if context.get_time() < control_start:
            return
        target = np.array(diagram.GetOutputPort("leading_target").Eval(context))
        if previous is not None:
            steps += 1
            if np.linalg.norm(target - previous) > jump:
                times.append(round(context.get_time(), 6))
        previous = target

    result = run_trial(scenario, observer=observe).to_dict()
    return steps, times, result


def main(argv: Sequence[str] | None = None) -> int:
    parser = record_parser(__doc__.splitlines()[0])
    parser.add_argument("--jump", type=float, default=0.05, help="a jump is longer [m]")
    args = parser.parse_args(argv)
    if not args.jump > 0.0:
        parser.error("--jump must be positive")
    record = parsed_record(parser, args)
    steps, times, result = target_jumps(record, args.jump)
    reproduced = reproduces(record, result)
    print(
        json.dumps(
            {
                "key": record["key"],
                "outcome": result["failure"] or "success",
                "reproduced": reproduced,
                "control_steps": steps,
                "jumps": len(times),
                "first": times[:3],
                "last": times[-3:],
            }
        )
    )
    return 0 if reproduced else 1


if __name__ == "__main__":
    sys.exit(main())
