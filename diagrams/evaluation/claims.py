"""The paper's six claims, each evaluated on a protocol's trial records.

A protocol directory holds `table1/` (Table I) and, once run, `friction/` (the tube's
friction sweep), each a batch directory with its `trials.jsonl`. `evaluate_claims` gives
one object per claim: `id`, `claim` (one sentence), `holds` (True, False, or None where
the records it needs are missing), `reason` (one line with the numbers that decided it, or
the records missing) and `evidence` (those numbers).

The rules:

- Contrasts are paired (trials matched by task, trial index, seed, policy seed and, in a
  sweep, the swept value), McNemar's exact two-sided p; "significant" = p < 0.05 with the
  discordant pairs in the stated direction.
- C1, C2, C3: the proposed controller (`haptic`) beats Baseline 1 (`linear`) by a wide
  margin on the jacket (C1), shorts (C2), T-shirt (C3), in table1: holds where the
  contrast is significant in the proposed controller's favour AND the success rates differ
  by at least 50 percentage points.
- C4: Baseline 2 (`penalty`) fails the tube but does well on the shorts: holds where, in
  table1, the proposed controller beats Baseline 2 on the tube significantly AND Baseline
  2's shorts rate is not significantly below the proposed controller's (i.e. not (p<0.05
  with more haptic-only than penalty-only pairs)).
- C5: at high friction Baseline 1 tears while the proposed controller stalls: over the
  friction sweep records (`friction/`, the tube; the swept friction is in each record's
  `friction` field) with friction >= 0.5: holds where more than half of Baseline 1's
  failures are damage (`failure` in torn, overforce, pulled_free, punched_through) AND more
  than half of the proposed controller's failures are `stalled` or `timeout`.
- C6: Baseline 2 never tears: holds where Baseline 2 has no `torn` or `overforce` trial in
  table1 and friction together.

How far Table I's outcomes stand under other settings (`setting_rows`): per task and
setting, each controller's successes and failures and the paired contrasts, over the trial
indices that the other setting's batch ran (Table I gives the default setting over the
same indices): the policy seeds of `seeds12/` beside Table I's seed 0, and the F_max scales
of `f_max_sensitivity/` beside Table I's scale 1. `setting_claims` applies the rules of
C1-C4, and C6's Table I half, to each setting's trials over those indices, and
`setting_property_checks` F_max's property check.

F_max's property check (`f_max_property_check`), on Table I: per task, at most 5% of the
damage events (`torn`, `pulled_free`) happen while the largest sensed force so far is below
F_max; beside it, the fraction of trials whose sensed force passed F_max. A damage event
ends its trial, so a damaged trial's largest sensed force is the largest so far.

A partial run counts the trials it holds: the success rates are those of the paired trials,
and each reason gives the trial counts. A claim of two parts does not hold where a part that
the records measure fails, and is not measured (None) where no part fails and one lacks its
records.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from diagrams.evaluation.journal import TRIALS_FILE, read_records
from diagrams.evaluation.markdown import contrast_text
from diagrams.evaluation.paper import controller_name, task_name
from diagrams.evaluation.spec import BatchError
from diagrams.evaluation.stats import paired_contrasts

TABLE1_DIR = "table1"
FRICTION_DIR = "friction"
# Table I's tasks and controllers under other settings: the sphere policies' training seeds
# 1 and 2 (`--policy-seeds 1,2`), and F_max scaled (`--sweep f_max_scale=...`).
SEEDS_DIR = "seeds12"
F_MAX_SENSITIVITY_DIR = "f_max_sensitivity"
F_MAX_SCALE_FIELD = "f_max_scale"
SIGNIFICANCE = 0.05
# C1-C3: the least difference of the success rates that is a wide margin [-].
WIDE_MARGIN = 0.5
# C5: the least friction coefficient that is high friction [-].
HIGH_FRICTION = 0.5
DAMAGE_FAILURES = ("torn", "overforce", "pulled_free", "punched_through")
STALL_FAILURES = ("stalled", "timeout")
TEAR_FAILURES = ("torn", "overforce")
# F_max's property check: the damage events and the largest fraction of them allowed below F_max.
DAMAGE_EVENTS = ("torn", "pulled_free")
PROPERTY_CHECK_LIMIT = 0.05
# C1-C3: the claim and the task of each.
WIDE_MARGIN_CLAIMS = (("C1", "jacket"), ("C2", "shorts"), ("C3", "tshirt"))
# The fields of a record that the claims read.
CLAIM_FIELDS = (
    "task",
    "controller",
    "trial_index",
    "seed",
    "policy_seed",
    "friction",
    "success",
    "failure",
)
CLAIM_TEXTS = {
    "C1": "The proposed controller beats Baseline 1 by a wide margin on the jacket.",
    "C2": "The proposed controller beats Baseline 1 by a wide margin on the shorts.",
    "C3": "The proposed controller beats Baseline 1 by a wide margin on the T-shirt.",
    "C4": "Baseline 2 fails the tube but does well on the shorts.",
    "C5": "At high friction Baseline 1 tears while the proposed controller stalls.",
    "C6": "Baseline 2 never tears.",
}


def _claim_records(batch_dir: Path) -> list[dict]:
    """The records of `batch_dir`; BatchError for one without a field the claims read."""
    records = read_records(batch_dir)
    for number, record in enumerate(records, start=1):
        missing = [field for field in CLAIM_FIELDS if field not in record]
        if missing:
            raise BatchError(
                f"{batch_dir / TRIALS_FILE}:{number} has no {', '.join(missing)} "
                "(a record of older code?)"
            )
    return records


def load_batch(protocol_dir: Path | str, name: str) -> list[dict] | None:
    """The records of `protocol_dir`'s batch `name`; None where it has no journal yet.
    Raises BatchError where a record lacks a field of `CLAIM_FIELDS`."""
    batch_dir = Path(protocol_dir) / name
    return _claim_records(batch_dir) if (batch_dir / TRIALS_FILE).is_file() else None


def load_protocol(protocol_dir: Path | str) -> tuple[list[dict], list[dict] | None]:
    """The records of `protocol_dir`'s `table1/` and of its `friction/` (None where that
    batch has no journal yet). Raises BatchError where there is no `table1/` or a record
    lacks a field of `CLAIM_FIELDS`."""
    protocol_dir = Path(protocol_dir)
    if not (protocol_dir / TABLE1_DIR).is_dir():
        raise BatchError(f"{protocol_dir} has no {TABLE1_DIR}/ directory")
    return _claim_records(protocol_dir / TABLE1_DIR), load_batch(protocol_dir, FRICTION_DIR)


def evaluate_claims(protocol_dir: Path | str) -> list[dict]:
    """The claims C1-C6 on the records of `protocol_dir` (`load_protocol`)."""
    return claims_of_records(*load_protocol(protocol_dir))


def claims_of_records(table1: Sequence[dict], friction: Sequence[dict] | None) -> list[dict]:
    """The claims C1-C6 on Table I's records and the friction sweep's (None: not run)."""
    claims = [_wide_margin_claim(claim_id, task, table1) for claim_id, task in WIDE_MARGIN_CLAIMS]
    return claims + [
        _penalty_tube_and_shorts_claim(table1),
        _high_friction_claim(friction),
        _penalty_never_tears_claim(table1, friction),
    ]


def _claim(claim_id: str, parts: Sequence[bool | None], reason: str, evidence: dict) -> dict:
    """A claim object; it holds where every part does, not where a part fails."""
    holds = False if False in parts else None if None in parts else True
    return {
        "id": claim_id,
        "claim": CLAIM_TEXTS[claim_id],
        "holds": holds,
        "reason": reason,
        "evidence": evidence,
    }


def _contrast(table1: Sequence[dict], baseline: str, task: str) -> dict | None:
    """`paired_contrasts` on Table I's records, with its rates and significance added."""
    try:
        contrast = paired_contrasts(table1, baseline, task=task)
    except ValueError as error:
        raise BatchError(f"{TABLE1_DIR}/: {error}") from None
    if contrast is None:
        return None
    return {
        **contrast,
        "proposed_rate": contrast["proposed"] / contrast["trials"],
        "baseline_rate": contrast["baseline"] / contrast["trials"],
        # scipy's p is a numpy float; the claims are written as JSON.
        "p_value": float(contrast["p_value"]),
        "favours_proposed": bool(
            contrast["p_value"] < SIGNIFICANCE
            and contrast["proposed_only"] > contrast["baseline_only"]
        ),
    }


def _contrast_reason(contrast: dict | None, baseline: str, task: str) -> str:
    heading = f"{task_name(task)}, Proposed / {controller_name(baseline)}"
    if contrast is None:
        return f"{heading}: no paired trials in {TABLE1_DIR}/"
    significance = "significant" if contrast["favours_proposed"] else "not significant"
    return f"{heading}: {contrast_text(contrast)} ({significance} for Proposed)"


def _wide_margin_claim(claim_id: str, task: str, table1: Sequence[dict]) -> dict:
    contrast = _contrast(table1, "linear", task)
    reason = _contrast_reason(contrast, "linear", task)
    if contrast is None:
        return _claim(claim_id, [None], reason, {task: None})
    difference = contrast["proposed_rate"] - contrast["baseline_rate"]
    wide = difference >= WIDE_MARGIN
    reason += (
        f"; difference {100 * difference:.3g} points "
        f"{'>=' if wide else '<'} {100 * WIDE_MARGIN:.3g}"
    )
    return _claim(claim_id, [contrast["favours_proposed"], wide], reason, {task: contrast})


def _penalty_tube_and_shorts_claim(table1: Sequence[dict]) -> dict:
    tube, shorts = _contrast(table1, "penalty", "tube"), _contrast(table1, "penalty", "shorts")
    parts = [
        None if tube is None else tube["favours_proposed"],
        None if shorts is None else not shorts["favours_proposed"],
    ]
    reason = (
        f"{_contrast_reason(tube, 'penalty', 'tube')}; "
        f"{_contrast_reason(shorts, 'penalty', 'shorts')}"
    )
    return _claim("C4", parts, reason, {"tube": tube, "shorts": shorts})


def _failure_counts(records: Sequence[dict], controller: str, causes: Sequence[str]) -> dict:
    """The trials of `controller` in `records`, the count of each failure cause, and how many
    failures are of `causes`."""
    trials = [record for record in records if record["controller"] == controller]
    failures = Counter(
        record["failure"] or "unlabelled" for record in trials if not record["success"]
    )
    return {
        "trials": len(trials),
        "failures": dict(failures),
        "causes": list(causes),
        "of_causes": sum(failures[cause] for cause in causes),
    }


def _most_failures_part(cell: dict, name: str) -> tuple[bool | None, str]:
    """Whether more than half of `cell`'s failures (`_failure_counts`) are of its causes (None
    where it has no trial), and a text of the counts."""
    if not cell["trials"]:
        return None, f"{name}: no trials"
    failures = sum(cell["failures"].values())
    text = (
        f"{name}: {'/'.join(cell['causes'])} in {cell['of_causes']} of {failures} failures "
        f"({cell['trials']} trials)"
    )
    return 2 * cell["of_causes"] > failures, text


def _high_friction_claim(friction: Sequence[dict] | None) -> dict:
    if friction is None:
        return _claim("C5", [None], f"no {FRICTION_DIR}/ records ({TRIALS_FILE} absent)", {})
    high = [r for r in friction if r["friction"] is not None and r["friction"] >= HIGH_FRICTION]
    linear = _failure_counts(high, "linear", DAMAGE_FAILURES)
    haptic = _failure_counts(high, "haptic", STALL_FAILURES)
    linear_part, linear_text = _most_failures_part(linear, "Baseline 1")
    haptic_part, haptic_text = _most_failures_part(haptic, "Proposed")
    reason = f"{FRICTION_DIR}/ at friction >= {HIGH_FRICTION:g}: {linear_text}; {haptic_text}"
    evidence = {"friction_at_least": HIGH_FRICTION, "linear": linear, "haptic": haptic}
    return _claim("C5", [linear_part, haptic_part], reason, evidence)


def _no_tears_part(records: Sequence[dict] | None, batch: str) -> tuple[bool | None, str, dict]:
    """Whether Baseline 2 has no tearing trial in `records` (None where they are not run or
    hold no trial of it), a text of the counts, and the counts (`_failure_counts`)."""
    if records is None:
        return None, f"no {batch}/ records", {}
    cell = _failure_counts(records, "penalty", TEAR_FAILURES)
    text = f"{cell['of_causes']} of {cell['trials']} trials in {batch}/"
    return (cell["of_causes"] == 0 if cell["trials"] else None), text, cell


def _penalty_never_tears_claim(table1: Sequence[dict], friction: Sequence[dict] | None) -> dict:
    table1_part, table1_text, table1_counts = _no_tears_part(table1, TABLE1_DIR)
    friction_part, friction_text, friction_counts = _no_tears_part(friction, FRICTION_DIR)
    reason = f"Baseline 2 {'/'.join(TEAR_FAILURES)}: {table1_text}, {friction_text}"
    evidence = {TABLE1_DIR: table1_counts, FRICTION_DIR: friction_counts}
    return _claim("C6", [table1_part, friction_part], reason, evidence)


def f_max_property_check(table1: Sequence[dict]) -> list[dict]:
    """Per task of Table I's records (task order of first appearance): `task`, `trials`,
    `damage_events` (trials ending `torn` or `pulled_free`), `below_f_max` (those whose
    largest sensed force / F_max, `max_normalized_force`, is below 1), their `fraction`
    (None without damage), `holds` (fraction at most `PROPERTY_CHECK_LIMIT`; True without
    damage) and `over_f_max` (the fraction of the task's trials whose sensed force passed
    F_max). Raises BatchError for a record without `max_normalized_force`."""
    checks = []
    for task in dict.fromkeys(record["task"] for record in table1):
        trials = [record for record in table1 if record["task"] == task]
        if any(record.get("max_normalized_force") is None for record in trials):
            raise BatchError(f"{TABLE1_DIR}/: a {task} record has no max_normalized_force")
        damaged = [record for record in trials if record["failure"] in DAMAGE_EVENTS]
        below = sum(record["max_normalized_force"] < 1.0 for record in damaged)
        fraction = below / len(damaged) if damaged else None
        checks.append(
            {
                "task": task,
                "trials": len(trials),
                "damage_events": len(damaged),
                "below_f_max": below,
                "fraction": fraction,
                "holds": fraction is None or fraction <= PROPERTY_CHECK_LIMIT,
                "over_f_max": sum(r["max_normalized_force"] > 1.0 for r in trials) / len(trials),
            }
        )
    return checks


def policy_seed_of(record: dict) -> int | None:
    """A record's sphere-policy training seed (None for Baseline 1, which has no policy)."""
    return record["policy_seed"]


def f_max_scale_of(record: dict) -> float | None:
    """A record's F_max scale: its swept value in an `f_max_scale` sweep, else None."""
    return record.get("sweep_value") if record.get("sweep_field") == F_MAX_SCALE_FIELD else None


def setting_records(
    table1: Sequence[dict], other: Sequence[dict], setting_of, default
) -> dict[str, dict]:
    """Per task (Table I's order) that `other` ran, per setting (Table I's `default` first,
    then those of `other` in order), the records of that setting over the trial indices of
    the task that `other` ran: Table I's for `default`. `setting_of(record)` is a record's
    setting; a record of `other` whose setting is None (Baseline 1 under a policy seed)
    belongs to every setting."""
    by_task = {}
    for task in dict.fromkeys(record["task"] for record in table1):
        task_other = [record for record in other if record["task"] == task]
        indices = {record["trial_index"] for record in task_other}
        if not indices:
            continue
        values = sorted({setting_of(r) for r in task_other} - {None, default})
        by_task[task] = {
            default: [r for r in table1 if r["task"] == task and r["trial_index"] in indices]
        } | {value: [r for r in task_other if setting_of(r) in (value, None)] for value in values}
    return by_task


def setting_rows(table1: Sequence[dict], other: Sequence[dict], setting_of, default) -> list[dict]:
    """Per task and setting of `setting_records`: `task`, `setting`, `trials` (the trial
    indices of the task that `other` ran), per controller `{successes, trials, failures}` (a
    Counter of the failures) in `controllers`, and the paired contrasts of the proposed
    controller against each baseline in `contrasts` (`stats.paired_contrasts`, None without
    shared trials)."""
    rows = []
    for task, settings in setting_records(table1, other, setting_of, default).items():
        trials = len({r["trial_index"] for records in settings.values() for r in records})
        for value, records in settings.items():
            rows.append(
                {
                    "task": task,
                    "setting": value,
                    "trials": trials,
                    "controllers": _controller_counts(records),
                    "contrasts": {
                        baseline: paired_contrasts(records, baseline, task=task)
                        for baseline in ("linear", "penalty")
                    },
                }
            )
    return rows


def _records_by_setting(table1: Sequence[dict], other: Sequence[dict], setting_of, default) -> dict:
    """Every task's records of `setting_records`, joined per setting (`default` first)."""
    joined: dict = {}
    for settings in setting_records(table1, other, setting_of, default).values():
        for value, records in settings.items():
            joined.setdefault(value, []).extend(records)
    return joined


def setting_claims(
    table1: Sequence[dict], other: Sequence[dict], setting_of, default
) -> list[dict]:
    """Per setting of `setting_records` (`default` first): `setting`, the claims C1-C4 by
    their own rules on that setting's records of every task in `claims` (a claim whose task
    `other` did not run is not measured), and C6's Table I half on them in `penalty_tears`
    (`_failure_counts` of Baseline 2's `torn` and `overforce`)."""
    results = []
    for value, records in _records_by_setting(table1, other, setting_of, default).items():
        claims = [
            _wide_margin_claim(claim_id, task, records) for claim_id, task in WIDE_MARGIN_CLAIMS
        ]
        results.append(
            {
                "setting": value,
                "claims": [*claims, _penalty_tube_and_shorts_claim(records)],
                "penalty_tears": _failure_counts(records, "penalty", TEAR_FAILURES),
            }
        )
    return results


def setting_property_checks(
    table1: Sequence[dict], other: Sequence[dict], setting_of, default
) -> list[dict]:
    """Per setting of `setting_records` (`default` first): `setting` and F_max's property
    check on that setting's records of every task in `checks` (`f_max_property_check`;
    under a scaled F_max, against the scaled F_max that the records are normalized by)."""
    return [
        {"setting": value, "checks": f_max_property_check(records)}
        for value, records in _records_by_setting(table1, other, setting_of, default).items()
    ]


def _controller_counts(records: Sequence[dict]) -> dict:
    counts: dict[str, dict] = {}
    for record in records:
        cell = counts.setdefault(
            record["controller"], {"successes": 0, "trials": 0, "failures": Counter()}
        )
        cell["trials"] += 1
        cell["successes"] += bool(record["success"])
        if not record["success"]:
            cell["failures"][record["failure"]] += 1
    return counts
