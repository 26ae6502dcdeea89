"""The rule that fixes Baseline 2's penalty weight (training/train.py's docstring)."""

from training.penalty_sweep import choose_weight


def row(weight, success, force):
    return {
        "weight": weight,
        "success_rate": success,
        "behind_wall_mean_force": force,
        "force_ratio": force / 0.1,
    }


def test_smallest_weight_that_halves_the_force_and_stays_successful():
    rows = [row(30, 0.96, 0.02), row(1, 0.99, 0.09), row(3, 0.98, 0.05), row(10, 0.97, 0.03)]
    weight, reason = choose_weight(rows, reference_force=0.1)
    assert weight == 3
    assert "smallest" in reason


def test_success_below_the_bar_rules_a_weight_out():
    rows = [row(1, 0.99, 0.09), row(3, 0.90, 0.04), row(10, 0.96, 0.03), row(30, 0.5, 0.0)]
    assert choose_weight(rows, reference_force=0.1)[0] == 10


def test_without_a_halving_weight_the_largest_successful_one_is_taken():
    rows = [row(1, 0.99, 0.09), row(3, 0.97, 0.08), row(10, 0.6, 0.01)]
    weight, reason = choose_weight(rows, reference_force=0.1)
    assert weight == 3
    assert "no weight met both" in reason


def test_no_successful_weight_chooses_none():
    assert choose_weight([row(1, 0.5, 0.0)], reference_force=0.1)[0] is None
