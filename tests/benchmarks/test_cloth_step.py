"""The cloth benchmark runs end to end and reports what its docstring promises."""

import json

import pytest

from benchmarks import cloth_step


def test_cloth_step_prints_one_json_line_per_garment(capsys):
    assert cloth_step.main(["--garments", "shorts", "--seconds", "0.05", "--repeats", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1
    dut = json.loads(lines[0])
    assert dut["garment"] == "shorts" and dut["status"] == "ok" and dut["repeats"] == 2
    assert dut["bending_interval"] == 1 and dut["substeps"] == 10
    for backend in ("numba", "numpy"):
        assert dut[f"{backend}_real_time_factor"] >= dut[f"{backend}_median_real_time_factor"] > 0
    ratio = dut["numba_real_time_factor"] / dut["numpy_real_time_factor"]
    assert abs(dut["numba_speedup"] - ratio) < 0.06


def test_cloth_step_rejects_unknown_garments(capsys):
    with pytest.raises(SystemExit) as exit_:
        cloth_step.main(["--garments", "ballgown"])
    assert exit_.value.code == 2
    assert "unknown garments" in capsys.readouterr().err
