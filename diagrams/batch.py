"""Batch evaluation of dressing trials: trial specs, a resumable journal and two backends.

A batch is a list of `TrialSpec`s (task, controller, trial index, seed, and for a sweep
the friction or the value of another scenario field). Each
trial's seed is derived from the batch seed, the task and the trial index only, so
the three controllers meet the same drawn initial conditions (a paired comparison) and
a record never depends on the number of workers or the order in which trials finish.

Every finished trial becomes one JSON line in `trials.jsonl`, appended, flushed and
fsync'ed at once; a rerun into the same directory skips the specs already recorded,
so a killed run loses at most the trials that were in flight. A trial that raises is
recorded with failure `error` and its message; one that runs past the wall-clock limit
is killed and recorded with failure `hang`; the batch goes on either way.

Backends: `local` runs worker processes (spawn context) on this machine; `ray` runs
the same trial function as Ray tasks on an existing cluster (`address`) or on a local
one. The trial function is any picklable module-level callable `trial_fn(spec) -> dict`
returning at least `RESULT_FIELDS`; the default runs the real dressing trial.

Each record carries `code`, the fingerprint of the code that ran it
(`diagrams.provenance`), and `commit` where git is at hand. A rerun into a directory whose
records came from other code is refused unless `allow_code_change` is given; the
summary then counts the records of each fingerprint.
"""

from __future__ import annotations

import fcntl
import json
import math
import multiprocessing
import os
import signal
import sys
import time
import traceback
import zlib
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path

import numpy as np
import yaml

from diagrams.provenance import code_fingerprint, git_commit, platform_description
from diagrams.records import as_json

TRIALS_FILE = "trials.jsonl"
# The swept field that TrialSpec.friction carries (its keys predate general sweeps).
FRICTION_FIELD = "cloth.friction"
BACKENDS = ("local", "ray")
# Fields a trial function must return (those of `build.py --json` beyond the spec).
RESULT_FIELDS = (
    "success",
    "time_to_completion",
    "failure",
    "max_normalized_force",
    "sim_seconds",
    "wall_seconds",
)
# Environment that keeps each worker process to one thread (the workers share the cores).
_ONE_THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}


class BatchError(ValueError):
    """A batch that cannot be run as asked (bad argument, busy or corrupt output)."""


@dataclass(frozen=True)
class TrialSpec:
    """One trial of a batch.

    `friction` [-] replaces the scenario's cloth friction when given (the friction
    sweep); None keeps the scenario's own value. `sweep_field`, `sweep_value`: any other
    scenario field (dotted path, e.g. `control.linear_speed`) and the value it takes in
    this trial (a sweep of it). `scenario_text` is a YAML override passed to
    `load_scenario` (e.g. a shorter control phase for quick checks); the swept field is
    applied on top of it.
    `policy_seed` is the training seed of the sphere policy; None for the linear controller,
    which has none.
    """

    task: str
    controller: str
    trial_index: int
    seed: int
    friction: float | None = None
    scenario_text: str = ""
    sweep_field: str = ""
    sweep_value: float | int | bool | str | None = None
    policy_seed: int | None = None

    @property
    def key(self) -> str:
        """Identity of the trial in `trials.jsonl`; a rerun skips specs whose key is there."""
        friction = "scenario" if self.friction is None else repr(self.friction)
        key = (
            f"{self.task}/{self.controller}/friction={friction}"
            f"/trial={self.trial_index}/seed={self.seed}"
        )
        if self.sweep_field:
            key += f"/{self.sweep_field}={self.sweep_value!r}"
        if self.policy_seed is not None:
            key += f"/policy_seed={self.policy_seed}"
        if self.scenario_text:
            key += f"/override={zlib.crc32(self.scenario_text.encode()):08x}"
        return key


def trial_seed(batch_seed: int, task: str, trial_index: int) -> int:
    """The scenario seed of trial `trial_index` of `task` in a batch seeded `batch_seed`.

    Independent of the controller and the friction on purpose: every controller (and
    every friction of a sweep) sees the same initial conditions for the same index.
    """
    if batch_seed < 0 or trial_index < 0:
        raise BatchError(f"seed and trial index must be >= 0, got {batch_seed}, {trial_index}")
    sequence = np.random.SeedSequence([batch_seed, zlib.crc32(task.encode()), trial_index])
    return int(sequence.generate_state(1)[0])


def make_specs(
    tasks: Sequence[str],
    controllers: Sequence[str],
    trials: int,
    seed: int,
    frictions: Sequence[float | None] = (None,),
    scenario_text: str = "",
    sweep_field: str = "",
    sweep_values: Sequence = (None,),
    policy_seeds: Sequence[int] = (0,),
) -> list[TrialSpec]:
    """Every (trial index, task, controller, friction, swept value, policy seed)
    combination, trial index outermost so that a partly finished batch covers all cells
    evenly. The same trial index has the same seed at every friction and swept value (a
    paired sweep) and policy seed; the linear controller, which has no policy, runs once per
    cell."""
    if trials < 1:
        raise BatchError(f"the number of trials must be >= 1, got {trials}")
    if not tasks or not controllers or not frictions or not sweep_values:
        raise BatchError("tasks, controllers and frictions must each name at least one value")
    if not policy_seeds or any(policy_seed < 0 for policy_seed in policy_seeds):
        raise BatchError(f"policy seeds must be >= 0 and at least one, got {list(policy_seeds)}")
    if sweep_field and (sweep_field == FRICTION_FIELD or any(f is not None for f in frictions)):
        raise BatchError(f"sweep {FRICTION_FIELD} through the frictions, not a second field")
    for name, values in (
        ("task", tasks),
        ("controller", controllers),
        ("friction", frictions),
        ("swept value", sweep_values),
        ("policy seed", policy_seeds),
    ):
        if len({repr(value) for value in values}) != len(values):
            raise BatchError(f"repeated {name} in {list(values)}")
    return [
        TrialSpec(
            task,
            controller,
            index,
            trial_seed(seed, task, index),
            friction,
            scenario_text,
            sweep_field,
            value if sweep_field else None,
            policy_seed,
        )
        for index in range(trials)
        for task in tasks
        for controller in controllers
        for friction in frictions
        for value in sweep_values
        for policy_seed in ([None] if controller == "linear" else policy_seeds)
    ]


def parse_sweep(text: str) -> tuple[str, list]:
    """`FIELD=V1,V2,...` or `FIELD=start:stop:count` as the field's dotted path and its
    values (each item read as YAML: numbers, booleans or strings; a range gives floats
    rounded to 6 decimals). Whether the field exists is checked against a scenario
    (`sweep_override` and `load_scenario`)."""
    field_path, separator, values_text = text.partition("=")
    field_path = field_path.strip()
    parts = field_path.split(".")
    if not separator or not field_path or not all(part.isidentifier() for part in parts):
        raise BatchError(
            f"bad sweep {text!r}: give FIELD=V1,V2,... or FIELD=start:stop:count, "
            "e.g. cloth.friction=0:1:26 or control.linear_speed=0.1,0.2"
        )
    if ":" in values_text:
        try:
            start, stop, count = values_text.split(":")
            values = np.linspace(float(start), float(stop), int(count)).tolist()
        except ValueError:
            raise BatchError(f"bad sweep range {values_text!r}: give start:stop:count") from None
        values = [round(value, 6) for value in values]
    else:
        try:
            values = [yaml.safe_load(item) for item in values_text.split(",") if item.strip()]
        except yaml.YAMLError:
            raise BatchError(f"bad sweep values {values_text!r}") from None
    if not values:
        raise BatchError(f"bad sweep {text!r}: no value")
    if any(isinstance(value, dict | list) or value is None for value in values):
        raise BatchError(f"bad sweep {text!r}: each value must be a number, boolean or string")
    return field_path, values


def sweep_override(field_path: str, value) -> str:
    """The YAML override that sets the dotted `field_path` of a scenario to `value`."""
    nested = value
    for part in reversed(field_path.split(".")):
        nested = {part: nested}
    return yaml.safe_dump(nested, default_flow_style=True).strip()


def _deep_merge(base: dict, top: dict) -> dict:
    merged = dict(base)
    for name, value in top.items():
        if isinstance(value, dict) and isinstance(merged.get(name), dict):
            merged[name] = _deep_merge(merged[name], value)
        else:
            merged[name] = value
    return merged


def spec_scenario_text(spec: TrialSpec) -> str:
    """The YAML override of the trial: its `scenario_text` with the swept field on top."""
    if not spec.sweep_field:
        return spec.scenario_text
    base = yaml.safe_load(spec.scenario_text) if spec.scenario_text.strip() else {}
    if not isinstance(base, dict):
        raise BatchError(f"scenario_text is not a YAML mapping: {spec.scenario_text!r}")
    top = yaml.safe_load(sweep_override(spec.sweep_field, spec.sweep_value))
    return yaml.safe_dump(_deep_merge(base, top), default_flow_style=True).strip()


def parse_frictions(text: str) -> list[float]:
    """Friction coefficients [-] from `a,b,c` or `start:stop:count` (inclusive, evenly spaced);
    rounded to 6 decimals so that the values (and the trial keys) print cleanly."""
    try:
        if ":" in text:
            start, stop, count = text.split(":")
            values = np.linspace(float(start), float(stop), int(count)).tolist()
        else:
            values = [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise BatchError(
            f"bad frictions {text!r}: give a list like 0.1,0.2 or start:stop:count like 0:1:26"
        ) from None
    if not values:
        raise BatchError(f"bad frictions {text!r}: no value")
    if any(not math.isfinite(value) or value < 0 for value in values):
        raise BatchError(f"frictions must be finite and >= 0, got {text!r}")
    return [round(value, 6) for value in values]


def spec_scenario(spec: TrialSpec):
    """The scenario of `spec`: its task, controller, seed, override and friction."""
    # Imported here so that worker processes have set their thread limits first.
    from diagrams.scenarios import load_scenario, validate_scenario

    scenario = load_scenario(
        spec.task,
        controller=spec.controller,
        seed=spec.seed,
        policy_seed=spec.policy_seed,
        scenario_text=spec_scenario_text(spec),
    )
    if spec.friction is not None:
        scenario.cloth.friction = spec.friction
        validate_scenario(scenario)
    return scenario


def run_dressing_trial(spec: TrialSpec) -> dict:
    """The real dressing trial of `spec` (the default trial function of a batch)."""
    from diagrams.trial import run_trial

    scenario = spec_scenario(spec)
    result = run_trial(scenario).to_dict()
    if spec.friction is not None and result["friction"] != spec.friction:
        raise BatchError(
            f"the {spec.task} garment's material sets friction {result['friction']}, "
            f"so the sweep's {spec.friction} cannot apply"
        )
    # The trial's message of an `error` outcome is the record's `error`.
    result["error"] = result.pop("message", None) or None
    result.pop("part_seconds", None)
    return result


def spec_fields(spec: TrialSpec) -> dict:
    """The leading fields of a record: which trial it is."""
    return {
        "key": spec.key,
        "task": spec.task,
        "controller": spec.controller,
        "trial_index": spec.trial_index,
        "seed": spec.seed,
        "policy_seed": spec.policy_seed,
        "friction": spec.friction,
        **(
            {"sweep_field": spec.sweep_field, "sweep_value": spec.sweep_value}
            if spec.sweep_field
            else {}
        ),
    }


def failure_record(spec: TrialSpec, failure: str, message: str, wall_seconds: float) -> dict:
    """The record of a trial that produced no result (`error` or `hang`)."""
    return {
        **spec_fields(spec),
        "success": False,
        "time_to_completion": None,
        "failure": failure,
        "max_normalized_force": None,
        "max_edge_strain": None,
        "max_jaw_strain": None,
        "sim_seconds": None,
        "wall_seconds": wall_seconds,
        "initial_condition": None,
        "error": message,
    }


def run_guarded(trial_fn: Callable[[TrialSpec], dict], spec: TrialSpec) -> dict:
    """`trial_fn(spec)` as a record; an exception becomes an `error` record with its message."""
    _limit_threads()
    start = time.perf_counter()
    try:
        result = trial_fn(spec)
        missing = [name for name in RESULT_FIELDS if name not in result]
        if missing:
            raise BatchError(f"trial function returned no {', '.join(missing)}")
        record = spec_fields(spec)
        record.update({name: value for name, value in result.items() if name not in record})
        if result.get("friction") is not None:
            record["friction"] = result["friction"]
        record.setdefault("initial_condition", None)
        record.setdefault("error", None)
        # The form the record has when read back from trials.jsonl (lists, plain numbers).
        return as_json(record)
    except Exception as error:  # any failure of one trial is recorded
        frame = traceback.extract_tb(error.__traceback__)[-1]
        message = (
            f"{type(error).__name__}: {error} "
            f"(at {Path(frame.filename).name}:{frame.lineno} in {frame.name})"
        )
        return failure_record(spec, "error", message, time.perf_counter() - start)


def _limit_threads() -> None:
    """One thread per worker: set before heavy imports, and for torch if already loaded."""
    os.environ.update(_ONE_THREAD_ENV)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


class TrialJournal:
    """`trials.jsonl` of one output directory: the records so far, and appending new ones.

    Holds an exclusive lock on the file while open, so two runs cannot write the same
    directory. A truncated last line (a run killed mid-write) is cut off on opening.
    """

    def __init__(self, out_dir: Path):
        out_dir.mkdir(parents=True, exist_ok=True)
        self.path = out_dir / TRIALS_FILE
        self._file = open(self.path, "a+b")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.close()
            raise BatchError(f"another evaluation is writing {self.path}") from None
        self.records: dict[str, dict] = {}
        self._load()

    def _load(self) -> None:
        self._file.seek(0)
        data = self._file.read()
        complete_end = data.rfind(b"\n") + 1
        if complete_end < len(data):
            print(
                f"{self.path}: dropping a truncated last line ({len(data) - complete_end} bytes)",
                file=sys.stderr,
            )
            self._file.truncate(complete_end)
        for number, line in enumerate(data[:complete_end].splitlines(), start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
                key = record["key"]
            except (json.JSONDecodeError, KeyError, TypeError):
                raise BatchError(f"{self.path}:{number} is not a trial record") from None
            self.records.setdefault(key, record)

    def append(self, record: dict) -> None:
        """Write one record durably before returning."""
        self._file.write((json.dumps(record) + "\n").encode())
        self._file.flush()
        os.fsync(self._file.fileno())
        self.records.setdefault(record["key"], record)

    def close(self) -> None:
        self._file.close()


def run_batch(
    specs: Sequence[TrialSpec],
    out_dir: Path | str,
    *,
    trial_fn: Callable[[TrialSpec], dict] = run_dressing_trial,
    workers: int = 2,
    backend: str = "local",
    address: str | None = None,
    trial_timeout: float = 300.0,
    progress: bool = True,
    allow_code_change: bool = False,
) -> list[dict]:
    """Run the specs not yet recorded in `out_dir/trials.jsonl`; the records of all specs,
    in the order of `specs`.

    workers: processes (local) or Ray tasks in flight (ray). trial_timeout [s]: wall-clock
    limit of one trial. address: Ray cluster address (None: the initialized Ray, else a
    local cluster of `workers` CPUs). allow_code_change: add trials to a directory whose
    records were made by other code (see the module docstring); refused otherwise.
    """
    if backend not in BACKENDS:
        raise BatchError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise BatchError("an address is only used by the ray backend")
    if workers < 1:
        raise BatchError(f"workers must be >= 1, got {workers}")
    if not trial_timeout > 0:
        raise BatchError(f"the trial timeout must be > 0 s, got {trial_timeout}")
    keys = [spec.key for spec in specs]
    if len(set(keys)) != len(keys):
        raise BatchError("the batch repeats a trial spec")
    code, commit, platform = code_fingerprint(), git_commit(), platform_description()
    journal = TrialJournal(Path(out_dir))
    try:
        todo = [spec for spec in specs if spec.key not in journal.records]
        done = [journal.records[key] for key in keys if key in journal.records]
        other_code = sorted({str(record.get("code")) for record in done} - {code})
        if todo and other_code and not allow_code_change:
            raise BatchError(
                f"{journal.path} holds trials made by other code (fingerprint "
                f"{', '.join(other_code)}; this code is {code}): write to a new output "
                "directory, or pass --allow-code-change to add to them"
            )
        bar = _ProgressBar(len(specs), done, enabled=progress)

        def finish(record: dict) -> None:
            record = {**record, "code": code, "commit": commit, "platform": platform}
            journal.append(record)
            bar.update(record)

        if todo:
            if backend == "local":
                _run_local(todo, trial_fn, workers, trial_timeout, finish)
            else:
                _run_ray(todo, trial_fn, workers, trial_timeout, finish, address)
        bar.close()
        return [journal.records[key] for key in keys]
    finally:
        journal.close()


class _ProgressBar:
    """tqdm bar of trials done (with its ETA) and the success rate so far."""

    def __init__(self, total: int, done: Iterable[dict], enabled: bool):
        from tqdm import tqdm

        done = list(done)
        self._successes = sum(bool(record["success"]) for record in done)
        self._count = len(done)
        self._bar = tqdm(
            total=total, initial=self._count, unit="trial", desc="trials", disable=not enabled
        )
        self._show(refresh=True)

    def update(self, record: dict) -> None:
        self._count += 1
        self._successes += bool(record["success"])
        self._show(refresh=False)
        self._bar.update(1)

    def _show(self, refresh: bool) -> None:
        if self._count:
            rate = self._successes / self._count
            self._bar.set_postfix_str(
                f"success {self._successes}/{self._count} ({rate:.0%})", refresh=refresh
            )

    def close(self) -> None:
        self._bar.close()


def _worker_main(connection, trial_fn: Callable[[TrialSpec], dict]) -> None:
    """Worker process: run the specs it receives until it receives None."""
    # Ctrl-C reaches the whole process group; the parent alone handles it (and kills us).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _limit_threads()
    try:
        while (spec := connection.recv()) is not None:
            connection.send(run_guarded(trial_fn, spec))
    except (EOFError, BrokenPipeError):
        pass  # the parent is gone: nobody is left to receive a record


class _LocalWorker:
    """One spawned worker process and the trial it is running."""

    def __init__(self, context, trial_fn):
        self.connection, child_connection = context.Pipe()
        self.process = context.Process(
            target=_worker_main, args=(child_connection, trial_fn), daemon=True
        )
        self.process.start()
        child_connection.close()
        self.spec: TrialSpec | None = None
        self.started = 0.0

    def start(self, spec: TrialSpec) -> None:
        self.spec, self.started = spec, time.perf_counter()
        self.connection.send(spec)

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def handles(self) -> list:
        return [self.connection, self.process.sentinel]

    def collect(self, ready: set, trial_timeout: float) -> dict | None:
        """The record of the running trial, or None while it runs within the limit."""
        if self.connection in ready or self.process.sentinel in ready:
            try:
                return self.connection.recv()
            except (EOFError, OSError):
                self.process.join()
                message = f"worker process died (exit code {self.process.exitcode})"
                return failure_record(self.spec, "error", message, self.elapsed())
        if self.elapsed() >= trial_timeout:
            self.kill()
            message = f"killed after the wall-clock limit of {trial_timeout:g} s"
            return failure_record(self.spec, "hang", message, self.elapsed())
        return None

    def stop(self) -> None:
        try:
            self.connection.send(None)
        except OSError:
            pass
        self.process.join(timeout=5.0)
        self.kill()

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join()
        self.connection.close()


def _run_local(specs, trial_fn, workers, trial_timeout, finish) -> None:
    context = multiprocessing.get_context("spawn")
    pending = deque(specs)
    idle = [_LocalWorker(context, trial_fn) for _ in range(min(workers, len(specs)))]
    busy: list[_LocalWorker] = []
    try:
        while pending or busy:
            while idle and pending:
                worker = idle.pop()
                worker.start(pending.popleft())
                busy.append(worker)
            time_left = min(trial_timeout - worker.elapsed() for worker in busy)
            handles = [handle for worker in busy for handle in worker.handles()]
            ready = set(wait(handles, timeout=max(time_left, 0.0)))
            for worker in list(busy):
                record = worker.collect(ready, trial_timeout)
                if record is None:
                    continue
                busy.remove(worker)
                if worker.process.is_alive():
                    worker.spec = None
                    idle.append(worker)
                else:
                    worker.kill()
                    if pending:
                        idle.append(_LocalWorker(context, trial_fn))
                finish(record)
    finally:
        for worker in idle:
            worker.stop()
        for worker in busy:
            worker.kill()


def _run_ray(specs, trial_fn, workers, trial_timeout, finish, address) -> None:
    try:
        import ray
    except ImportError:
        raise BatchError("the ray backend needs ray: pip install -e '.[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    remote_trial = ray.remote(num_cpus=1, max_retries=0)(run_guarded)
    trial_fn_ref = ray.put(trial_fn)
    pending = deque(specs)
    # Tasks in flight never exceed `workers`, so a task starts when it is submitted.
    in_flight: dict = {}
    try:
        while pending or in_flight:
            while pending and len(in_flight) < workers:
                spec = pending.popleft()
                in_flight[remote_trial.remote(trial_fn_ref, spec)] = (spec, time.perf_counter())
            time_left = min(
                trial_timeout - (time.perf_counter() - t) for _, t in in_flight.values()
            )
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=max(time_left, 0.0))
            for ref in ready:
                spec, started = in_flight.pop(ref)
                try:
                    record = ray.get(ref)
                except ray.exceptions.RayError as error:
                    message = f"ray task failed: {type(error).__name__}: {error}"
                    record = failure_record(spec, "error", message, time.perf_counter() - started)
                finish(record)
            now = time.perf_counter()
            for ref, (spec, started) in list(in_flight.items()):
                if now - started >= trial_timeout:
                    ray.cancel(ref, force=True)
                    del in_flight[ref]
                    message = f"killed after the wall-clock limit of {trial_timeout:g} s"
                    finish(failure_record(spec, "hang", message, now - started))
    finally:
        for ref in in_flight:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()
