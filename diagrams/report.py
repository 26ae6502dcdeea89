"""Reports of a batch: Wilson intervals, `summary.json`, `table.md` and the friction plot.

`table.md` follows the layout of Table I of the paper (success rate SR and time to
completion TC per task and controller) with a Wilson 95% score interval on each SR, the
count of each failure cause, the median and 95th percentile of each trial's largest
sensed force and edge strain, and the paper's own figures beside ours. A sweep (of the
friction or of any scenario field) gets a table per task (SR against the swept value) and
a PNG of SR against it for the controllers, with the outcome fractions (success, stalled,
torn, ...) stacked below.
"""

from __future__ import annotations

import json
import statistics
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from diagrams.provenance import platform_fingerprint

SUMMARY_FILE = "summary.json"
TABLE_FILE = "table.md"
CONTROLLER_NAMES = {"haptic": "Proposed", "linear": "Baseline 1", "penalty": "Baseline 2"}
TASK_NAMES = {"tube": "Cloth Tube", "jacket": "Jacket", "shorts": "Shorts", "tshirt": "T-shirt"}
# Failure causes in the order they are reported: the trial monitor's, then the batch's own.
FAILURE_CAUSES = ("torn", "overforce", "stalled", "timeout", "unstable", "error", "hang")
FRICTION_FIELD = "cloth.friction"
# Table I of the paper (friction 0.2, 100 trials per cell): (SR [-], TC [s] or None).
PAPER_TABLE1 = {
    ("tube", "haptic"): (1.00, 4.43),
    ("jacket", "haptic"): (1.00, 6.30),
    ("shorts", "haptic"): (0.96, 6.52),
    ("tshirt", "haptic"): (0.92, 8.87),
    ("tube", "linear"): (1.00, 4.32),
    ("jacket", "linear"): (0.17, 6.42),
    ("shorts", "linear"): (0.00, None),
    ("tshirt", "linear"): (0.00, None),
    ("tube", "penalty"): (0.32, 5.52),
    ("jacket", "penalty"): (0.86, 6.55),
    ("shorts", "penalty"): (0.91, 6.49),
    ("tshirt", "penalty"): (0.00, None),
}
_OUTCOME_COLOURS = {
    "success": "#2ca02c",
    "timeout": "#ff7f0e",
    "stalled": "#ffbb78",
    "torn": "#d62728",
    "overforce": "#e377c2",
    "unstable": "#9467bd",
    "error": "#7f7f7f",
    "hang": "#bcbd22",
}
# Colour, marker, line style and marker size: overlapping curves stay visible.
_CONTROLLER_STYLES = {
    "haptic": ("#1f77b4", "o", "-", 8),
    "linear": ("#d62728", "s", "--", 6),
    "penalty": ("#2ca02c", "^", ":", 5),
}


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (scipy's `binomtest`)."""
    if trials <= 0 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials > 0, got {successes}/{trials}")
    interval = binomtest(successes, trials).proportion_ci(confidence, method="wilson")
    return float(interval.low), float(interval.high)


def _median_and_p95(values: Sequence[float]) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    return float(np.median(values)), float(np.percentile(values, 95))


def summarize_cell(records: Sequence[dict]) -> dict:
    """SR with its Wilson 95% interval, TC over the successes [s], failure counts, and
    the median and 95th percentile over trials of the largest sensed force (normalized
    by F_max, and in N where the records carry their `f_max`) and the largest strain."""
    successes = [record for record in records if record["success"]]
    times = [record["time_to_completion"] for record in successes]
    failures = {cause: 0 for cause in FAILURE_CAUSES}
    for record in records:
        if not record["success"]:
            cause = record["failure"] or "unlabelled"
            failures[cause] = failures.get(cause, 0) + 1
    forces = [
        record["max_normalized_force"]
        for record in records
        if record["max_normalized_force"] is not None
    ]
    newtons = [
        record["max_normalized_force"] * record["f_max"]
        for record in records
        if record["max_normalized_force"] is not None and record.get("f_max")
    ]
    strains = [
        record["max_edge_strain"] for record in records if record.get("max_edge_strain") is not None
    ]
    force_median, force_p95 = _median_and_p95(forces)
    newton_median, newton_p95 = _median_and_p95(newtons)
    strain_median, strain_p95 = _median_and_p95(strains)
    low, high = wilson_interval(len(successes), len(records))
    return {
        "trials": len(records),
        "successes": len(successes),
        "success_rate": len(successes) / len(records),
        "success_rate_ci95": [low, high],
        "time_to_completion_mean": statistics.fmean(times) if times else None,
        "time_to_completion_std": statistics.stdev(times) if len(times) > 1 else None,
        "failures": failures,
        "max_normalized_force_median": force_median,
        "max_normalized_force_p95": force_p95,
        "max_force_newtons_median": newton_median,
        "max_force_newtons_p95": newton_p95,
        "max_edge_strain_median": strain_median,
        "max_edge_strain_p95": strain_p95,
        "frictions": sorted(
            {record["friction"] for record in records if record["friction"] is not None}
        ),
        "wall_seconds_total": sum(record["wall_seconds"] or 0.0 for record in records),
    }


def sweep_point(record: dict) -> tuple[str, object]:
    """The swept field of a record and its value there (the friction unless another field
    was swept)."""
    if record.get("sweep_field"):
        return record["sweep_field"], record["sweep_value"]
    return FRICTION_FIELD, record["friction"]


def _sort_key(value) -> tuple:
    return (0, value, "") if isinstance(value, int | float) else (1, 0, str(value))


def summarize(records: Iterable[dict], *, sweep: bool) -> list[dict]:
    """One cell per task x controller (x swept value for a sweep), in the records' order
    (a sweep's by task, controller and value)."""
    groups: dict[tuple, list[dict]] = {}
    for record in records:
        key = (record["task"], record["controller"]) + (sweep_point(record) if sweep else ())
        groups.setdefault(key, []).append(record)
    cells = []
    for key, members in groups.items():
        cell = {"task": key[0], "controller": key[1]}
        if sweep:
            cell["sweep_field"], cell["sweep_value"] = key[2], key[3]
            if key[2] == FRICTION_FIELD:
                cell["friction"] = key[3]
        cell.update(summarize_cell(members))
        cells.append(cell)
    if sweep:
        cells.sort(
            key=lambda cell: (cell["task"], cell["controller"], _sort_key(cell["sweep_value"]))
        )
    return cells


def write_reports(
    records: Sequence[dict],
    out_dir: Path | str,
    *,
    sweep: bool,
    config: dict,
    run_wall_seconds: float | None = None,
) -> dict:
    """Write `summary.json`, `table.md` and, for a sweep, one PNG per task; the summary.
    run_wall_seconds [s]: wall time of the invocation that ran the batch (a resumed batch
    ran partly in earlier ones)."""
    out_dir = Path(out_dir)
    if not records:
        raise ValueError("no trial records to report")
    cells = summarize(records, sweep=sweep)
    fields = _unique(cell["sweep_field"] for cell in cells) if sweep else []
    if len(fields) > 1:
        raise ValueError(f"the records sweep several fields: {fields}")
    field = fields[0] if fields else None
    summary = {
        "mode": ("friction_sweep" if field == FRICTION_FIELD else "sweep") if sweep else "table1",
        "config": config,
        "trials": len(records),
        "run_wall_seconds": run_wall_seconds,
        "trial_wall_seconds_total": sum(record["wall_seconds"] or 0.0 for record in records),
        "code": dict(Counter(str(record.get("code")) for record in records).most_common()),
        "platforms": _platform_counts(records),
        "cells": cells,
    }
    summary["errors"] = error_messages(records)
    if sweep:
        plots = []
        for task in _unique(cell["task"] for cell in cells):
            name = "friction_sweep" if field == FRICTION_FIELD else f"sweep_{field}"
            path = out_dir / f"{name.replace('.', '_')}_{task}.png"
            plot_sweep([cell for cell in cells if cell["task"] == task], path)
            plots.append(path.name)
        summary["plots"] = plots
        table = sweep_table_markdown(cells, config, plots)
    else:
        summary["paper"] = [
            {"task": task, "controller": controller, "success_rate": sr, "time_to_completion": tc}
            for (task, controller), (sr, tc) in PAPER_TABLE1.items()
        ]
        table = table1_markdown(cells, config)
    (out_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")
    code = ", ".join(f"`{name}` ({count} trials)" for name, count in summary["code"].items())
    platforms = "; ".join(
        f"`{entry['platform']}` ({entry['trials']} trials): "
        + (
            ", ".join(f"{name} {value}" for name, value in entry["description"].items())
            or "not recorded"
        )
        for entry in summary["platforms"]
    )
    provenance = (
        f"\nCode fingerprint (`diagrams/provenance.py`): {code}.\n\n"
        f"Platform (numerical packages and CPU, `diagrams/provenance.py`): {platforms}.\n"
    )
    (out_dir / TABLE_FILE).write_text(
        "\n".join([table, provenance, *_errors_markdown(summary["errors"])])
    )
    return summary


def _platform_counts(records: Sequence[dict]) -> list[dict]:
    """The platforms the records ran on, most trials first: {platform (its fingerprint, or
    "unrecorded" for records from before platforms were recorded), description, trials}."""
    counts: Counter = Counter()
    descriptions = {}
    for record in records:
        description = record.get("platform") or {}
        name = platform_fingerprint(description) if description else "unrecorded"
        counts[name] += 1
        descriptions[name] = description
    return [
        {"platform": name, "description": descriptions[name], "trials": count}
        for name, count in counts.most_common()
    ]


def error_messages(records: Iterable[dict]) -> list[dict]:
    """Distinct messages of the trials that raised or hung, most frequent first, each with
    its count and the key of one such trial (to rerun it alone)."""
    messages: dict[str, dict] = {}
    for record in records:
        if record.get("error"):
            entry = messages.setdefault(
                record["error"], {"message": record["error"], "count": 0, "example": record["key"]}
            )
            entry["count"] += 1
    return sorted(messages.values(), key=lambda entry: -entry["count"])


def _errors_markdown(errors: Sequence[dict], shown: int = 10) -> list[str]:
    if not errors:
        return []
    lines = ["## Trials that raised or hung", ""]
    lines += [f"- {e['count']} x `{e['message']}` (e.g. `{e['example']}`)" for e in errors[:shown]]
    if len(errors) > shown:
        lines.append(f"- ... {len(errors) - shown} more distinct messages in summary.json")
    return lines + [""]


def _unique(values: Iterable) -> list:
    return list(dict.fromkeys(values))


def _percent(rate: float | None) -> str:
    return "N/A" if rate is None else f"{100 * rate:.0f}%"


def _seconds(value: float | None) -> str:
    return "N/A" if value is None else f"{value:.2f}s"


def _sr_with_interval(cell: dict) -> str:
    low, high = cell["success_rate_ci95"]
    return f"{_percent(cell['success_rate'])} [{100 * low:.0f}, {100 * high:.0f}]"


def _failure_counts(cell: dict) -> str:
    counts = [f"{count} {cause}" for cause, count in cell["failures"].items() if count]
    return ", ".join(counts) if counts else "none"


def _controller_name(controller: str) -> str:
    return CONTROLLER_NAMES.get(controller, controller)


def _task_name(task: str) -> str:
    return TASK_NAMES.get(task, task)


def _task_by_controller(tasks, controllers, by_key: dict, describe) -> list[str]:
    """Markdown table lines: a row per task, a column per controller, `describe(cell)` in
    each cell (`-` where no trial ran)."""
    lines = _header(["Task"] + [_controller_name(c) for c in controllers])
    for task in tasks:
        cells = [by_key.get((task, controller)) for controller in controllers]
        row = [_task_name(task)] + [describe(cell) if cell else "-" for cell in cells]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def _header(columns: Sequence[str]) -> list[str]:
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def table1_markdown(cells: Sequence[dict], config: dict) -> str:
    """Table I of the paper, ours beside the paper's, then the failure causes."""
    tasks = _unique(cell["task"] for cell in cells)
    controllers = _unique(cell["controller"] for cell in cells)
    by_key = {(cell["task"], cell["controller"]): cell for cell in cells}
    frictions = sorted({friction for cell in cells for friction in cell["frictions"]})
    trials = sorted({cell["trials"] for cell in cells})
    lines = [
        "# Table I: success rate (SR) and time to completion (TC)",
        "",
        f"Friction {', '.join(f'{f:g}' for f in frictions) or 'of the scenarios'}; "
        f"{'/'.join(map(str, trials))} trials per cell; batch seed {config.get('seed', '?')}. "
        "SR [Wilson 95% interval, %]; TC: mean over the successful trials. "
        "Paper: Table I of Clegg et al. (friction 0.2, 100 trials per cell).",
        "",
    ]
    columns = ["Task"]
    for controller in controllers:
        name = _controller_name(controller)
        columns += [f"{name} SR", f"{name} TC", f"{name} paper SR / TC"]
    lines += _header(columns)
    for task in tasks:
        row = [_task_name(task)]
        for controller in controllers:
            cell = by_key.get((task, controller))
            paper = PAPER_TABLE1.get((task, controller))
            row += [
                _sr_with_interval(cell) if cell else "-",
                _seconds(cell["time_to_completion_mean"]) if cell else "-",
                f"{_percent(paper[0])} / {_seconds(paper[1])}" if paper else "-",
            ]
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", "## Failure causes (number of trials)", ""]
    lines += _task_by_controller(tasks, controllers, by_key, _failure_counts)
    lines += [
        "",
        "torn: an edge passed the fabric's limit strain; overforce: a sensed force passed "
        "F_max (it ends the trial unless the scenario's overforce_ends_trial is off); "
        "stalled: not through the last loop within the control time, the hand within 1 cm of "
        "where it was 2 s before the end; timeout: any other end of the control time; "
        "unstable: the cloth simulation diverged; error: the trial raised; hang: killed at the "
        "wall-clock limit.",
        "",
        "## Largest sensed force and strain per trial (median / 95th percentile)",
        "",
    ]
    lines += _task_by_controller(tasks, controllers, by_key, _force_and_strain)
    lines += ["", "Force as a fraction of F_max (and in N where the trials record F_max).", ""]
    return "\n".join(lines)


def _fraction(value: float | None, digits: int = 2) -> str:
    return "N/A" if value is None else f"{value:.{digits}f}"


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
        f"{text}; strain {_fraction(cell['max_edge_strain_median'], 3)} / "
        f"{_fraction(cell['max_edge_strain_p95'], 3)}"
    )


def _value_text(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def sweep_table_markdown(cells: Sequence[dict], config: dict, plots: Sequence[str]) -> str:
    """SR [Wilson 95%], failure counts, force and strain against the swept value, one
    table per task."""
    field = cells[0]["sweep_field"]
    title = "cloth friction" if field == FRICTION_FIELD else f"`{field}`"
    lines = [f"# Sweep: success rate against {title}", ""]
    for task, plot in zip(_unique(cell["task"] for cell in cells), plots, strict=True):
        task_cells = [cell for cell in cells if cell["task"] == task]
        controllers = _unique(cell["controller"] for cell in task_cells)
        by_key = {(cell["controller"], repr(cell["sweep_value"])): cell for cell in task_cells}
        trials = sorted({cell["trials"] for cell in task_cells})
        lines += [
            f"## {_task_name(task)}",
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
            name = _controller_name(controller)
            columns += [f"{name} SR", f"{name} failures", f"{name} force, strain"]
        lines += _header(columns)
        values = _unique(cell["sweep_value"] for cell in task_cells)
        for value in sorted(values, key=_sort_key):
            row = [_value_text(value)]
            for controller in controllers:
                cell = by_key.get((controller, repr(value)))
                row += (
                    [_sr_with_interval(cell), _failure_counts(cell), _force_and_strain(cell)]
                    if cell
                    else ["-", "-", "-"]
                )
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines)


def plot_sweep(cells: Sequence[dict], path: Path) -> None:
    """PNG of one task's sweep: SR against the swept value per controller (Wilson 95%
    bands) on top; below, for each controller, the fraction of trials ending in each
    outcome. Values that are not all numbers are spaced evenly and labelled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    controllers = _unique(cell["controller"] for cell in cells)
    field = cells[0]["sweep_field"]
    values = sorted(_unique(cell["sweep_value"] for cell in cells), key=_sort_key)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    position = {repr(v): (v if numeric else index) for index, v in enumerate(values)}
    label = "friction coefficient" if field == FRICTION_FIELD else field
    figure = plt.figure(figsize=(4.0 * max(len(controllers), 2), 7.0), layout="constrained")
    grid = figure.add_gridspec(2, len(controllers), height_ratios=[1.4, 1.0])
    top = figure.add_subplot(grid[0, :])
    for index, controller in enumerate(controllers):
        series = sorted(
            (cell for cell in cells if cell["controller"] == controller),
            key=lambda cell: _sort_key(cell["sweep_value"]),
        )
        friction = [position[repr(cell["sweep_value"])] for cell in series]
        colour, marker, line, size = _CONTROLLER_STYLES.get(controller, (f"C{index}", "o", "-", 6))
        top.plot(
            friction,
            [100 * cell["success_rate"] for cell in series],
            color=colour,
            marker=marker,
            linestyle=line,
            markersize=size,
            label=_controller_name(controller),
        )
        top.fill_between(
            friction,
            [100 * cell["success_rate_ci95"][0] for cell in series],
            [100 * cell["success_rate_ci95"][1] for cell in series],
            color=colour,
            alpha=0.15,
            linewidth=0,
        )
        bottom = figure.add_subplot(grid[1, index], sharex=top)
        outcomes = ["success"] + [
            cause for cause in FAILURE_CAUSES if any(cell["failures"].get(cause) for cell in series)
        ]
        fractions = [
            [
                (cell["successes"] if outcome == "success" else cell["failures"][outcome])
                / cell["trials"]
                * 100
                for cell in series
            ]
            for outcome in outcomes
        ]
        bottom.stackplot(
            friction,
            fractions,
            labels=outcomes,
            colors=[_OUTCOME_COLOURS.get(outcome, "#cccccc") for outcome in outcomes],
            alpha=0.85,
        )
        bottom.set_title(_controller_name(controller), fontsize=10)
        bottom.set_ylim(0, 100)
        bottom.set_xlabel(label)
        if not numeric:
            bottom.set_xticks(range(len(values)), [_value_text(v) for v in values])
        if index == 0:
            bottom.set_ylabel("outcome [% of trials]")
    shown = ["success"] + [
        cause for cause in FAILURE_CAUSES if any(cell["failures"].get(cause) for cell in cells)
    ]
    handles = {
        outcome: plt.Rectangle((0, 0), 1, 1, color=_OUTCOME_COLOURS.get(outcome, "#cccccc"))
        for outcome in shown
    }
    figure.legend(handles.values(), handles.keys(), loc="outside lower center", ncol=len(handles))
    trials = sorted({cell["trials"] for cell in cells})
    top.set_title(
        f"{_task_name(cells[0]['task'])}: success rate against {label} "
        f"({'/'.join(map(str, trials))} trials per point, shaded: Wilson 95%)"
    )
    top.set_ylabel("success rate [%]")
    top.set_ylim(-3, 103)
    top.grid(alpha=0.3)
    top.legend(loc="lower left")
    figure.savefig(path, dpi=120)
    plt.close(figure)


def trial_identity(record: dict) -> str:
    """The record's key without its scenario override: the same task, controller, trial
    seed, policy seed and friction point, whatever `--scenario_text` the batch ran with."""
    return record["key"].split("/override=")[0]


def _matcher(across_settings: bool):
    return trial_identity if across_settings else (lambda record: record["key"])


def replication_markdown(
    first: Sequence[dict], second: Sequence[dict], *, across_settings: bool = False
) -> str:
    """A table of how the trials of `second` that `first` also holds (same keys: same
    task, controller, trial seed, policy seed and setting; with `across_settings`, any
    scenario override) reproduce it, per cell: the successes of each, the trials whose
    success flips, whose outcome label changes, and whose largest sensed force is
    bit-identical. Two runs of the same code on two platforms differ only by
    floating-point rounding; two settings differ by the setting too."""
    identity = _matcher(across_settings)
    by_key = {identity(record): record for record in first}
    cells: dict[tuple[str, str], Counter] = {}
    for record in second:
        other = by_key.get(identity(record))
        if other is None:
            continue
        cell = cells.setdefault((record["task"], record["controller"]), Counter())
        cell["trials"] += 1
        cell["first"] += bool(other["success"])
        cell["second"] += bool(record["success"])
        cell["flips"] += bool(other["success"]) != bool(record["success"])
        cell["labels"] += (other["failure"] or "success") != (record["failure"] or "success")
        cell["identical"] += other["max_normalized_force"] == record["max_normalized_force"]
    columns = ("trials", "first", "second", "flips", "labels", "identical")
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
    tasks, controllers = list(TASK_NAMES), list(CONTROLLER_NAMES)

    def order(cell_key: tuple[str, str]) -> tuple:
        task, controller = cell_key
        return (
            tasks.index(task) if task in tasks else len(tasks),
            task,
            controllers.index(controller) if controller in controllers else len(controllers),
        )

    for task, controller in sorted(cells, key=order):
        cell = cells[(task, controller)]
        total.update(cell)
        values = " | ".join(str(cell[name]) for name in columns)
        lines.append(f"| {_task_name(task)} | {_controller_name(controller)} | {values} |")
    lines.append("| all | all | " + " | ".join(str(total[name]) for name in columns) + " |")
    return "\n".join(lines) + "\n"


def paired_contrasts(records: Sequence[dict], baseline: str, *, task: str) -> dict | None:
    """The proposed controller against `baseline` on `task`, over the trials both ran
    (the same trial seed, so the same initial state; `records` hold one policy seed):
    successes of each, the discordant pairs (`proposed_only`, `baseline_only`) and
    McNemar's exact two-sided p (the binomial test of the discordant pairs at 1/2; 1 where
    there are none). None if no trial is shared. Raises ValueError for records of several
    policy seeds."""
    seeds = {r["policy_seed"] for r in records if r["policy_seed"] is not None}
    if len(seeds) > 1:
        raise ValueError(f"records of several policy seeds {sorted(seeds)}: pair one at a time")

    def outcomes(controller: str) -> dict:
        return {
            (record["trial_index"], record["seed"]): bool(record["success"])
            for record in records
            if record["task"] == task and record["controller"] == controller
        }

    proposed, other = outcomes("haptic"), outcomes(baseline)
    shared = sorted(proposed.keys() & other.keys())
    if not shared:
        return None
    proposed_only = sum(proposed[k] and not other[k] for k in shared)
    baseline_only = sum(other[k] and not proposed[k] for k in shared)
    discordant = proposed_only + baseline_only
    return {
        "trials": len(shared),
        "proposed": sum(proposed[k] for k in shared),
        "baseline": sum(other[k] for k in shared),
        "proposed_only": proposed_only,
        "baseline_only": baseline_only,
        "p_value": binomtest(proposed_only, discordant).pvalue if discordant else 1.0,
    }


def contrasts_markdown(batches: dict[str, Sequence[dict]]) -> str:
    """Per task and baseline, the paired contrast Proposed - baseline
    (`paired_contrasts`) in each named batch, side by side."""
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
                cells.append(
                    "-"
                    if contrast is None
                    else f"{contrast['proposed']} / {contrast['baseline']} of {contrast['trials']} "
                    f"({contrast['proposed_only']}, {contrast['baseline_only']}), "
                    f"p = {contrast['p_value']:.3g}"
                )
            name = f"Proposed - {_controller_name(baseline)}"
            lines.append(f"| {_task_name(task)} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _read_records(directory: str) -> list[dict]:
    with (Path(directory) / "trials.jsonl").open() as lines:
        return [json.loads(line) for line in lines]


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(
        description="Compare two batches' common trials: python diagrams/report.py FIRST SECOND"
    )
    parser.add_argument("first", help="output directory of the first batch")
    parser.add_argument("second", help="output directory of the second batch")
    parser.add_argument(
        "--across-settings",
        action="store_true",
        help="pair trials whatever scenario override each batch ran with (two settings of "
        "the same trials), and add the paired contrasts of both batches",
    )
    arguments = parser.parse_args()
    first, second = _read_records(arguments.first), _read_records(arguments.second)
    print(replication_markdown(first, second, across_settings=arguments.across_settings))
    if arguments.across_settings:
        shared = {trial_identity(record) for record in first} & {
            trial_identity(record) for record in second
        }
        print(
            contrasts_markdown(
                {
                    name: [record for record in records if trial_identity(record) in shared]
                    for name, records in ((arguments.first, first), (arguments.second, second))
                }
            )
        )
