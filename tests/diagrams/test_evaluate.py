"""Batch evaluation with fake trial functions: files, resumption, failures, backends."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from diagrams.batch import (
    TRIALS_FILE,
    BatchError,
    TrialJournal,
    make_specs,
    parse_frictions,
    parse_sweep,
    run_batch,
    run_guarded,
    spec_fields,
    spec_scenario_text,
    trial_seed,
)
from diagrams.evaluate import evaluate, main
from diagrams.report import SUMMARY_FILE, TABLE_FILE
from tests.diagrams.fake_trials import (
    crashing_trial,
    fake_trial,
    hanging_trial,
    kill_test_specs,
    raising_trial,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
TASKS = ("tube", "jacket")
CONTROLLERS = ("haptic", "linear")


def without_wall_times(records):
    return [{k: v for k, v in record.items() if k != "wall_seconds"} for record in records]


def journal_lines(out_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (out_dir / TRIALS_FILE).read_text().splitlines()]


def test_trial_seeds_pair_controllers_and_differ_between_trials():
    dut = make_specs(TASKS, CONTROLLERS, trials=3, seed=0)
    assert len(dut) == 12 and len({spec.key for spec in dut}) == 12
    seeds: dict[tuple, set] = {}
    for spec in dut:
        seeds.setdefault((spec.task, spec.trial_index), set()).add(spec.seed)
    assert all(len(cell) == 1 for cell in seeds.values())  # the controllers share draws
    assert len(set.union(*seeds.values())) == 6
    assert make_specs(TASKS, CONTROLLERS, trials=3, seed=0) == dut
    assert trial_seed(1, "tube", 0) != trial_seed(0, "tube", 0)
    with pytest.raises(BatchError, match=">= 0"):
        trial_seed(-1, "tube", 0)


def test_policy_seeds_multiply_the_policy_controllers_only():
    dut = make_specs(["tube"], ["haptic", "linear", "penalty"], 2, seed=0, policy_seeds=[0, 2])
    per_trial = [(s.controller, s.policy_seed) for s in dut if s.trial_index == 0]
    assert per_trial == [
        ("haptic", 0),
        ("haptic", 2),
        ("linear", None),
        ("penalty", 0),
        ("penalty", 2),
    ]
    assert len({spec.key for spec in dut}) == len(dut) == 10
    assert all(("policy_seed=" in s.key) == (s.controller != "linear") for s in dut)
    assert [spec_fields(s)["policy_seed"] for s in dut] == [s.policy_seed for s in dut]
    with pytest.raises(BatchError, match="repeated policy seed"):
        make_specs(["tube"], ["haptic"], 1, seed=0, policy_seeds=[1, 1])
    with pytest.raises(BatchError, match="policy seeds"):
        make_specs(["tube"], ["haptic"], 1, seed=0, policy_seeds=[-1])


def test_frictions_parse_lists_and_ranges():
    sweep = parse_frictions("0:1:26")
    assert len(sweep) == 26 and sweep[0] == 0.0 and sweep[-1] == 1.0 and 0.2 in sweep
    assert parse_frictions("0.1, 0.5") == [0.1, 0.5]
    for bad in ("a,b", "0:1", "-0.1", ""):
        with pytest.raises(BatchError, match="friction"):
            parse_frictions(bad)


def test_batch_writes_records_summary_and_table(tmp_path):
    specs = make_specs(TASKS, CONTROLLERS, trials=3, seed=0)
    summary = evaluate(
        specs,
        tmp_path / "two",
        sweep=False,
        config={"seed": 0},
        trial_fn=fake_trial,
        workers=2,
        progress=False,
    )
    records = journal_lines(tmp_path / "two")
    assert sorted(r["key"] for r in records) == sorted(s.key for s in specs)
    assert all(r["friction"] == 0.2 and r["initial_condition"] for r in records)
    on_disk = json.loads((tmp_path / "two" / SUMMARY_FILE).read_text())
    assert on_disk["trials"] == 12 and len(on_disk["cells"]) == 4
    for cell in on_disk["cells"]:
        mine = [
            r for r in records if (r["task"], r["controller"]) == (cell["task"], cell["controller"])
        ]
        assert cell["trials"] == 3
        assert cell["successes"] == sum(r["success"] for r in mine)
    assert summary["cells"] == on_disk["cells"]
    table = (tmp_path / "two" / TABLE_FILE).read_text()
    assert "| Cloth Tube |" in table and "| Jacket |" in table
    assert "100% / 4.43s" in table and "17% / 6.42s" in table  # the paper's figures beside ours
    # One worker, another order of completion: the same records.
    one = run_batch(specs, tmp_path / "one", trial_fn=fake_trial, workers=1, progress=False)
    by_key = {r["key"]: r for r in records}
    assert without_wall_times(one) == without_wall_times([by_key[s.key] for s in specs])


def test_rerun_skips_recorded_trials(tmp_path):
    specs = make_specs(["tube"], CONTROLLERS, trials=2, seed=3)
    first = run_batch(specs, tmp_path, trial_fn=fake_trial, workers=2, progress=False)
    # A rerun would record errors on index 1 if it ran anything.
    second = run_batch(specs, tmp_path, trial_fn=raising_trial, workers=2, progress=False)
    assert second == first
    assert len(journal_lines(tmp_path)) == len(specs)


def test_killed_batch_resumes_without_duplicates_or_losses(tmp_path):
    specs = kill_test_specs()
    driver = subprocess.Popen(
        [sys.executable, str(REPO_ROOT / "tests" / "diagrams" / "fake_trials.py"), str(tmp_path)],
        cwd=REPO_ROOT,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
        start_new_session=True,
    )
    journal = tmp_path / TRIALS_FILE
    deadline = time.monotonic() + 60.0
    try:
        while time.monotonic() < deadline:
            if journal.exists() and journal.read_text().count("\n") >= 3:
                break
            assert driver.poll() is None, "the batch ended before it could be killed"
            time.sleep(0.05)
    finally:
        os.killpg(driver.pid, signal.SIGKILL)
        driver.wait()
    recorded = journal.read_text().count("\n")
    assert 3 <= recorded < len(specs)
    with open(journal, "a") as f:  # as if killed in the middle of writing a record
        f.write('{"key": "tube/haptic/fri')
    records = run_batch(specs, tmp_path, trial_fn=fake_trial, workers=2, progress=False)
    lines = journal_lines(tmp_path)
    assert len(lines) == len(specs)
    assert sorted(r["key"] for r in lines) == sorted(s.key for s in specs)
    fresh = run_batch(specs, tmp_path / "fresh", trial_fn=fake_trial, workers=1, progress=False)
    assert without_wall_times(records) == without_wall_times(fresh)


def test_raising_trial_is_recorded_and_the_batch_finishes(tmp_path):
    specs = make_specs(TASKS, CONTROLLERS, trials=3, seed=0)
    evaluate(
        specs, tmp_path, sweep=False, config={}, trial_fn=raising_trial, workers=2, progress=False
    )
    records = journal_lines(tmp_path)
    assert len(records) == len(specs)
    failed = [r for r in records if r["trial_index"] == 1]
    assert all(r["failure"] == "error" and not r["success"] for r in failed)
    assert all("RuntimeError: cloth exploded in" in r["error"] for r in failed)
    assert "2 x `RuntimeError: cloth exploded in tube" in (tmp_path / TABLE_FILE).read_text()
    assert all(r["error"] is None for r in records if r["trial_index"] != 1)
    assert "1 error" in (tmp_path / TABLE_FILE).read_text()


def test_hanging_trial_is_killed_at_the_limit_and_recorded(tmp_path):
    specs = make_specs(["tube"], CONTROLLERS, trials=3, seed=0)
    start = time.monotonic()
    # The limit leaves room for a spawned worker's imports on a loaded machine, so that only
    # the hanging trial reaches it.
    records = run_batch(
        specs, tmp_path, trial_fn=hanging_trial, workers=2, trial_timeout=6.0, progress=False
    )
    assert time.monotonic() - start < 60.0
    hung = [r for r in records if r["failure"] == "hang"]
    assert [(r["controller"], r["trial_index"]) for r in hung] == [("haptic", 1)]
    assert hung[0]["wall_seconds"] >= 6.0 and "wall-clock limit" in hung[0]["error"]
    assert sum(r["failure"] is None or r["failure"] in ("torn", "timeout") for r in records) == 5


def test_crashed_worker_is_recorded_and_replaced(tmp_path):
    specs = make_specs(["tube"], CONTROLLERS, trials=3, seed=0)
    records = run_batch(specs, tmp_path, trial_fn=crashing_trial, workers=1, progress=False)
    crashed = [r for r in records if r["trial_index"] == 1]
    assert all(r["failure"] == "error" and "exit code 3" in r["error"] for r in crashed)
    assert all(r["error"] is None for r in records if r["trial_index"] != 1)


def test_a_busy_output_directory_is_refused(tmp_path):
    holder = TrialJournal(tmp_path)
    try:
        with pytest.raises(BatchError, match="another evaluation"):
            run_batch(make_specs(["tube"], ["haptic"], 1, 0), tmp_path, trial_fn=fake_trial)
    finally:
        holder.close()


def test_bad_batch_arguments_get_clear_errors(tmp_path):
    specs = make_specs(["tube"], ["haptic"], 1, 0)
    with pytest.raises(BatchError, match="backend"):
        run_batch(specs, tmp_path, trial_fn=fake_trial, backend="slurm")
    with pytest.raises(BatchError, match="workers"):
        run_batch(specs, tmp_path, trial_fn=fake_trial, workers=0)
    with pytest.raises(BatchError, match="repeated controller"):
        make_specs(["tube"], ["haptic", "haptic"], 1, 0)


def test_ray_backend_gives_the_local_records(tmp_path):
    ray = pytest.importorskip("ray")
    specs = make_specs(TASKS, CONTROLLERS, trials=3, seed=5)
    local = run_batch(specs, tmp_path / "local", trial_fn=fake_trial, workers=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = run_batch(
            specs, tmp_path / "ray", trial_fn=fake_trial, backend="ray", workers=2, progress=False
        )
        hung = run_batch(
            make_specs(["tube"], CONTROLLERS, trials=2, seed=0),
            tmp_path / "ray_hang",
            trial_fn=hanging_trial,
            backend="ray",
            workers=2,
            trial_timeout=2.0,
            progress=False,
        )
    finally:
        ray.shutdown()
    assert without_wall_times(remote) == without_wall_times(local)
    assert len(journal_lines(tmp_path / "ray")) == len(specs)
    assert [r["failure"] == "hang" for r in hung] == [False, False, True, False]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--address", "ray://head:10001"], "--address needs --backend ray"),
        (["--frictions", "0:1"], "bad frictions"),
        (["--trials", "0"], "number of trials"),
        (["--backend", "slurm"], "invalid choice"),
        (["--sweep", "linear_speed"], "bad sweep"),
        (["--sweep", "cloth.friction=0.1", "--frictions", "0.2"], "not both"),
        (["--policy-seeds", "0,one"], "bad --policy-seeds"),
    ],
)
def test_cli_rejects_bad_arguments_with_a_message(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--sweep", "control.no_such_field=1,2"], "control.no_such_field is not a scenario"),
        (["--sweep", "control.linear_speed=fast"], "control.linear_speed must be a number"),
        (["--sweep", "control.linear_speed=0,1"], "control.linear_speed = 0.0 is out of range"),
        (["--tasks", "sweater"], "unknown task 'sweater'"),
        (["--controllers", "psychic"], "unknown controller 'psychic'"),
    ],
)
def test_bad_scenario_values_exit_2_with_one_line(argv, message, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]


def test_results_become_plain_json_records_or_errors():
    spec = make_specs(["tube"], ["haptic"], 1, 0)[0]
    result = fake_trial(spec)
    dut = run_guarded(lambda _: {**result, "max_normalized_force": np.float32(0.5)}, spec)
    assert dut["max_normalized_force"] == 0.5 and dut["error"] is None
    assert json.loads(json.dumps(dut)) == dut
    dut = run_guarded(lambda _: {**result, "initial_condition": object()}, spec)
    assert dut["failure"] == "error" and "JSON cannot store" in dut["error"]
    dut = run_guarded(lambda _: {"success": True}, spec)
    assert dut["failure"] == "error" and "returned no time_to_completion" in dut["error"]


def test_sweeps_parse_lists_ranges_and_yaml_values():
    assert parse_sweep("control.linear_speed=0.1, 0.2") == ("control.linear_speed", [0.1, 0.2])
    assert parse_sweep("cloth.friction=0:1:3") == ("cloth.friction", [0.0, 0.5, 1.0])
    assert parse_sweep("f_max_scale=0.5,2") == ("f_max_scale", [0.5, 2])
    assert parse_sweep("cloth.self_collision=true,false") == (
        "cloth.self_collision",
        [True, False],
    )
    for bad in ("friction", "=1,2", "a..b=1", "cloth.friction=", "cloth.friction=0:1"):
        with pytest.raises(BatchError, match="bad sweep"):
            parse_sweep(bad)


def test_a_swept_field_is_its_own_trial_and_lands_in_the_scenario():
    dut = make_specs(
        ["jacket"],
        ["haptic"],
        2,
        seed=0,
        scenario_text="timing: {control: 3.0}\ncontrol: {lookahead: 0.2}",
        sweep_field="control.linear_speed",
        sweep_values=[0.1, 0.4],
    )
    assert len({spec.key for spec in dut}) == 4
    assert len({spec.seed for spec in dut}) == 2, "every value meets the same draws"
    from diagrams.scenarios import load_scenario

    scenario = load_scenario("jacket", scenario_text=spec_scenario_text(dut[1]))
    assert scenario.control.linear_speed == 0.4
    assert scenario.control.lookahead == 0.2 and scenario.timing.control == 3.0
    scaled = make_specs(["jacket"], ["haptic"], 1, 0, sweep_field="f_max_scale", sweep_values=[2])
    assert load_scenario("jacket", scenario_text=spec_scenario_text(scaled[0])).f_max_scale == 2
    with pytest.raises(BatchError, match="frictions"):
        make_specs(["tube"], ["haptic"], 1, 0, sweep_field="cloth.friction", sweep_values=[0.1])


def test_a_sweep_resumes_and_reports(tmp_path):
    specs = make_specs(
        ["tube"], ["haptic"], 2, seed=0, sweep_field="timing.control", sweep_values=[5.0, 10.0]
    )
    first = evaluate(
        specs[:2], tmp_path, sweep=True, config={}, trial_fn=fake_trial, progress=False
    )
    assert first["trials"] == 2
    summary = evaluate(specs, tmp_path, sweep=True, config={}, trial_fn=fake_trial, progress=False)
    assert summary["trials"] == 4 and len(journal_lines(tmp_path)) == 4
    assert [cell["sweep_value"] for cell in summary["cells"]] == [5.0, 10.0]
