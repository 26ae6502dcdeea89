"""The policy-response study evaluates the shipped policies as the Diagram feeds them."""

import numpy as np
import pytest

from studies.policy_response import FINE_FORCES, along_speeds, first_force, main, study


class _Attractor:
    """A stand-in policy: velocity = offset - force, clipped to norm 1 (funnel units)."""

    action_bound = 1.0

    def act(self, observations):
        velocity = observations[:, :3] + observations[:, 3:]
        norms = np.maximum(np.linalg.norm(velocity, axis=1, keepdims=True), 1.0)
        return velocity / norms


def test_the_speed_is_the_length_scale_times_the_policy_on_funnel_units():
    # 0.05 m at a length scale of 0.2 m is 0.25 funnel units; a force of 0.1 F_max against
    # the motion takes 0.1 off: 0.2 m/s x 0.15.
    speeds = along_speeds(_Attractor(), 0.2, [0.05, 0.05, 1.0], [0.0, 0.1, 0.0])
    np.testing.assert_allclose(speeds, [0.05, 0.03, 0.2])


def test_the_first_force_is_where_the_speed_first_reaches_the_threshold():
    speeds = 0.1 - FINE_FORCES  # [m/s], zero at 0.1 F_max
    assert first_force(speeds, 0.0) == pytest.approx(0.1)
    assert first_force(speeds, -2.0) is None


def test_every_shipped_seed_of_both_policies_is_evaluated_within_its_bound():
    rows = study(["jacket", "shorts"])
    assert {(row["controller"], row["policy_seed"]) for row in rows} == {
        (controller, seed) for controller in ("haptic", "penalty") for seed in (0, 1, 2)
    }
    for row in rows:
        assert row["tasks"] == ["jacket", "shorts"]  # same length scale and lookahead
        speeds = [*row["free_speed"].values(), *row["speed_against_force"].values()]
        assert np.all(np.abs(speeds) <= row["top_speed"] + 1e-12)
        # Nothing pushes a trailing sensor at zero force and zero offset, so it backs off
        # only under some force.
        assert row["trailing_backs_off_at"] is None or row["trailing_backs_off_at"] > 0


def test_the_study_refuses_an_unknown_task(capsys):
    with pytest.raises(SystemExit) as refused:
        main(["--tasks", "sock"])
    assert refused.value.code == 2
    assert "unknown task 'sock'" in capsys.readouterr().err
