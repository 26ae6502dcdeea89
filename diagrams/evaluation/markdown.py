"""Markdown tables of a batch's statistics: Table I beside the paper's, a sweep's tables,
the provenance and error lines, replications, paired contrasts and the paper's claims."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from diagrams.evaluation.paper import (
    PAPER_TABLE1,
    TASK_NAMES,
    controller_name,
    paper_order,
    task_name,
)
from diagrams.evaluation.spec import FRICTION_FIELD
from diagrams.evaluation.stats import (
    REPLICATION_COLUMNS,
    paired_contrasts,
    solver_robustness,
    sweep_sort_key,
    unique,
)

FAILURE_LEGEND = (
    "torn: a 50 mm gauge chord passed the fabric's rupture strain; overforce: a sensed "
    "force passed F_max (it ends the trial unless the scenario's overforce_ends_trial is "
    "off); pulled_free: a hold's force on the cloth passed the holder's capacity (a "
    "pinch's); "
    "stalled: not through the last loop within the control time, the hand within 1 cm of "
    "where it was 2 s before the end; timeout: any other end of the control time; "
    "unstable: the cloth simulation diverged; error: the trial raised; hang: killed at the "
    "wall-clock limit."
)


def _percent(rate: float | None) -> str:
    return "N/A" if rate is None else f"{100 * rate:.0f}%"


def _seconds(value: float | None) -> str:
    return "N/A" if value is None else f"{value:.2f}s"


def value_text(value) -> str:
    """A swept value as a table or axis shows it."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def _fraction(value: float | None, digits: int = 2) -> str:
    return "N/A" if value is None else f"{value:.{digits}f}"


def _sr_with_interval(cell: dict) -> str:
    low, high = cell["success_rate_ci95"]
    return f"{_percent(cell['success_rate'])} [{100 * low:.0f}, {100 * high:.0f}]"


def _failure_counts(cell: dict) -> str:
    counts = [f"{count} {cause}" for cause, count in cell["failures"].items() if count]
    return ", ".join(counts) if counts else "none"


def _force_and_strain(cell: dict) -> str:
    text = (
        f"force {_fraction(cell['max_normalized_force_median'])} / "
        f"{_fraction(cell['max_normalized_force_p95'])} F_max"
    )
    if cell["max_force_newtons_median"] is not None:
        text += (
            f" ({_fraction(cell['max_force_newtons_median'])} / "
            f"{_fraction(cell['max_force_newtons_p95'])} N)"
        )
    return (
        f"{text}; gauge strain {_fraction(cell['max_gauge_strain_median'], 3)} / "
        f"{_fraction(cell['max_gauge_strain_p95'], 3)}"
    )


def _header(columns: Sequence[str]) -> list[str]:
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _task_by_controller(tasks, controllers, by_key: dict, describe) -> list[str]:
    """Markdown table lines: a row per task, a column per controller, `describe(cell)` in
    each cell (`-` where no trial ran)."""
    lines = _header(["Task"] + [controller_name(c) for c in controllers])
    for task in tasks:
        cells = [by_key.get((task, controller)) for controller in controllers]
        lines.append(_row([task_name(task)] + [describe(cell) if cell else "-" for cell in cells]))
    return lines


def table1_markdown(cells: Sequence[dict], config: dict) -> str:
    """Table I of the paper, ours beside the paper's (where the paper has any of the
    batch's cells), then the failure causes."""
    tasks = unique(cell["task"] for cell in cells)
    controllers = unique(cell["controller"] for cell in cells)
    by_key = {(cell["task"], cell["controller"]): cell for cell in cells}
    frictions = sorted({friction for cell in cells for friction in cell["frictions"]})
    trials = sorted({cell["trials"] for cell in cells})
    in_paper = any(key in PAPER_TABLE1 for key in by_key)
    title = "Table I: success rate" if in_paper else "Success rate"
    paper_note = " Paper: Table I of Clegg et al. (friction 0.2, 100 trials per cell)."
    lines = [
        f"# {title} (SR) and time to completion (TC)",
        "",
        f"Friction {', '.join(f'{f:g}' for f in frictions) or 'of the scenarios'}; "
        f"{'/'.join(map(str, trials))} trials per cell; batch seed {config.get('seed', '?')}. "
        "SR [Wilson 95% interval, %]; TC: mean over the successful trials."
        + (paper_note if in_paper else ""),
        "",
    ]
    columns = ["Task"]
    for controller in controllers:
        name = controller_name(controller)
        columns += [f"{name} SR", f"{name} TC"]
        if in_paper:
            columns.append(f"{name} paper SR / TC")
    lines += _header(columns)
    for task in tasks:
        row = [task_name(task)]
        for controller in controllers:
            cell = by_key.get((task, controller))
            paper = PAPER_TABLE1.get((task, controller))
            row += [
                _sr_with_interval(cell) if cell else "-",
                _seconds(cell["time_to_completion_mean"]) if cell else "-",
            ]
            if in_paper:
                row.append(f"{_percent(paper[0])} / {_seconds(paper[1])}" if paper else "-")
        lines.append(_row(row))
    lines += ["", "## Failure causes (number of trials)", ""]
    lines += _task_by_controller(tasks, controllers, by_key, _failure_counts)
    lines += [
        "",
        FAILURE_LEGEND,
        "",
        "## Largest sensed force and gauge strain per trial (median / 95th percentile)",
        "",
    ]
    lines += _task_by_controller(tasks, controllers, by_key, _force_and_strain)
    lines += ["", "Force as a fraction of F_max (and in N where the trials record F_max).", ""]
    return "\n".join(lines)


def sweep_table_markdown(cells: Sequence[dict], config: dict, plots: Sequence[str]) -> str:
    """SR [Wilson 95%], failure counts, force and strain against the swept value, one
    table per task, each under its plot (`plots`: one file name per task)."""
    field = cells[0]["sweep_field"]
    title = "cloth friction" if field == FRICTION_FIELD else f"`{field}`"
    lines = [f"# Sweep: success rate against {title}", ""]
    for task, plot in zip(unique(cell["task"] for cell in cells), plots, strict=True):
        task_cells = [cell for cell in cells if cell["task"] == task]
        controllers = unique(cell["controller"] for cell in task_cells)
        by_key = {(cell["controller"], repr(cell["sweep_value"])): cell for cell in task_cells}
        trials = sorted({cell["trials"] for cell in task_cells})
        lines += [
            f"## {task_name(task)}",
            "",
            f"{'/'.join(map(str, trials))} trials per point; batch seed "
            f"{config.get('seed', '?')}; SR [Wilson 95% interval, %]; force and strain: "
            "median / 95th percentile of each trial's largest.",
            "",
            f"![success rate against {field}]({plot})",
            "",
        ]
        columns = [field]
        for controller in controllers:
            name = controller_name(controller)
            columns += [f"{name} SR", f"{name} failures", f"{name} force, strain"]
        lines += _header(columns)
        values = unique(cell["sweep_value"] for cell in task_cells)
        for value in sorted(values, key=sweep_sort_key):
            row = [value_text(value)]
            for controller in controllers:
                cell = by_key.get((controller, repr(value)))
                row += (
                    [_sr_with_interval(cell), _failure_counts(cell), _force_and_strain(cell)]
                    if cell
                    else ["-", "-", "-"]
                )
            lines.append(_row(row))
        lines.append("")
    return "\n".join(lines)


def provenance_markdown(code: dict[str, int], platforms: Sequence[dict]) -> str:
    """The code fingerprints (`code`: fingerprint -> trials) and platforms
    (`stats.platform_counts`) of a batch's records."""
    code_text = ", ".join(f"`{name}` ({count} trials)" for name, count in code.items())
    platform_text = "; ".join(
        f"`{entry['platform']}` ({entry['trials']} trials): "
        + (
            ", ".join(f"{name} {value}" for name, value in entry["description"].items())
            or "not recorded"
        )
        for entry in platforms
    )
    return (
        f"\nCode fingerprint (`diagrams/evaluation/provenance.py`): {code_text}.\n\n"
        "Platform (numerical packages and CPU, `diagrams/evaluation/provenance.py`): "
        f"{platform_text}.\n"
    )


def errors_markdown(errors: Sequence[dict], shown: int = 10) -> list[str]:
    """Lines listing the first `shown` messages of `stats.error_messages`; none if empty."""
    if not errors:
        return []
    lines = ["## Trials that raised or hung", ""]
    lines += [f"- {e['count']} x `{e['message']}` (e.g. `{e['example']}`)" for e in errors[:shown]]
    if len(errors) > shown:
        lines.append(f"- ... {len(errors) - shown} more distinct messages in summary.json")
    return lines + [""]


def replication_markdown(cells: dict[tuple[str, str], Counter]) -> str:
    """A table of `stats.replication_counts`, a row per cell in the paper's order and a
    row of totals."""
    lines = _header(
        [
            "Task",
            "Controller",
            "Trials in both",
            "Successes, first",
            "Successes, second",
            "Success flips",
            "Outcome label changes",
            "Bit-identical largest force",
        ]
    )
    total: Counter = Counter()
    for task, controller in sorted(cells, key=lambda key: paper_order(*key)):
        cell = cells[(task, controller)]
        total.update(cell)
        values = [str(cell[name]) for name in REPLICATION_COLUMNS]
        lines.append(_row([task_name(task), controller_name(controller), *values]))
    lines.append(_row(["all", "all", *(str(total[name]) for name in REPLICATION_COLUMNS)]))
    return "\n".join(lines) + "\n"


def robustness_markdown(cells: dict[tuple[str, str], Counter]) -> str:
    """Criterion (b) (`stats.solver_robustness`) per cell of `replication_counts`, in the
    paper's order, with a last line saying whether every cell passes."""
    lines = _header(
        [
            "Task",
            "Controller",
            "Trials in both",
            "Successes, first / second",
            "Flips (fraction)",
            "Count difference (allowed)",
            "Robust",
        ]
    )
    verdicts = []
    for task, controller in sorted(cells, key=lambda key: paper_order(*key)):
        cell = cells[(task, controller)]
        verdict = solver_robustness(cell)
        verdicts.append(verdict["robust"])
        lines.append(
            _row(
                [
                    task_name(task),
                    controller_name(controller),
                    str(cell["trials"]),
                    f"{cell['first']} / {cell['second']}",
                    f"{cell['flips']} ({verdict.get('flip_fraction', 0.0):.2f})",
                    f"{verdict.get('count_difference', 0):+d} "
                    f"({verdict.get('allowed_difference', 0.0):.2f})",
                    "yes" if verdict["robust"] else "no",
                ]
            )
        )
    passed = bool(verdicts) and all(verdicts)
    return "\n".join(lines) + f"\n\nEvery cell robust: {'yes' if passed else 'no'}\n"


def contrast_text(contrast: dict) -> str:
    """A paired contrast (`stats.paired_contrasts`): `P / B of trials (P only, B only), p`."""
    return (
        f"{contrast['proposed']} / {contrast['baseline']} of {contrast['trials']} "
        f"({contrast['proposed_only']}, {contrast['baseline_only']}), "
        f"p = {contrast['p_value']:.3g}"
    )


def contrasts_markdown(batches: dict[str, Sequence[dict]]) -> str:
    """Per task and baseline, the paired contrast Proposed - baseline
    (`stats.paired_contrasts`) in each named batch, side by side."""
    lines = _header(
        [
            "Task",
            "Contrast",
            *(f"{name}: successes P / B (P only, B only), McNemar p" for name in batches),
        ]
    )
    tasks = [
        task for task in TASK_NAMES if any(r["task"] == task for b in batches.values() for r in b)
    ]
    for task in tasks:
        for baseline in ("linear", "penalty"):
            cells = []
            for records in batches.values():
                contrast = paired_contrasts(records, baseline, task=task)
                cells.append("-" if contrast is None else contrast_text(contrast))
            name = f"Proposed - {controller_name(baseline)}"
            lines.append(_row([task_name(task), name, *cells]))
    return "\n".join(lines) + "\n"


# A claim's `holds` (`claims.evaluate_claims`) as the tables write it.
HOLDS_WORDS = {True: "yes", False: "no", None: "not measured"}


def claims_markdown(claims: Sequence[dict]) -> str:
    """A table of the paper's claims (`claims.evaluate_claims`): a row per claim, whether it
    holds (yes, no, or not measured where its records are missing) and why."""
    lines = _header(["Claim", "Statement", "Holds", "Reason"])
    for claim in claims:
        holds = HOLDS_WORDS[claim["holds"]]
        lines.append(_row([claim["id"], claim["claim"], holds, claim["reason"]]))
    return "\n".join(lines) + "\n"


def setting_markdown(rows: Sequence[dict], setting: str) -> str:
    """A table of Table I's outcomes under other settings (`claims.setting_rows`): a row
    per task and value of `setting` (the column's name), each controller's successes of its
    trials with the failures, and the paired contrasts."""
    controllers = ("haptic", "linear", "penalty")
    lines = _header(
        [
            "Task",
            setting,
            *(controller_name(c) for c in controllers),
            *(f"Proposed - {controller_name(c)}" for c in controllers[1:]),
        ]
    )
    for row in rows:
        cells = []
        for controller in controllers:
            cell = row["controllers"].get(controller)
            if cell is None:
                cells.append("-")
                continue
            failures = ", ".join(f"{n} {cause}" for cause, n in cell["failures"].most_common())
            cells.append(
                f"{cell['successes']} / {cell['trials']}" + (f" ({failures})" if failures else "")
            )
        contrasts = [row["contrasts"][c] for c in controllers[1:]]
        lines.append(
            _row(
                [
                    task_name(row["task"]),
                    value_text(row["setting"]),
                    *cells,
                    *("-" if c is None else contrast_text(c) for c in contrasts),
                ]
            )
        )
    return "\n".join(lines) + "\n"


def setting_claims_markdown(results: Sequence[dict], setting: str) -> str:
    """A table of the claims under other settings (`claims.setting_claims`): a row per value
    of `setting` (the column's name), whether each of C1-C4 holds with the contrasts that
    decided it, and Baseline 2's tearing trials (C6's Table I half)."""
    first = results[0]["claims"] if results else []
    lines = _header([setting, *(claim["id"] for claim in first), "Baseline 2 torn/overforce"])
    for result in results:
        cells = []
        for claim in result["claims"]:
            contrasts = [
                f"{task_name(task)} {contrast_text(contrast)}"
                for task, contrast in claim["evidence"].items()
                if contrast is not None
            ]
            cells.append(f"{HOLDS_WORDS[claim['holds']]}: {'; '.join(contrasts) or 'no trials'}")
        tears = result["penalty_tears"]
        lines.append(
            _row(
                [
                    value_text(result["setting"]),
                    *cells,
                    f"{tears['of_causes']} of {tears['trials']}",
                ]
            )
        )
    return "\n".join(lines) + "\n"


PROPERTY_CHECK_COLUMNS = (
    "Task",
    "Trials",
    "Damage events",
    "Below F_max",
    "Holds (at most 5%)",
    "Over F_max",
)


def _property_check_cells(check: dict) -> list[str]:
    below = (
        "none"
        if check["fraction"] is None
        else f"{check['below_f_max']} ({100 * check['fraction']:.0f}%)"
    )
    return [
        task_name(check["task"]),
        str(check["trials"]),
        str(check["damage_events"]),
        below,
        "yes" if check["holds"] else "no",
        f"{100 * check['over_f_max']:.0f}%",
    ]


def property_check_markdown(checks: Sequence[dict]) -> str:
    """A table of F_max's property check (`claims.f_max_property_check`): per task, the
    damage events below F_max, whether the check holds, and the trials over F_max."""
    lines = _header(list(PROPERTY_CHECK_COLUMNS))
    lines += [_row(_property_check_cells(check)) for check in checks]
    return "\n".join(lines) + "\n"


def setting_property_check_markdown(results: Sequence[dict], setting: str) -> str:
    """A table of F_max's property check under other settings
    (`claims.setting_property_checks`): `property_check_markdown`'s rows, each after the
    value of `setting` (the first column's name)."""
    lines = _header([setting, *PROPERTY_CHECK_COLUMNS])
    lines += [
        _row([value_text(result["setting"]), *_property_check_cells(check)])
        for result in results
        for check in result["checks"]
    ]
    return "\n".join(lines) + "\n"
