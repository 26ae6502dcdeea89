"""F_max of a task's garment, measured in the simulator: `python diagrams/calibrate.py --task X`.

The paper (section III-B) defines F_max as "the maximum contact force that can be exerted
on the cloth without tearing it" and lets it be measured empirically from the cloth
simulator. Tearing is geometric here (an edge stretched beyond the scenario's
`strain_limit`), so F_max is measured as the largest force the garment was seen to bear
without tearing, in the task itself, under a load that ramps up until the garment tears:

1. Trials of the task (seeds 0..n-1) run with the haptics-blind `linear` controller
   (Baseline 1), which drives the limb along the guide path whatever the cloth does, at
   1, 2, 4 and 8 times the scenario's `control.linear_speed` (the PBD contact force grows
   with the speed at which the limb displaces particles; a seed's ramp stops at the first
   speed that tears the garment), with force tearing switched off (F_max set to a huge
   value, so only the strain limit can end a trial early).
2. Each trial gives the largest binned sensor force [N] during control (Eq. 2 before the
   division by F_max), up to the step at which the garment tore if it did.
3. F_max is the largest of these: every force up to it was borne by the intact garment
   (or at the very step it tore).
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
# Multiples of the scenario's linear speed at which the garment is loaded.
SPEED_FACTORS = (1.0, 2.0, 4.0, 8.0)


@dataclass
class Calibration:
    """`f_max` [N]; by `"<speed factor>x/<seed>"`, the largest sensor force [N]
    (`peak_forces`) and how the trial ended (`outcomes`: `success` or the failure)."""

    task: str
    f_max: float
    peak_forces: dict[str, float] = field(default_factory=dict)
    outcomes: dict[str, str] = field(default_factory=dict)


def calibrate(
    task: str,
    seeds: list[int],
    scenario_text: str = "",
    speed_factors: tuple[float, ...] = SPEED_FACTORS,
) -> Calibration:
    """Run the procedure of the module docstring for `task` over `seeds`."""
    peaks, outcomes = {}, {}
    for seed in seeds:
        for factor in speed_factors:
            scenario = load_scenario(
                task, controller="linear", seed=seed, scenario_text=scenario_text
            )
            scenario.f_max = NO_FORCE_LIMIT
            scenario.control.linear_speed *= factor
            result = run_trial(scenario)
            if result.failure == "error":
                raise RuntimeError(f"{task} seed {seed}: {result.message}")
            key = f"{factor:g}x/{seed}"
            peaks[key] = result.max_normalized_force * NO_FORCE_LIMIT
            outcomes[key] = "success" if result.success else result.failure
            if result.failure == "torn":
                break
    return Calibration(task, max(peaks.values()), peaks, outcomes)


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
    else:
        torn = sum(outcome == "torn" for outcome in result.outcomes.values())
        print(
            f"{args.task}: F_max = {result.f_max:.3f} N ({torn} of {len(result.outcomes)} "
            "calibration trials tore)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
