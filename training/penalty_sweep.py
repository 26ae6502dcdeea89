"""Sweep Baseline 2's force-penalty weight on the funnel and pick it by the rule of train.py.

    python training/penalty_sweep.py --weights 1,3,10,30,100 --seed 0 \
        --reference models/policies/haptic_sphere/seed_0 --policies /tmp/sweep \
        --output results/penalty_weight

Each weight trains one Baseline 2 policy (``training/train.py``'s budget and frame) into
``--policies/weight_<w>/`` and is evaluated on the funnel like every shipped policy
(``training/evaluate_funnel.py``, 1,000 episodes, seed 7); so is the proposed policy given as
``--reference``. The weight is picked by the rule in ``training/train.py``'s docstring
(:func:`choose_weight`). Writes ``sweep.json``, ``sweep.csv`` and ``sweep.png`` into
``--output``. A weight whose policy is already in ``--policies`` is evaluated, not trained
again. ``--stop-at-choice`` ends the sweep at the first weight (in increasing order) that meets
the rule: by the rule, no larger weight can be chosen.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from models.policy import SpherePolicy  # noqa: E402
from training.evaluate_funnel import evaluate_policy  # noqa: E402
from training.train import TrainConfig, train  # noqa: E402

MIN_SUCCESS = 0.95  # funnel success Baseline 2 keeps ("quite successful" in the paper)
MAX_FORCE_RATIO = 0.5  # its behind-wall mean force against the proposed policy's
COLUMNS = (
    "weight",
    "success_rate",
    "behind_wall_success_rate",
    "deep_penetration_rate",
    "timeout_rate",
    "mean_force",
    "behind_wall_mean_force",
    "force_ratio",
    "training_wall_seconds",
)


def meets_rule(row: dict, reference_force: float) -> bool:
    """Success at least MIN_SUCCESS, behind-wall mean force at most MAX_FORCE_RATIO of the
    proposed policy's ``reference_force``."""
    return (
        row["success_rate"] >= MIN_SUCCESS
        and row["behind_wall_mean_force"] <= MAX_FORCE_RATIO * reference_force
    )


def choose_weight(rows: list[dict], reference_force: float) -> tuple[float | None, str]:
    """The smallest weight with success >= MIN_SUCCESS and a behind-wall mean force at most
    MAX_FORCE_RATIO of ``reference_force``; else the largest weight with that success; else
    None. The reason says which."""
    rows = sorted(rows, key=lambda row: row["weight"])
    for row in rows:
        if meets_rule(row, reference_force):
            return row["weight"], (
                f"smallest weight with funnel success {row['success_rate']:.3f} >= "
                f"{MIN_SUCCESS} and behind-wall mean force {row['behind_wall_mean_force']:.4f}"
                f" <= {MAX_FORCE_RATIO} x {reference_force:.4f} (proposed policy)"
            )
    successful = [row for row in rows if row["success_rate"] >= MIN_SUCCESS]
    if not successful:
        return None, f"no swept weight keeps funnel success >= {MIN_SUCCESS}"
    row = successful[-1]
    return row["weight"], (
        f"no weight met both conditions; largest weight with funnel success "
        f"{row['success_rate']:.3f} >= {MIN_SUCCESS}, force ratio {row['force_ratio']:.2f}"
    )


def plot(rows: list[dict], reference: dict, chosen: float | None, path: Path) -> None:
    weights = [row["weight"] for row in rows]
    figure, (rates, forces) = plt.subplots(1, 2, figsize=(10, 4))
    rates.semilogx(weights, [r["success_rate"] for r in rows], "o-", label="funnel success")
    rates.semilogx(
        weights, [r["behind_wall_success_rate"] for r in rows], "s-", label="behind-wall success"
    )
    rates.axhline(MIN_SUCCESS, color="grey", ls=":", label=f"success {MIN_SUCCESS}")
    rates.axhline(reference["success_rate"], color="C0", ls="--", lw=0.8, label="proposed")
    rates.axhline(reference["behind_wall_success_rate"], color="C1", ls="--", lw=0.8)
    rates.set(xlabel="force-penalty weight", ylabel="rate", ylim=(0, 1.05))
    rates.legend(loc="lower left", fontsize=8)
    forces.semilogx(weights, [r["mean_force"] for r in rows], "o-", label="all starts")
    forces.semilogx(
        weights, [r["behind_wall_mean_force"] for r in rows], "s-", label="behind-wall starts"
    )
    forces.axhline(
        reference["behind_wall_mean_force"], color="C1", ls="--", lw=0.8, label="proposed, behind"
    )
    forces.axhline(
        MAX_FORCE_RATIO * reference["behind_wall_mean_force"],
        color="grey",
        ls=":",
        label=f"{MAX_FORCE_RATIO} x proposed",
    )
    forces.set(xlabel="force-penalty weight", ylabel="mean sensed force d / r [-]")
    forces.legend(fontsize=8)
    if chosen is not None:
        for axes in (rates, forces):
            axes.axvline(chosen, color="k", lw=0.8)
    figure.suptitle(f"Baseline 2 on the funnel, one training seed per weight; chosen {chosen}")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def row_of(weight: float, evaluation: dict, reference_force: float, seconds: float) -> dict:
    row = {key: evaluation.get(key) for key in COLUMNS}
    row["weight"] = weight
    row["force_ratio"] = evaluation["behind_wall_mean_force"] / reference_force
    row["training_wall_seconds"] = seconds
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--weights", default="1,3,10,30,100")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, default=TrainConfig.iterations)
    parser.add_argument("--reference", type=Path, required=True, help="proposed policy")
    parser.add_argument("--policies", type=Path, required=True, help="where to train into")
    parser.add_argument("--output", type=Path, default=Path("results/penalty_weight"))
    parser.add_argument(
        "--stop-at-choice", action="store_true", help="stop at the first weight the rule picks"
    )
    args = parser.parse_args(argv)
    try:
        weights = sorted(float(w) for w in args.weights.split(","))
        reference_policy = SpherePolicy.load(args.reference)
    except ValueError as error:
        parser.error(str(error))
    config = TrainConfig()
    reference = evaluate_policy(
        reference_policy, config.evaluation_episodes, config.evaluation_seed
    )
    reference_force = reference["behind_wall_mean_force"]
    rows = []
    for weight in weights:
        directory = args.policies / f"weight_{weight:g}"
        if (directory / "policy.yaml").is_file():
            policy = SpherePolicy.load(directory)
            task = policy.metadata["task"]
            if task["force_penalty_weight"] != weight or policy.metadata["training"]["seed"] != (
                args.seed
            ):
                parser.error(f"{directory} holds another weight or seed")
            summary = evaluate_policy(policy, config.evaluation_episodes, config.evaluation_seed)
            seconds = policy.metadata["training"]["wall_seconds"]
        else:
            config = TrainConfig(
                variant="penalty", penalty_weight=weight, seed=args.seed, iterations=args.iterations
            )
            summary = train(config, directory, progress_bar=False)
            seconds = summary["training_wall_seconds"]
        rows.append(row_of(weight, summary, reference_force, seconds))
        print(json.dumps(rows[-1]), flush=True)
        if args.stop_at_choice and meets_rule(rows[-1], reference_force):
            break
    chosen, reason = choose_weight(rows, reference_force)
    args.output.mkdir(parents=True, exist_ok=True)
    result = {
        "rule": "training/train.py docstring",
        "min_success": MIN_SUCCESS,
        "max_force_ratio": MAX_FORCE_RATIO,
        "training_seed": args.seed,
        "weights_asked": weights,
        "stopped_at_choice": len(rows) < len(weights),
        "iterations": args.iterations,
        "reference": {"policy": str(args.reference), **reference},
        "rows": rows,
        "chosen_weight": chosen,
        "reason": reason,
    }
    (args.output / "sweep.json").write_text(json.dumps(result, indent=1) + "\n")
    with open(args.output / "sweep.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    plot(rows, reference, chosen, args.output / "sweep.png")
    print(json.dumps({"chosen_weight": chosen, "reason": reason}))
    return 0 if chosen is not None else 1


if __name__ == "__main__":
    sys.exit(main())
