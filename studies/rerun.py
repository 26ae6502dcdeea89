"""What the studies that rerun one trial record share: its command line, and the check of
the rerun against the record (`diagrams/evaluation/trace.py` finds and compares)."""

from __future__ import annotations

import argparse
from pathlib import Path

from diagrams.evaluation.spec import BatchError


def record_parser(description: str) -> argparse.ArgumentParser:
    """A parser with the record's `--records DIR` and `--key KEY`."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--records", type=Path, required=True, help="a batch's directory")
    parser.add_argument("--key", required=True, help="the trial's key in trials.jsonl")
    return parser


def parsed_record(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict:
    """The record that `args` name; a one-line usage error where there is none."""
    from diagrams.evaluation.trace import TraceError, find_record

    try:
        return find_record(args.records, args.key)
    except (TraceError, BatchError, OSError) as error:
        parser.error(str(error))


def reproduces(record: dict, result: dict) -> bool:
    """Whether a rerun's `result` agrees with `record` in every outcome field."""
    from diagrams.evaluation.trace import agreement

    return not agreement(record, result)
