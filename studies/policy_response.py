"""What each shipped sphere policy does at the distances and forces a task gives it.

    python -m studies.policy_response [--tasks tube,jacket,shorts,tshirt] [--json]

The guide path keeps the leading sensor's target `control.lookahead` [m] ahead of the hand,
and `HapticSpherePolicy` divides that offset by the task's `control.length_scale` [m] before
the policy sees it (`systems/haptic_policy.py`), so the policy's input distance is
`lookahead / length_scale` funnel units. A trailing sensor's target is its own position
(distance 0). This study evaluates every shipped policy and seed (`models/policies/<name>/
seed_<k>/`) of the controllers that have one, on the observations `sphere_policy_observations`
builds, and reports the along-target speed the limb is asked for [m/s] (`length_scale` times
the policy's velocity):
- in free space, against the target distance [m];
- with the target at the lookahead, against a force straight against the motion [F_max];
- where the speed first turns to zero or back, on a fine force grid: the leading sensor with
  its target at the lookahead, and a trailing sensor (which is asked to move away from the
  force, so the force at which it is asked for half the top speed away).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

import numpy as np

FREE_DISTANCES = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3)  # [m] on the limb
FORCES = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5)  # [F_max]
FINE_FORCES = np.linspace(0.0, 1.0, 201)  # [F_max], steps of 0.005


def along_speeds(policy, length_scale: float, distances, forces) -> np.ndarray:
    """The along-target speed [m/s] asked of a sensor (n,) whose target is `distances`
    (n,) [m] ahead along +x and whose normalized force `forces` (n,) [F_max] points along -x,
    straight against the motion."""
    from systems.haptic_policy import sphere_policy_observations

    speeds = []
    for distance, force in zip(distances, forces, strict=True):
        # One leading sensor at the origin, its target `distance` ahead along +x.
        observation = sphere_policy_observations(
            np.zeros((1, 3)),
            np.array([[-force, 0.0, 0.0]]),
            np.array([distance, 0.0, 0.0]),
            length_scale,
        )
        speeds.append(length_scale * policy.act(observation)[0, 0])
    return np.asarray(speeds)


def first_force(speeds: np.ndarray, threshold: float) -> float | None:
    """The smallest force of `FINE_FORCES` at which `speeds` (201,) [m/s] is at or below
    `threshold` [m/s], else None."""
    below = np.flatnonzero(speeds <= threshold)
    return None if below.size == 0 else float(FINE_FORCES[below[0]])


def policy_response(policy, length_scale: float, lookahead: float) -> dict:
    """The free-space speeds, the speeds against a force at the lookahead, and the forces at
    which the leading sensor stops and a trailing sensor backs off at half the top speed."""
    top_speed = length_scale * policy.action_bound
    lead = np.full(len(FINE_FORCES), lookahead)
    leading = along_speeds(policy, length_scale, lead, FINE_FORCES)
    trailing = along_speeds(policy, length_scale, np.zeros(len(FINE_FORCES)), FINE_FORCES)
    free = along_speeds(policy, length_scale, FREE_DISTANCES, np.zeros(len(FREE_DISTANCES)))
    at_lookahead = along_speeds(policy, length_scale, np.full(len(FORCES), lookahead), FORCES)
    return {
        "top_speed": top_speed,
        "free_speed": dict(zip(map(str, FREE_DISTANCES), free.tolist(), strict=True)),
        "free_speed_at_lookahead": float(leading[0]),
        "speed_against_force": dict(zip(map(str, FORCES), at_lookahead.tolist(), strict=True)),
        "leading_stops_at": first_force(leading, 0.0),
        "trailing_backs_off_at": first_force(trailing, -0.5 * top_speed),
    }


def shipped_seeds(name: str) -> list[int]:
    """The seeds `k` of `models/policies/<name>/seed_<k>/`, in order."""
    from models.policy import policy_directory

    root = policy_directory(name).parent
    return sorted(int(path.name.removeprefix("seed_")) for path in root.glob("seed_*"))


def study(tasks: Sequence[str]) -> list[dict]:
    """A row per controller with a policy, group of `tasks` with the same length scale and
    lookahead, and shipped seed of the controller's policy."""
    from diagrams.scenarios import load_scenario
    from models.policy import SpherePolicy, policy_directory

    rows = []
    for controller in ("haptic", "penalty"):
        # Tasks with the same length scale and lookahead give the policy the same inputs.
        groups: dict[tuple, list[str]] = {}
        for task in tasks:
            scenario = load_scenario(task, controller=controller)
            control = scenario.control
            key = (scenario.policy_name, control.length_scale, control.lookahead)
            groups.setdefault(key, []).append(task)
        for (name, length_scale, lookahead), group in groups.items():
            for seed in shipped_seeds(name):
                policy = SpherePolicy.load(policy_directory(name, seed))
                rows.append(
                    {
                        "tasks": group,
                        "controller": controller,
                        "policy": name,
                        "policy_seed": seed,
                        "length_scale": length_scale,
                        "lookahead": lookahead,
                        "lookahead_funnel_units": lookahead / length_scale,
                        **policy_response(policy, length_scale, lookahead),
                    }
                )
    return rows


def _force_text(force: float | None) -> str:
    return "never" if force is None else f"{force:.3f}"


def markdown(rows: Sequence[dict]) -> str:
    """Two tables: free-space speeds as fractions of the top speed, and the response to a
    force with the target at the lookahead."""
    free_head = " | ".join(f"{1000 * d:.0f} mm" for d in FREE_DISTANCES)
    force_head = " | ".join(f"{f:g}" for f in FORCES)
    lines = [
        "Free space: along-target speed / top speed, against the target's distance",
        "",
        f"| tasks | controller | seed | lookahead (funnel units) | {free_head} "
        "| at the lookahead |",
        "|---|---|---|---|" + "---|" * len(FREE_DISTANCES) + "---|",
    ]
    for row in rows:
        free = " | ".join(f"{v / row['top_speed']:+.2f}" for v in row["free_speed"].values())
        lines.append(
            f"| {', '.join(row['tasks'])} | {row['controller']} | {row['policy_seed']} | "
            f"{1000 * row['lookahead']:.0f} mm ({row['lookahead_funnel_units']:.2f}) | {free} | "
            f"{row['free_speed_at_lookahead'] / row['top_speed']:+.2f} |"
        )
    lines += [
        "",
        "Target at the lookahead, a force straight against the motion [F_max]: along-target "
        "speed / top speed; the force at which the leading sensor stops, and at which a "
        "trailing sensor is asked to back off at half the top speed",
        "",
        f"| tasks | controller | seed | {force_head} | leading stops at | trailing backs off at |",
        "|---|---|---|" + "---|" * len(FORCES) + "---|---|",
    ]
    for row in rows:
        speeds = " | ".join(
            f"{v / row['top_speed']:+.2f}" for v in row["speed_against_force"].values()
        )
        lines.append(
            f"| {', '.join(row['tasks'])} | {row['controller']} | {row['policy_seed']} | "
            f"{speeds} | {_force_text(row['leading_stops_at'])} | "
            f"{_force_text(row['trailing_backs_off_at'])} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="tube,jacket,shorts,tshirt")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    from diagrams.scenarios import ScenarioError

    try:
        rows = study([task for task in args.tasks.split(",") if task])
    except ScenarioError as error:
        parser.error(str(error))
    print(json.dumps(rows, indent=2) if args.json else markdown(rows), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
