"""Compare two batches' common trials, or hold a protocol's records to the paper's claims.

`python diagrams/report.py FIRST SECOND` prints, per task and controller, how the trials of
SECOND that FIRST also holds reproduce it (successes of each, success flips, outcome label
changes, bit-identical largest sensed forces). `--across-settings` pairs the trials whatever
scenario override each batch ran with, and adds the paired contrasts of both batches and,
per cell, whether the outcomes are robust to the change of setting (docs/PROTOCOL.md, the
cloth solver's criterion (b)).

`python diagrams/report.py DIR --claims` evaluates the paper's six claims on the protocol
directory DIR (its `table1/` and `friction/` batches, `diagrams/evaluation/claims.py`) and
prints them as a markdown table, then F_max's property check on its Table I, then, where
DIR has them, Table I's outcomes and contrasts under the policy seeds of `seeds12/` and
the F_max scales of `f_max_sensitivity/`, each beside Table I's own and followed by the
verdicts of C1-C4 (and Baseline 2's tears) and F_max's property check at each setting,
then the claims as a JSON list, one object per claim.

The library is `diagrams/evaluation/`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from diagrams.evaluation.claims import (
    F_MAX_SENSITIVITY_DIR,
    SEEDS_DIR,
    claims_of_records,
    f_max_property_check,
    f_max_scale_of,
    load_batch,
    load_protocol,
    policy_seed_of,
    setting_claims,
    setting_property_checks,
    setting_rows,
)
from diagrams.evaluation.journal import read_records
from diagrams.evaluation.markdown import (
    claims_markdown,
    contrasts_markdown,
    property_check_markdown,
    replication_markdown,
    robustness_markdown,
    setting_claims_markdown,
    setting_markdown,
    setting_property_check_markdown,
)
from diagrams.evaluation.spec import BatchError
from diagrams.evaluation.stats import replication_counts, trial_identity


def print_claims(protocol_dir: str) -> None:
    """The claims of `protocol_dir`, F_max's property check on its Table I, and Table I's
    outcomes and claims under its other settings as markdown tables, then the claims as
    JSON."""
    table1, friction = load_protocol(protocol_dir)
    claims = claims_of_records(table1, friction)
    print(claims_markdown(claims))
    print(property_check_markdown(f_max_property_check(table1)))
    for batch, setting, setting_of, default in (
        (SEEDS_DIR, "Policy seed", policy_seed_of, 0),
        (F_MAX_SENSITIVITY_DIR, "F_max scale", f_max_scale_of, 1.0),
    ):
        records = load_batch(protocol_dir, batch)
        if records:
            print(setting_markdown(setting_rows(table1, records, setting_of, default), setting))
            claims_here = setting_claims(table1, records, setting_of, default)
            print(setting_claims_markdown(claims_here, setting))
            checks = setting_property_checks(table1, records, setting_of, default)
            print(setting_property_check_markdown(checks, setting))
    print(json.dumps(claims, indent=2))


def print_comparison(first_dir: str, second_dir: str, *, across_settings: bool) -> None:
    """How the batch `second_dir` reproduces `first_dir` (see the module docstring)."""
    first, second = read_records(first_dir), read_records(second_dir)
    cells = replication_counts(first, second, across_settings=across_settings)
    print(replication_markdown(cells))
    if across_settings:
        shared = {trial_identity(record) for record in first} & {
            trial_identity(record) for record in second
        }
        batches = {
            name: [record for record in records if trial_identity(record) in shared]
            for name, records in ((first_dir, first), (second_dir, second))
        }
        print(contrasts_markdown(batches))
        print(robustness_markdown(cells))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first", help="the first batch's directory; with --claims, the protocol's")
    parser.add_argument(
        "second", nargs="?", help="the second batch's directory (not with --claims)"
    )
    parser.add_argument(
        "--across-settings",
        action="store_true",
        help="pair trials whatever scenario override each batch ran with (two settings of "
        "the same trials), and add the paired contrasts of both batches and the solver "
        "robustness of every cell",
    )
    parser.add_argument(
        "--claims",
        action="store_true",
        help="evaluate the paper's claims on the protocol directory FIRST (its table1/ and "
        "friction/ batches): a markdown table, then a JSON list",
    )
    args = parser.parse_args(argv)
    if args.claims and (args.second is not None or args.across_settings):
        parser.error("--claims takes one protocol directory, without SECOND or --across-settings")
    if not args.claims and args.second is None:
        parser.error(
            "comparing batches takes FIRST and SECOND; one protocol directory takes --claims"
        )
    try:
        if args.claims:
            print_claims(args.first)
        else:
            print_comparison(args.first, args.second, across_settings=args.across_settings)
    except BatchError as error:
        parser.error(str(error))
    return 0


if __name__ == "__main__":
    sys.exit(main())
