"""Trace the trials that go against the paper, for each of its claims that does not hold.

    python -m studies.claim_traces results/protocol_v3 --out docs/claims [--per-cell 3] \
        [--claims C1,C3] [--no-picture]

For each claim that `python diagrams/report.py DIR --claims` finds not holding, the cells it
rests on and, in each, up to `--per-cell` trials whose result goes against the paper's
direction, lowest trial indices first:
- C1-C3 (Table I, the claim's task): the proposed controller's failures and Baseline 1's
  successes;
- C4 (Table I): the tube's Baseline 2 successes and proposed failures, the shorts' Baseline 2
  failures;
- C5 (the friction sweep at friction >= 0.5, highest friction first): Baseline 1's trials
  that end other than by damage (successes included) and the proposed controller's trials
  that end other than by a stall or timeout (successes included);
- C6 (Table I and the friction sweep): Baseline 2's trials that tore (`torn`, `overforce`).

Each trial is rerun from its record twice: with the tracer of `diagrams/evaluation/trace.py`
(`trace.csv`, `trace.png`, `trace.json`; the rerun must reproduce the record), and with
Meshcat recording a replay (`replay.html`), of which headless Chromium takes `moment.png`
at the record's last simulated time (the failure, or the pass), seen from beside the hand
unless `--camera` says otherwise. Everything goes to
`OUT/<claim>/<task>_<controller>_trial<k>/`, and `OUT/<claim>/README.md` lists the trials
with their outcome and reproduction. What is already done in `OUT` is not redone.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from diagrams.evaluation.claims import (
    DAMAGE_FAILURES,
    HIGH_FRICTION,
    STALL_FAILURES,
    TEAR_FAILURES,
    WIDE_MARGIN_CLAIMS,
    claims_of_records,
    load_protocol,
)
from diagrams.evaluation.spec import BatchError

# The last moment of a trial is shown this long [s] before its recorded end, so that the
# replay's final frame (the limb where the trial stopped) is on screen.
PICTURE_LEAD = 0.02
# Where the picture's camera stands from the hand [m, world, z up]: in front of the garments
# and to the side of the limb's way in, so that the hand, the limb behind it and the opening
# around it are all in view.
CAMERA_OFFSET = (0.7, -0.7, 0.25)
# The window [s] at the end of a trial over which `final_motion` says what the hand did,
# and the shortest step [m] whose direction counts (shorter ones are the IK's round-off).
FINAL_WINDOW = 3.0
REVERSAL_MIN_STEP = 1e-6


def _matching(
    records: Iterable[dict], task: str, controller: str, against, *, friction_sign: float = 1.0
) -> list[dict]:
    """`records` of `task` and `controller` for which `against(record)` holds, by friction
    (ascending, or descending with `friction_sign` -1), then trial index."""
    chosen = [
        record
        for record in records
        if record["task"] == task and record["controller"] == controller and against(record)
    ]
    return sorted(
        chosen,
        key=lambda record: (friction_sign * (record.get("friction") or 0.0), record["trial_index"]),
    )


def _failed(record: dict) -> bool:
    return not record["success"]


def against_the_paper(
    claim_id: str, table1: Sequence[dict], friction: Sequence[dict] | None
) -> dict[str, list[dict]]:
    """Per cell name (`task/controller`), the records of `claim_id`'s cells whose result goes
    against the paper's direction (see the module docstring)."""
    cells: dict[str, list[dict]] = {}

    def add(name: str, records: list[dict]) -> None:
        if records:
            cells[name] = records

    wide = dict(WIDE_MARGIN_CLAIMS)
    if claim_id in wide:
        task = wide[claim_id]
        add(f"{task}/haptic", _matching(table1, task, "haptic", _failed))
        add(f"{task}/linear", _matching(table1, task, "linear", lambda r: r["success"]))
    elif claim_id == "C4":
        add("tube/penalty", _matching(table1, "tube", "penalty", lambda r: r["success"]))
        add("tube/haptic", _matching(table1, "tube", "haptic", _failed))
        add("shorts/penalty", _matching(table1, "shorts", "penalty", _failed))
    elif claim_id == "C5" and friction is not None:
        high = [r for r in friction if r["friction"] is not None and r["friction"] >= HIGH_FRICTION]
        # The claim is about high friction, so the top of the range is its hardest test.
        add(
            "tube/linear",
            _matching(
                high,
                "tube",
                "linear",
                lambda r: r["failure"] not in DAMAGE_FAILURES,
                friction_sign=-1.0,
            ),
        )
        add(
            "tube/haptic",
            _matching(
                high,
                "tube",
                "haptic",
                lambda r: r["failure"] not in STALL_FAILURES,
                friction_sign=-1.0,
            ),
        )
    elif claim_id == "C6":
        for batch in (table1, friction or []):
            for record in batch:
                if record["controller"] == "penalty" and record["failure"] in TEAR_FAILURES:
                    cells.setdefault(f"{record['task']}/penalty", []).append(record)
    return cells


def _picture(replay: Path, picture: Path, fragment: str) -> str | None:
    """`picture` of `replay` opened at `fragment` (`t=...&camera=...`); None, or why there
    is none."""
    chromium = shutil.which("chromium")
    if chromium is None:
        return "no chromium on PATH (apt-get install -y chromium)"
    with tempfile.TemporaryDirectory() as profile:
        completed = subprocess.run(
            [
                chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                f"--user-data-dir={profile}", "--window-size=1000,750",
                "--virtual-time-budget=20000", f"--screenshot={picture}",
                f"file://{replay.resolve()}#{fragment}",
            ],
            capture_output=True,
            timeout=300,
        )  # fmt: skip
    if completed.returncode != 0 or not picture.is_file():
        return f"chromium failed ({completed.returncode})"
    return None


def picture_fragment(record: dict, rows: Sequence[dict], camera: str | None) -> str:
    """The replay fragment of the picture: the record's last simulated time, less
    `PICTURE_LEAD`, and `camera`, or else a camera `CAMERA_OFFSET` from the hand there,
    looking at it."""
    fragment = f"t={max(record['sim_seconds'] - PICTURE_LEAD, 0.0):.3f}"
    if camera:
        return f"{fragment}&{camera}"
    last = rows[-1]
    hand = [float(last[f"hand_{axis}"]) for axis in "xyz"]
    eye = [h + o for h, o in zip(hand, CAMERA_OFFSET, strict=True)]
    return (
        f"{fragment}&camera={','.join(f'{v:.3f}' for v in eye)}"
        f"&target={','.join(f'{v:.3f}' for v in hand)}"
    )


def final_motion(rows: Sequence[dict], seconds: float = FINAL_WINDOW) -> dict | None:
    """What the hand did in the last `seconds` [s] of control, from the trace's `rows`:
    `travelled` [m] (path length), `net` [m] (from the window's first position to its
    last), `reversals` [-] (the fraction of steps whose displacement turns by more than
    120 degrees from the step before) and `hand_force` [F_max] (the leading sensor's mean);
    None for a trial that ended before control began."""
    control = [row for row in rows if row["phase"] == "control"]
    if not control:
        return None
    end = float(control[-1]["time"])
    window = [row for row in control if float(row["time"]) >= end - seconds]
    hand = np.array([[float(row[f"hand_{axis}"]) for axis in "xyz"] for row in window])
    steps = np.diff(hand, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    moving = (lengths[1:] > REVERSAL_MIN_STEP) & (lengths[:-1] > REVERSAL_MIN_STEP)
    turn = np.sum(steps[1:] * steps[:-1], axis=1) / np.maximum(lengths[1:] * lengths[:-1], 1e-30)
    return {
        "travelled": float(lengths.sum()),
        "net": float(np.linalg.norm(hand[-1] - hand[0])),
        "reversals": float(np.mean(moving & (turn < -0.5))) if len(turn) else 0.0,
        "hand_force": float(np.mean([float(row["hand_force"]) for row in window])),
    }


def _earlier_trace(record: dict, out: Path) -> dict | None:
    """The summary of an earlier trace of `record` in `out`; None when there is none."""
    try:
        summary = json.loads((out / "trace.json").read_text())
    except (OSError, ValueError):
        return None
    return summary if summary.get("record", {}).get("key") == record["key"] else None


def trace_trial(record: dict, out: Path, *, picture: bool, camera: str | None) -> dict:
    """Trace `record` into `out` and, with `picture`, record its replay and take the
    picture of its last moment; a summary for the claim's README. Each step already done
    in `out` for the same record (the trace, the replay, the picture at the same fragment)
    is reused, so that an interrupted run resumes and a new camera needs no rerun."""
    from diagrams.evaluation.trace import write_trace

    summary = _earlier_trace(record, out)
    if summary is None:
        from diagrams.evaluation.trace import trace

        result, rows, crossings = trace(record)
        summary = write_trace(out, record, result, rows, crossings)
    with (out / "trace.csv").open(newline="") as file:
        rows = list(csv.DictReader(file))
    entry = {
        "key": record["key"],
        "outcome": "success" if record["success"] else record["failure"],
        "sim_seconds": record["sim_seconds"],
        "reproduced": summary["reproduced"],
        "final_motion": final_motion(rows),
        "picture": None,
    }
    if not picture:
        return entry
    fragment = picture_fragment(record, rows, camera)
    taken = out / "moment.txt"
    if (out / "moment.png").is_file() and taken.is_file() and taken.read_text() == fragment:
        return {**entry, "picture": "moment.png"}
    replay = out / "replay.html"
    if not replay.is_file():
        from pydrake.geometry import StartMeshcat

        from diagrams.evaluation.spec import spec_scenario
        from diagrams.evaluation.trace import record_spec
        from diagrams.trial import run_trial

        run_trial(spec_scenario(record_spec(record)), meshcat=StartMeshcat(), record_path=replay)
    problem = _picture(replay, out / "moment.png", fragment)
    if problem is None:
        taken.write_text(fragment)
    return {**entry, "picture": problem or "moment.png"}


def _readme(claim: dict, entries: dict[str, list[dict]]) -> str:
    lines = [
        f"# {claim['id']}: {claim['claim']}",
        "",
        f"Holds: no. {claim['reason']}",
        "",
        f"The last {FINAL_WINDOW:g} s: the hand's path length and net displacement [m], the "
        "fraction of steps that reverse its direction, and its mean sensed force [F_max].",
        "",
        "| cell | trial | outcome | simulated [s] | rerun reproduces the record | "
        f"last {FINAL_WINDOW:g} s: travelled, net, reversals, force | picture |",
        "|---|---|---|---|---|---|---|",
    ]
    for cell, cell_entries in entries.items():
        for entry in cell_entries:
            motion = entry["final_motion"]
            last = (
                "ended before control"
                if motion is None
                else f"{motion['travelled']:.2f}, {motion['net']:.3f}, "
                f"{motion['reversals']:.2f}, {motion['hand_force']:.3f}"
            )
            lines.append(
                f"| {cell} | `{entry['directory']}` | {entry['outcome']} | "
                f"{entry['sim_seconds']:.2f} | {'yes' if entry['reproduced'] else 'no'} | "
                f"{last} | {entry['picture'] or '-'} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("protocol", help="a protocol directory with table1/ (and friction/)")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--per-cell", type=int, default=3, help="trials traced per cell")
    parser.add_argument("--claims", default="", help="comma-separated claim ids (default: all)")
    parser.add_argument("--no-picture", action="store_true", help="traces only, no replay")
    parser.add_argument(
        "--camera", default=None, help="replay fragment, e.g. camera=1,-1,0.5&target=0,0,-0.4"
    )
    args = parser.parse_args(argv)
    if args.per_cell < 1:
        parser.error("--per-cell must be at least 1")
    try:
        table1, friction = load_protocol(args.protocol)
    except BatchError as error:
        parser.error(str(error))
    wanted = {name.strip() for name in args.claims.split(",") if name.strip()}
    for claim in claims_of_records(table1, friction):
        if claim["holds"] is not False or (wanted and claim["id"] not in wanted):
            continue
        entries: dict[str, list[dict]] = {}
        for cell, records in against_the_paper(claim["id"], table1, friction).items():
            for record in records[: args.per_cell]:
                name = f"{record['task']}_{record['controller']}_trial{record['trial_index']}"
                if record.get("friction") is not None and claim["id"] in ("C5", "C6"):
                    name += f"_friction{record['friction']:g}"
                out = args.out / claim["id"] / name
                entry = trace_trial(record, out, picture=not args.no_picture, camera=args.camera)
                entries.setdefault(cell, []).append({**entry, "directory": name})
                print(json.dumps({"claim": claim["id"], "cell": cell, **entry}), flush=True)
        (args.out / claim["id"]).mkdir(parents=True, exist_ok=True)
        (args.out / claim["id"] / "README.md").write_text(_readme(claim, entries))
    return 0


if __name__ == "__main__":
    sys.exit(main())
