"""The plot of a sweep: success rate against the swept value per controller, the largest
sensed force against F_max, and the fraction of trials ending in each outcome."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from diagrams.evaluation.markdown import value_text
from diagrams.evaluation.paper import controller_name, task_name
from diagrams.evaluation.spec import FRICTION_FIELD
from diagrams.evaluation.stats import FAILURE_CAUSES, sweep_sort_key, unique

_OUTCOME_COLOURS = {
    "success": "#2ca02c",
    "timeout": "#ff7f0e",
    "stalled": "#ffbb78",
    "torn": "#d62728",
    "overforce": "#e377c2",
    "pulled_free": "#8c564b",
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


def _line_with_band(axes, abscissae, values, low, high, style, label) -> None:
    """One controller's line on `axes` with its band from `low` to `high`, in its `style`
    (colour, marker, line style, marker size)."""
    colour, marker, line, size = style
    axes.plot(
        abscissae, values, color=colour, marker=marker, linestyle=line, markersize=size, label=label
    )
    axes.fill_between(abscissae, low, high, color=colour, alpha=0.15, linewidth=0)


def plot_sweep(cells: Sequence[dict], path: Path) -> None:
    """PNG of one task's sweep (`stats.summarize` cells): SR against the swept value per
    controller (Wilson 95% bands) on top; in the middle, the trials' largest sensed force
    [F_max] (median, and a band up to the 95th percentile; log scale, F_max drawn), so that
    a flat SR shows how far it is from damage; below, for each controller, the fraction of
    trials ending in each outcome. Values that are not all numbers are spaced evenly and
    labelled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    controllers = unique(cell["controller"] for cell in cells)
    field = cells[0]["sweep_field"]
    values = sorted(unique(cell["sweep_value"] for cell in cells), key=sweep_sort_key)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    position = {repr(v): (v if numeric else index) for index, v in enumerate(values)}
    label = "friction coefficient" if field == FRICTION_FIELD else field
    figure = plt.figure(figsize=(4.0 * max(len(controllers), 2), 9.5), layout="constrained")
    grid = figure.add_gridspec(3, len(controllers), height_ratios=[1.4, 0.9, 1.0])
    top = figure.add_subplot(grid[0, :])
    middle = figure.add_subplot(grid[1, :], sharex=top)
    for index, controller in enumerate(controllers):
        series = sorted(
            (cell for cell in cells if cell["controller"] == controller),
            key=lambda cell: sweep_sort_key(cell["sweep_value"]),
        )
        abscissae = [position[repr(cell["sweep_value"])] for cell in series]
        colour, marker, line, size = _CONTROLLER_STYLES.get(controller, (f"C{index}", "o", "-", 6))
        _line_with_band(
            top,
            abscissae,
            [100 * cell["success_rate"] for cell in series],
            [100 * cell["success_rate_ci95"][0] for cell in series],
            [100 * cell["success_rate_ci95"][1] for cell in series],
            (colour, marker, line, size),
            controller_name(controller),
        )
        forced = [cell for cell in series if cell["max_normalized_force_median"] is not None]
        if forced:
            medians = [cell["max_normalized_force_median"] for cell in forced]
            _line_with_band(
                middle,
                [position[repr(cell["sweep_value"])] for cell in forced],
                medians,
                medians,
                [cell["max_normalized_force_p95"] for cell in forced],
                (colour, marker, line, size),
                controller_name(controller),
            )
        bottom = figure.add_subplot(grid[2, index], sharex=top)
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
            abscissae,
            fractions,
            labels=outcomes,
            colors=[_OUTCOME_COLOURS.get(outcome, "#cccccc") for outcome in outcomes],
            alpha=0.85,
        )
        bottom.set_title(controller_name(controller), fontsize=10)
        bottom.set_ylim(0, 100)
        bottom.set_xlabel(label)
        if not numeric:
            bottom.set_xticks(range(len(values)), [value_text(v) for v in values])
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
        f"{task_name(cells[0]['task'])}: success rate against {label} "
        f"({'/'.join(map(str, trials))} trials per point, shaded: Wilson 95%)"
    )
    top.set_ylabel("success rate [%]")
    top.set_ylim(-3, 103)
    top.grid(alpha=0.3)
    top.legend(loc="lower left")
    middle.axhline(1.0, color="black", linewidth=1.0, linestyle="--", label="F_max")
    middle.set_yscale("log")
    lowest = min(
        (
            cell["max_normalized_force_median"]
            for cell in cells
            if cell["max_normalized_force_median"]
        ),
        default=1e-3,
    )
    middle.set_ylim(min(lowest / 2.0, 0.1), 2.0)
    middle.set_ylabel("largest sensed force [F_max]")
    middle.set_title(
        "largest sensed force per trial: median, band to the 95th percentile", fontsize=10
    )
    middle.grid(alpha=0.3, which="both")
    middle.legend(loc="center left", fontsize=8)
    figure.savefig(path, dpi=120)
    plt.close(figure)
