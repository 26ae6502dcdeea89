"""Batch evaluation: the paper's Table I and its friction sweep, in parallel and resumable.

    python diagrams/evaluate.py --tasks tube,jacket,shorts,tshirt \
        --controllers haptic,linear,penalty --trials 100 --workers 2 --seed 0 \
        --out results/table1
    python diagrams/evaluate.py --friction-sweep --trials 25 --out results/friction
    python diagrams/evaluate.py --sweep f_max_scale=0.5,2 --tasks jacket,shorts,tshirt \
        --controllers haptic,linear --trials 50 --out results/f_max_sensitivity

`--sweep FIELD=V1,V2,...` (or `FIELD=start:stop:count`) runs every cell at each value of
any scenario field, named by its dotted path in `diagrams/scenarios.py` (e.g.
`cloth.friction`, `f_max_scale` (a factor on each garment's F_max), `sensor.noise`,
`control.linear_speed`); the same trial indices (the same drawn initial conditions) meet
every value. `--friction-sweep` is
`--sweep cloth.friction=0:1:26` on the tube task.

Every trial uses its garment's own F_max from the probe test (`diagrams/calibrate.py`),
found in the cache or computed once per garment setup before the trials start.
Each finished trial is appended to `OUT/trials.jsonl` at once; rerunning the same
command skips the trials already there and rewrites the reports from all of them.
At the end: `OUT/summary.json`, `OUT/table.md` and, for a sweep, one PNG per task.
A sweep (`--friction-sweep`, `--frictions` or `--sweep`) defaults to the tube task and
25 trials (a friction sweep to 26 frictions evenly spaced over [0, 1]); Table I to the
four tasks, 100 trials and each scenario's own friction (0.2).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from diagrams.batch import (
    BACKENDS,
    FRICTION_FIELD,
    BatchError,
    TrialSpec,
    make_specs,
    parse_frictions,
    parse_sweep,
    run_batch,
    run_dressing_trial,
    spec_scenario,
    spec_scenario_text,
)
from diagrams.report import write_reports

TABLE1_TASKS = ("tube", "jacket", "shorts", "tshirt")
SWEEP_TASKS = ("tube",)
TABLE1_TRIALS = 100
SWEEP_TRIALS = 25
# The paper samples 26 frictions "uniformly" without giving the range; [0, 1] contains
# Table I's 0.2 and the 0.4-1.0 of the author's later cloth experiments.
SWEEP_FRICTIONS = "0:1:26"


def evaluate(
    specs: Sequence[TrialSpec], out_dir: Path | str, *, sweep: bool, config: dict, **batch_options
) -> dict:
    """Run the batch (`diagrams.batch.run_batch`, which takes `batch_options`: trial_fn,
    workers, backend, address, trial_timeout, progress, allow_code_change) and write its reports
    (`diagrams.report.write_reports`); the summary."""
    start = time.perf_counter()
    if batch_options.get("trial_fn", run_dressing_trial) is run_dressing_trial:
        prepare_f_max(specs)
    records = run_batch(specs, out_dir, **batch_options)
    return write_reports(
        records,
        out_dir,
        sweep=sweep,
        config=config,
        run_wall_seconds=time.perf_counter() - start,
    )


def prepare_f_max(specs: Sequence[TrialSpec]) -> None:
    """Find or compute (with a progress message) the F_max of every distinct garment setup
    of the batch before the trials start, so that parallel workers read it from the cache
    instead of each running the same probe test (`diagrams.calibrate`)."""
    from diagrams.calibrate import garment_f_max

    seen = set()
    for spec in specs:
        setup = (spec.task, spec.friction, spec_scenario_text(spec))
        if setup not in seen:
            seen.add(setup)
            garment_f_max(spec_scenario(spec))


def _names(text: str) -> list[str]:
    return [name.strip() for name in text.split(",") if name.strip()]


def _seeds(text: str) -> list[int]:
    try:
        return [int(item) for item in text.split(",")]
    except ValueError:
        raise BatchError(f"bad --policy-seeds {text!r}: give seeds like 0,1,2") from None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--tasks", help="comma-separated tasks (default: the four of Table I; sweep: tube)"
    )
    parser.add_argument(
        "--controllers", default="haptic,linear,penalty", help="comma-separated (default: all)"
    )
    parser.add_argument(
        "--policy-seeds",
        default="0",
        help="comma-separated training seeds of the sphere policies (default: 0)",
    )
    parser.add_argument("--trials", type=int, help="trials per cell (default: 100; sweep: 25)")
    parser.add_argument("--workers", type=int, default=2, help="trials in parallel (default: 2)")
    parser.add_argument(
        "--seed", type=int, default=0, help="batch seed; each trial's seed derives (default: 0)"
    )
    parser.add_argument(
        "--out", type=Path, help="output directory (default: results/table1 or results/friction)"
    )
    parser.add_argument(
        "--friction-sweep", action="store_true", help="the paper's friction figure (tube task)"
    )
    parser.add_argument(
        "--frictions",
        help=f"a,b,c or start:stop:count; implies a sweep (default: {SWEEP_FRICTIONS})",
    )
    parser.add_argument(
        "--sweep",
        metavar="FIELD=V1,V2,...",
        help="sweep any scenario field (dotted path), values as a list or start:stop:count",
    )
    parser.add_argument("--backend", choices=BACKENDS, default="local", help="(default: local)")
    parser.add_argument(
        "--address", help="Ray cluster address, with --backend ray (default: a local cluster)"
    )
    parser.add_argument(
        "--scenario_text", default="", help="YAML overriding scenario fields of every trial"
    )
    parser.add_argument("--json", action="store_true", help="print the summary as one line")
    parser.add_argument(
        "--allow-code-change",
        action="store_true",
        help="add trials to an output directory whose records other code made (refused "
        "otherwise; the summary counts the records of each code fingerprint)",
    )
    parser.add_argument(
        "--trial-timeout",
        type=float,
        default=300.0,
        help="wall-clock limit of one trial [s]; a trial past it is recorded as hang "
        "(default: 300)",
    )
    args = parser.parse_args(argv)
    if args.address is not None and args.backend != "ray":
        parser.error("--address needs --backend ray")
    if args.sweep is not None and (args.friction_sweep or args.frictions is not None):
        parser.error("give --sweep or --friction-sweep/--frictions, not both")
    sweep = args.friction_sweep or args.frictions is not None or args.sweep is not None
    tasks = _names(args.tasks) if args.tasks else list(SWEEP_TASKS if sweep else TABLE1_TASKS)
    controllers = _names(args.controllers)
    trials = args.trials if args.trials is not None else (SWEEP_TRIALS if sweep else TABLE1_TRIALS)
    sweep_field, sweep_values, frictions = "", [None], [None]
    try:
        policy_seeds = _seeds(args.policy_seeds)
        if args.sweep is not None:
            sweep_field, sweep_values = parse_sweep(args.sweep)
        elif sweep:
            sweep_field = FRICTION_FIELD
            frictions = parse_frictions(args.frictions or SWEEP_FRICTIONS)
        if sweep_field == FRICTION_FIELD and args.sweep is not None:
            frictions = parse_frictions(args.sweep.partition("=")[2])
            sweep_values = [None]
        field_of_spec = "" if sweep_field == FRICTION_FIELD else sweep_field
        specs = make_specs(
            tasks,
            controllers,
            trials,
            args.seed,
            frictions,
            args.scenario_text,
            sweep_field=field_of_spec,
            sweep_values=sweep_values,
            policy_seeds=policy_seeds,
        )
    except BatchError as error:
        parser.error(str(error))
    default_out = sweep_field.replace(".", "_") if sweep_field else "table1"
    if sweep_field == FRICTION_FIELD:
        default_out = "friction"
    out = args.out or Path("results") / default_out

    from diagrams.scenarios import ScenarioError

    # Every scenario of the batch is checked at the door, before any trial runs.
    try:
        cells = {(s.task, s.controller, s.friction, repr(s.sweep_value)): s for s in specs}
        for spec in cells.values():
            spec_scenario(spec)
    except (ScenarioError, BatchError) as error:
        print(f"evaluate.py: error: {error}", file=sys.stderr)
        return 2
    config = {
        "tasks": tasks,
        "controllers": controllers,
        "trials": trials,
        "seed": args.seed,
        "policy_seeds": policy_seeds,
        "frictions": frictions if sweep_field == FRICTION_FIELD else None,
        "sweep_field": sweep_field or None,
        "sweep_values": (frictions if sweep_field == FRICTION_FIELD else sweep_values)
        if sweep
        else None,
        "backend": args.backend,
        "workers": args.workers,
        "trial_timeout": args.trial_timeout,
    }
    try:
        summary = evaluate(
            specs,
            out,
            sweep=sweep,
            config=config,
            workers=args.workers,
            backend=args.backend,
            address=args.address,
            trial_timeout=args.trial_timeout,
            allow_code_change=args.allow_code_change,
        )
    except (BatchError, ScenarioError) as error:
        parser.error(str(error))
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {out / 'trials.jsonl'}, {out / 'summary.json'}, {out / 'table.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
