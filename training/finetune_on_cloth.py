"""Fine-tune the haptic-sphere policy on the cloth.

    python training/finetune_on_cloth.py --task tube             # train (or resume)
    python training/finetune_on_cloth.py --task tube --evaluate  # then sweep and Table I

Starts from the shipped `haptic_sphere` policy (`--policy-seed`), in the frame its
`policy.yaml` names (loaded through `models/policy.py`, trained as
`training/sphere_network.py` trains it), and continues with sb3-contrib TRPO on
`clothnav/Dressing-v0` (`action_mode="leading"`, `observation_mode="funnel"`: the policy's
own input and output, `diagrams/dressing_env.py`). Each episode's cloth friction is drawn
uniformly from the friction sweep's own values (`diagrams/evaluate.py`: 26 values evenly
over [0, 1]): F_max depends on the friction through the garment's probe test, so every
episode uses an F_max the probe protocol measured, and the probes are the ones the sweep
itself needs (computed, or read from the cache, before training starts and outside its
budget). Each episode's trial seed comes from the worker's seed. Two workers
(`SubprocVecEnv`; one worker steps in this process), a progress bar, and after every
iteration a checkpoint in `--work-dir`: running the same command again after a kill
resumes from the last finished iteration (the episodes under way when it was killed are
lost; the budget counts the wall time of every run).

Budget: training stops after the iteration that passes `--budget-minutes` (60) of wall
time, or after `--iterations`. The TRPO settings are the starting policy's own funnel
training settings (its `policy.yaml`), `steps_per_iteration` included, so that the
fine-tune takes the same kind of step as the training it continues.

Writes:
- `models/policies/haptic_sphere_cloth/seed_<policy seed>/` (`--output`): `policy.yaml` (the
  starting policy's, with the fine-tune's provenance under `cloth_finetuning` and the
  start's under `started_from`) and `weights.npz`, the shipped format;
- `results/finetune/learning_curve.csv` and `.png` (`--results`): per iteration the
  timesteps, wall time, episodes finished, mean return and length, and the share of
  successes, tears and time-limit ends.

`--evaluate` then runs, under Table I's protocol (`diagrams/evaluate.py`: its trial counts,
seeds and F_max), the friction sweep of the tube and Table I's four tasks for the haptic
controller with the funnel-trained policy and with the cloth-fine-tuned one (scenario field
`policy`), into `results/finetune/{friction,table1}_{haptic_sphere,haptic_sphere_cloth}/`.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import json
import os
import sys
import time
from pathlib import Path

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from sb3_contrib import TRPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor  # noqa: E402

from diagrams.batch import parse_frictions  # noqa: E402
from diagrams.dressing_env import TEAR_FAILURES, TIME_LIMIT_FAILURES, DressingEnv  # noqa: E402
from diagrams.evaluate import SWEEP_FRICTIONS  # noqa: E402
from models.policy import SpherePolicy, policy_directory  # noqa: E402
from training.train import export_policy, trpo_learner  # noqa: E402

START_POLICY = "haptic_sphere"
OUTPUT_POLICY = "haptic_sphere_cloth"
RESULTS = Path(__file__).resolve().parents[1] / "results" / "finetune"
CHECKPOINT = "checkpoint.zip"
STATE = "state.json"
CURVE_COLUMNS = (
    "iteration",
    "timesteps",
    "wall_seconds",
    "episodes",
    "mean_return",
    "mean_length",
    "success_rate",
    "tear_rate",
    "time_limit_rate",
)


@dataclasses.dataclass
class FinetuneConfig:
    """One fine-tuning run. TRPO settings left None come from the starting policy's
    `policy.yaml` (`training:`), the frictions [-] from the friction sweep's."""

    task: str = "tube"
    scenario_text: str = ""
    policy_seed: int = 0
    seed: int = 0
    workers: int = 2
    iterations: int = 1000
    budget_minutes: float = 60.0
    steps_per_iteration: int | None = None
    frictions: tuple[float, ...] | None = None
    gamma: float | None = None
    gae_lambda: float | None = None
    target_kl: float | None = None
    critic_batch_size: int | None = None
    n_critic_updates: int | None = None
    learning_rate: float | None = None

    def resolved(self, start_metadata: dict) -> FinetuneConfig:
        """A copy with every None filled in (and checked)."""
        training = start_metadata.get("training", {})
        filled = dataclasses.replace(
            self,
            steps_per_iteration=self.steps_per_iteration or int(training["steps_per_iteration"]),
            frictions=tuple(self.frictions or parse_frictions(SWEEP_FRICTIONS)),
            gamma=_or(self.gamma, training["gamma"]),
            gae_lambda=_or(self.gae_lambda, training["gae_lambda"]),
            target_kl=_or(self.target_kl, training["target_kl"]),
            critic_batch_size=int(_or(self.critic_batch_size, training["critic_batch_size"])),
            n_critic_updates=int(_or(self.n_critic_updates, training["n_critic_updates"])),
            learning_rate=_or(self.learning_rate, training["critic_learning_rate"]),
        )
        if not all(friction >= 0 for friction in filled.frictions):
            raise ValueError(f"frictions must be >= 0, got {list(filled.frictions)}")
        if filled.workers < 1 or filled.iterations < 1 or not filled.budget_minutes > 0:
            raise ValueError("workers and iterations must be >= 1, budget_minutes > 0")
        if filled.steps_per_iteration % filled.workers:
            raise ValueError(
                f"steps_per_iteration {filled.steps_per_iteration} must be a multiple of "
                f"workers {filled.workers}"
            )
        # sb3 splits a rollout into critic minibatches of at most the rollout's size.
        filled.critic_batch_size = min(filled.critic_batch_size, filled.steps_per_iteration)
        return filled


def _or(value, default):
    return default if value is None else value


class RandomFriction(gym.Wrapper):
    """Draws each episode's cloth friction [-] uniformly from `frictions` (its own stream,
    seeded with the env's reset seed when one is given) and passes it to `reset` as a
    scenario override."""

    def __init__(self, env: gym.Env, frictions):
        super().__init__(env)
        self._frictions = [float(friction) for friction in frictions]
        self._rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, 0xF71C])
        friction = self._frictions[int(self._rng.integers(len(self._frictions)))]
        options = {**(options or {}), "scenario_text": f"cloth: {{friction: {friction!r}}}"}
        return self.env.reset(seed=seed, options=options)


def _make_env(config: FinetuneConfig) -> gym.Env:
    torch.set_num_threads(1)
    env = DressingEnv(
        task=config.task,
        scenario_text=config.scenario_text,
        action_mode="leading",
        observation_mode="funnel",
    )
    return RandomFriction(env, config.frictions)


class _EnvFactory:
    """A picklable env constructor for SubprocVecEnv."""

    def __init__(self, config: FinetuneConfig):
        self.config = config

    def __call__(self) -> gym.Env:
        return _make_env(self.config)


def prepare_f_max(config: FinetuneConfig) -> None:
    """The probe F_max of the task's garment at every friction of the run, computed or
    read from the cache here, so that the workers find them cached."""
    from diagrams.calibrate import garment_f_max
    from diagrams.scenarios import load_scenario

    for friction in config.frictions:
        scenario = load_scenario(config.task, scenario_text=config.scenario_text)
        scenario.cloth.friction = friction
        garment_f_max(scenario)


def load_start_weights(model: TRPO, directory: Path) -> SpherePolicy:
    """Puts the policy of `directory` (its network and log_std) into `model`'s actor."""
    policy = SpherePolicy.load(directory)
    with np.load(directory / policy.metadata["weights"], allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    actor = model.policy.action_net
    layers = [*actor.hidden, actor.output]
    names = [f"hidden_{index}" for index in range(len(actor.hidden))] + ["output"]
    with torch.no_grad():
        for layer, name in zip(layers, names, strict=True):
            layer.weight.copy_(torch.as_tensor(arrays[f"{name}_weight"]))
            layer.bias.copy_(torch.as_tensor(arrays[f"{name}_bias"]))
        if "log_std" in arrays:
            model.policy.log_std.copy_(torch.as_tensor(arrays["log_std"]))
    return policy


def _vec_env(config: FinetuneConfig):
    factories = [_EnvFactory(config) for _ in range(config.workers)]
    env = DummyVecEnv(factories) if config.workers == 1 else SubprocVecEnv(factories)
    return VecMonitor(env)


def build_model(config: FinetuneConfig, start: SpherePolicy, env) -> TRPO:
    """The TRPO learner with the starting policy's frame and bound, weights not yet set."""
    return trpo_learner(
        config, env, num_envs=config.workers, frame=start.frame, action_bound=start.action_bound
    )


class IterationCallback(BaseCallback):
    """After every iteration (at the next rollout's start, once TRPO has updated): a
    checkpoint, a learning-curve row and the plot; stops at the wall-time budget."""

    def __init__(self, work_dir: Path, results: Path, state: dict, budget_seconds: float):
        super().__init__()
        self._work_dir, self._results = work_dir, results
        self._state = state
        self._budget_seconds = budget_seconds
        self._earlier_seconds = state["wall_seconds"]  # of the runs before a resume
        self._run_start = time.perf_counter()
        self._episodes: list[tuple[float, int, str | None]] = []
        self.stopped = False
        self._rollouts = 0

    def wall_seconds(self) -> float:
        return self._earlier_seconds + time.perf_counter() - self._run_start

    def _on_rollout_start(self) -> None:
        if self._rollouts:
            self.finish_iteration()
        self._rollouts += 1
        self.stopped = self.wall_seconds() >= self._budget_seconds

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done and "episode" in info:
                failure = None if info.get("success") else info.get("failure")
                self._episodes.append((info["episode"]["r"], info["episode"]["l"], failure))
        return not self.stopped

    def finish_iteration(self) -> None:
        """Checkpoint, state and learning-curve row of the iteration just trained."""
        episodes = self._episodes
        self._episodes = []
        failures = [failure for _, _, failure in episodes]
        count = len(episodes)

        def share(selected) -> float:
            return sum(1 for failure in failures if selected(failure)) / count if count else 0.0

        self._state["iteration"] += 1
        self._state["timesteps"] = int(self.model.num_timesteps)
        self._state["wall_seconds"] = round(self.wall_seconds(), 1)
        row = {
            "iteration": self._state["iteration"],
            "timesteps": self._state["timesteps"],
            "wall_seconds": self._state["wall_seconds"],
            "episodes": count,
            "mean_return": float(np.mean([r for r, _, _ in episodes])) if count else "",
            "mean_length": float(np.mean([n for _, n, _ in episodes])) if count else "",
            "success_rate": share(lambda failure: failure is None),
            "tear_rate": share(lambda failure: failure in TEAR_FAILURES),
            "time_limit_rate": share(lambda failure: failure in TIME_LIMIT_FAILURES),
        }
        save_checkpoint(self.model, self._work_dir, self._state)
        append_curve_row(self._results, row)
        plot_learning_curve(self._results)


def save_checkpoint(model: TRPO, work_dir: Path, state: dict) -> None:
    """The model and the run's state, each replaced atomically (a kill leaves the last
    complete pair)."""
    work_dir.mkdir(parents=True, exist_ok=True)
    model.save(work_dir / "checkpoint.partial.zip")
    os.replace(work_dir / "checkpoint.partial.zip", work_dir / CHECKPOINT)
    (work_dir / "state.partial.json").write_text(json.dumps(state))
    os.replace(work_dir / "state.partial.json", work_dir / STATE)


def append_curve_row(results: Path, row: dict) -> None:
    results.mkdir(parents=True, exist_ok=True)
    path = results / "learning_curve.csv"
    new = not path.is_file()
    with open(path, "a", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=CURVE_COLUMNS)
        if new:
            writer.writeheader()
        writer.writerow(row)


def read_curve(results: Path) -> list[dict]:
    path = results / "learning_curve.csv"
    if not path.is_file():
        return []
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def plot_learning_curve(results: Path) -> None:
    """`learning_curve.png`: mean episode return, and the shares of successes, tears and
    time-limit ends, against timesteps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_curve(results)
    steps = [int(row["timesteps"]) for row in rows]
    figure, (returns, outcomes) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    returns.plot(steps, [float(row["mean_return"] or "nan") for row in rows], marker=".")
    returns.set_ylabel("mean episode return")
    for column, label in (
        ("success_rate", "success"),
        ("tear_rate", "tear"),
        ("time_limit_rate", "time limit"),
    ):
        outcomes.plot(steps, [float(row[column]) for row in rows], marker=".", label=label)
    outcomes.set_ylim(-0.05, 1.05)
    outcomes.set_ylabel("share of episodes")
    outcomes.set_xlabel("timesteps")
    outcomes.legend()
    figure.suptitle("haptic_sphere fine-tuned on the cloth (TRPO, Dressing-v0)")
    figure.tight_layout()
    figure.savefig(results / "learning_curve.png", dpi=100)
    plt.close(figure)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def finetune_metadata(
    config: FinetuneConfig, start: SpherePolicy, start_dir: Path, state: dict
) -> dict:
    """`policy.yaml` of the fine-tuned policy: the start's, with this run's provenance."""
    metadata = dict(start.metadata)
    metadata["name"] = OUTPUT_POLICY
    # Measured on or made for the start's weights: kept under `started_from`.
    metadata.pop("funnel_evaluation", None)
    metadata.pop("training", None)
    metadata["started_from"] = {
        "policy": START_POLICY,
        "policy_seed": config.policy_seed,
        "weights_sha256": _sha256(start_dir / start.metadata["weights"]),
        "funnel_training": start.metadata.get("training"),
    }
    metadata["cloth_finetuning"] = {
        "algorithm": "TRPO (sb3-contrib)",
        "environment": "clothnav/Dressing-v0 (action_mode leading, observation_mode funnel)",
        **{
            key: (list(value) if isinstance(value, tuple) else value)
            for key, value in dataclasses.asdict(config).items()
        },
        "iterations_done": state["iteration"],
        "timesteps": state["timesteps"],
        "wall_seconds": state["wall_seconds"],
        "torch_threads": torch.get_num_threads(),
    }
    return metadata


def finetune(
    config: FinetuneConfig,
    output: Path,
    results: Path,
    work_dir: Path,
    progress_bar: bool = True,
) -> dict:
    """Trains (resuming from `work_dir` when it holds a checkpoint) and exports to
    `output`; returns a summary."""
    torch.set_num_threads(1)  # two threads collapse to a fraction of the speed on 2 cores
    start_dir = policy_directory(START_POLICY, config.policy_seed)
    start = SpherePolicy.load(start_dir)
    config = config.resolved(start.metadata)
    state_path = work_dir / STATE
    prepare_f_max(config)
    env = _vec_env(config)
    try:
        if (work_dir / CHECKPOINT).is_file() and state_path.is_file():
            state = json.loads(state_path.read_text())
            model = TRPO.load(work_dir / CHECKPOINT, env=env, device="cpu")
            model.set_logger(Logger(folder=None, output_formats=[]))
            # New episodes after a resume, reproducible from the seed and the iteration.
            model.set_random_seed(config.seed + state["iteration"])
        else:
            state = {"iteration": 0, "timesteps": 0, "wall_seconds": 0.0}
            model = build_model(config, start, env)
            load_start_weights(model, start_dir)
        remaining = config.iterations - state["iteration"]
        callback = IterationCallback(work_dir, results, state, 60.0 * config.budget_minutes)
        if remaining > 0 and state["wall_seconds"] < 60.0 * config.budget_minutes:
            model.learn(
                total_timesteps=remaining * config.steps_per_iteration,
                callback=callback,
                progress_bar=progress_bar,
                reset_num_timesteps=False,
            )
            if not callback.stopped:
                callback.finish_iteration()  # the last iteration has no next rollout
    finally:
        env.close()
    metadata = finetune_metadata(config, start, start_dir, state)
    export_policy(model, output, metadata)
    return {
        "output": str(output),
        "iterations": state["iteration"],
        "timesteps": state["timesteps"],
        "wall_seconds": state["wall_seconds"],
    }


def evaluate_both(
    config: FinetuneConfig,
    results: Path,
    workers: int,
    *,
    trials: dict[str, int] | None = None,
    trial_fn=None,
) -> dict:
    """The friction sweep and Table I of the haptic controller with each policy (the
    module docstring), as `diagrams/evaluate.py` runs them (its tasks, trial counts,
    frictions and batch seed 0; `trials` by `friction`/`table1` replaces the counts);
    their summaries by output directory."""
    from diagrams.batch import make_specs, run_dressing_trial
    from diagrams.evaluate import (
        SWEEP_TASKS,
        SWEEP_TRIALS,
        TABLE1_TASKS,
        TABLE1_TRIALS,
        evaluate,
    )

    counts = {"friction": SWEEP_TRIALS, "table1": TABLE1_TRIALS, **(trials or {})}
    frictions = parse_frictions(SWEEP_FRICTIONS)
    summaries = {}
    for policy in (START_POLICY, OUTPUT_POLICY):
        text = f"policy: {policy}"
        for name, tasks, sweep_frictions in (
            ("friction", SWEEP_TASKS, frictions),
            ("table1", TABLE1_TASKS, [None]),
        ):
            specs = make_specs(
                list(tasks),
                ["haptic"],
                counts[name],
                0,
                sweep_frictions,
                scenario_text=text,
                policy_seeds=(config.policy_seed,),
            )
            out = results / f"{name}_{policy}"
            summaries[str(out)] = evaluate(
                specs,
                out,
                sweep=name == "friction",
                config={"policy": policy, "tasks": list(tasks), "trials": counts[name]},
                trial_fn=trial_fn or run_dressing_trial,
                workers=workers,
                progress=False,
            )
    return summaries


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="tube")
    parser.add_argument("--scenario_text", default="", help="YAML overriding scenario fields")
    parser.add_argument("--policy-seed", type=int, default=0, help="seed of the start policy")
    parser.add_argument("--seed", type=int, default=0, help="TRPO and episode seed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=FinetuneConfig.iterations)
    parser.add_argument("--steps-per-iteration", type=int, default=None)
    parser.add_argument("--budget-minutes", type=float, default=FinetuneConfig.budget_minutes)
    parser.add_argument("--output", type=Path, default=None, help="policy directory")
    parser.add_argument("--results", type=Path, default=RESULTS, help="learning curve, reports")
    parser.add_argument(
        "--work-dir", type=Path, default=None, help="checkpoints (default RESULTS/checkpoint)"
    )
    parser.add_argument("--evaluate", action="store_true", help="then sweep and Table I")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = parser.parse_args(argv)
    from diagrams.scenarios import ScenarioError

    config = FinetuneConfig(
        task=args.task,
        scenario_text=args.scenario_text,
        policy_seed=args.policy_seed,
        seed=args.seed,
        workers=args.workers,
        iterations=args.iterations,
        steps_per_iteration=args.steps_per_iteration,
        budget_minutes=args.budget_minutes,
    )
    output = args.output or policy_directory(OUTPUT_POLICY, args.policy_seed)
    work_dir = args.work_dir or args.results / "checkpoint"
    try:
        DressingEnv(task=config.task, scenario_text=config.scenario_text)  # a clear error early
        summary = finetune(config, output, args.results, work_dir, not args.no_progress)
    except (ScenarioError, ValueError) as error:
        parser.error(str(error))
    if args.evaluate:
        summary["evaluation"] = evaluate_both(config, args.results, args.workers)
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
