"""F_max of a task's garment, measured in the simulator: `python diagrams/calibrate.py --task X`.

The paper (section III-B) lets F_max, "the maximum contact force that can be exerted on
the cloth without tearing it", be measured empirically from the cloth simulator. Tearing
is defined geometrically (an edge stretched beyond the scenario's `strain_limit`), so
F_max is measured as the force at which that happens in the task itself:

1. Trials of the task run with the haptics-blind `linear` controller (Baseline 1), which
   drives the limb along the guide path whatever the cloth does, with force tearing
   switched off (F_max set to a huge value, so only the strain limit ends a trial).
2. In each trial that tears, the largest binned sensor force [N] (Eq. 2 before the
   division by F_max) seen during control up to the tearing step is recorded.
3. F_max is the smallest of these over the calibration seeds: the least force that was
   seen to tear the garment.

Seeds in which the linear controller gets through without tearing give no value; if none
tears, no F_max is reported.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass, field

from diagrams.scenarios import ScenarioError, known_tasks, load_scenario
from diagrams.trial import run_trial

# F_max [N] of the calibration trials: large enough that no force counts as a tear.
NO_FORCE_LIMIT = 1e9


@dataclass
class Calibration:
    """`f_max` [N] (None if no seed tore), `tearing_forces` [N] by seed (None: no tear),
    and the largest sensor force [N] of every seed."""

    task: str
    f_max: float | None
    tearing_forces: dict[int, float | None] = field(default_factory=dict)
    peak_forces: dict[int, float] = field(default_factory=dict)


def calibrate(task: str, seeds: list[int], scenario_text: str = "") -> Calibration:
    """Run the procedure of the module docstring for `task` over `seeds`."""
    tearing, peaks = {}, {}
    for seed in seeds:
        scenario = load_scenario(task, controller="linear", seed=seed, scenario_text=scenario_text)
        scenario.f_max = NO_FORCE_LIMIT
        result = run_trial(scenario)
        if result.failure == "error":
            raise RuntimeError(f"{task} seed {seed}: {result.message}")
        peak = result.max_normalized_force * NO_FORCE_LIMIT
        peaks[seed] = peak
        tearing[seed] = peak if result.failure == "torn" else None
    values = [force for force in tearing.values() if force is not None]
    return Calibration(task, min(values) if values else None, tearing, peaks)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, help=f"one of: {', '.join(known_tasks())}")
    parser.add_argument("--seeds", type=int, default=5, help="calibration trials (seeds 0..n-1)")
    parser.add_argument("--scenario_text", default="", help="YAML overriding scenario fields")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON line")
    args = parser.parse_args(argv)
    if args.task not in known_tasks():
        parser.error(f"unknown task {args.task!r}; known tasks: {', '.join(known_tasks())}")
    if args.seeds < 1:
        parser.error("--seeds must be at least 1")
    try:
        result = calibrate(args.task, list(range(args.seeds)), args.scenario_text)
    except ScenarioError as error:
        parser.error(str(error))
    if args.json:
        print(json.dumps(asdict(result)))
    elif result.f_max is None:
        print(f"{args.task}: no calibration trial tore the garment; no F_max")
    else:
        torn = sum(force is not None for force in result.tearing_forces.values())
        print(f"{args.task}: F_max = {result.f_max:.3f} N ({torn} of {args.seeds} trials tore)")
    return 0 if result.f_max is not None else 1


if __name__ == "__main__":
    sys.exit(main())
