"""Cross a T-shirt batch's outcomes with where each trial's hand starts.

    python -m studies.start_outcomes results/protocol_v3/author_garments --task tshirt_m \
        [--trials 100] --out results/protocol_v3/author_garments/start_outcomes.json

The T-shirt task check (`diagrams/checks/task_checks.py`) asks whether the hand's tip is
inside the shirt's body at the start of control: enclosed by the cloth sideways after the
cloth has been simulated through the trial's joint interpolation. This study asks whether
that start decides the trial: for each trial index of the batch (batch seed 0, as the check
draws them) it gives the check's answer, `inside`, `outside`, or `unstable` where the cloth
diverged during the interpolation, beside each controller's recorded outcome, and counts
the outcomes per start. Writes the table as JSON and prints its counts; the starts of an
earlier `--out` for the same task and trials are reused, so a rerun only recounts the
records.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path


def start_of(task, state) -> str:
    """`inside`, `outside` or `unstable`: the hand's tip against the shirt's body at the
    start of control of `state`'s trial."""
    from diagrams.checks.task_checks import _hand_inside_body
    from diagrams.scenarios import ScenarioError

    try:
        positions = task.at_control_start(state)
    except ScenarioError:
        return "unstable"
    return "inside" if _hand_inside_body(state, positions, task.garment.faces) else "outside"


def outcomes_by_start(records: Sequence[dict], starts: dict[int, str]) -> dict:
    """Per start and controller, the count of each outcome over the records whose trial
    index has a start in `starts`."""
    counts: dict[str, dict[str, Counter]] = {}
    for record in records:
        start = starts.get(record["trial_index"])
        if start is None:
            continue
        outcome = "success" if record["success"] else record["failure"]
        counts.setdefault(start, {}).setdefault(record["controller"], Counter())[outcome] += 1
    return {
        start: {controller: dict(counter) for controller, counter in by_controller.items()}
        for start, by_controller in sorted(counts.items())
    }


def _earlier_starts(path: Path, task: str, trials: int) -> dict[int, str] | None:
    """The starts in an earlier output `path` of the same `task` and `trials`, else None."""
    try:
        earlier = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if earlier.get("task") != task or earlier.get("trials") != trials:
        return None
    return {int(index): start for index, start in earlier["starts"].items()}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("records", type=Path, help="a batch's output directory")
    parser.add_argument("--task", required=True, help="a T-shirt task of the batch")
    parser.add_argument("--trials", type=int, default=100, help="trial indices 0 .. N-1")
    parser.add_argument("--out", type=Path, required=True, help="the JSON file to write")
    args = parser.parse_args(argv)

    from diagrams.checks.task_checks import CHECK_FUNCTIONS, TaskStates, tshirt_check
    from diagrams.evaluation.journal import read_records
    from diagrams.evaluation.spec import BatchError
    from diagrams.scenarios import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.task)
        records = read_records(args.records)
    except (ScenarioError, BatchError) as error:
        parser.exit(2, f"start_outcomes: {error}\n")
    if CHECK_FUNCTIONS.get(scenario.task) is not tshirt_check:
        parser.exit(2, f"start_outcomes: {args.task} is not a T-shirt task\n")
    records = [r for r in records if r["task"] == args.task and r["trial_index"] < args.trials]
    starts = _earlier_starts(args.out, args.task, args.trials)
    if starts is None:
        task = TaskStates(scenario)
        starts = {index: start_of(task, task.draw(index)) for index in range(args.trials)}
    table = {
        "task": args.task,
        "batch_seed": 0,
        "trials": args.trials,
        "starts": {str(index): start for index, start in starts.items()},
        "outcomes_by_start": outcomes_by_start(records, starts),
    }
    args.out.write_text(json.dumps(table, indent=1) + "\n")
    print(json.dumps({"starts": Counter(starts.values()), **table["outcomes_by_start"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
