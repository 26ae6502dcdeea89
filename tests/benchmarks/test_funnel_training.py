"""The funnel training benchmark runs end to end and reports what its docstring promises."""

import json

import pytest

from benchmarks import funnel_training


def test_funnel_training_prints_one_json_line_with_the_training_time(capsys):
    argv = ["--single-steps", "200", "--batched-steps", "2000", "--iterations", "1"]
    assert funnel_training.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1
    dut = json.loads(lines[0])
    assert dut["benchmark"] == "funnel_training" and dut["frame"] == "canonical"
    assert dut["batched_env_steps_per_s"] > 0 and dut["single_env_steps_per_s"] > 0
    # One iteration, extrapolated to the paper's 500.
    assert dut["training_cpu_s_500_iterations"] > 0 and dut["training_wall_s_500_iterations"] > 0
    assert dut["wall_over_target"] == pytest.approx(
        dut["training_wall_s_500_iterations"] / dut["target_s"], abs=0.01
    )


def test_funnel_training_rejects_nonpositive_counts(capsys):
    with pytest.raises(SystemExit) as exit_:
        funnel_training.main(["--iterations", "0"])
    assert exit_.value.code == 2
