"""Typed scenarios of the dressing tasks, loaded from `diagrams/scenarios.yaml`.

A scenario is everything one trial needs: the task, the controller, the seed from which
every random initial condition is drawn, the limb, the garment (generated or described by
a garment description YAML), the cloth material, F_max, the control parameters and the
trial timing. `load_scenario` reads a named scenario with Drake's `yaml_load_typed` and
applies a YAML override on top of it, the way `--scenario_text` does on the command line.
"""

from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from models.policy import CONTROLLER_POLICIES, SHIPPED_SEEDS, policy_directory
from systems.cloth import ClothParams
from systems.force_binner import DEFAULT_SENSOR_TIME_CONSTANT

SCENARIOS_FILE = Path(__file__).resolve().with_name("scenarios.yaml")
CONTROLLERS = ("haptic", "linear", "penalty")


class ScenarioError(ValueError):
    """A scenario name, override or value that cannot be used."""


@dataclass
class LimbConfig:
    """The limb and how its initial pose is drawn.

    `model` is the name of an SDF file under `models/manipulators/` (without `.sdf`) or a
    path to any SDF/URDF limb made of capsules. `rest_pose` maps joint names to positions
    [rad or m]; joints not named rest at zero. The initial pose adds to the rest pose a
    uniform draw in [-r, r] per joint, with r = `joint_ranges[name]` if given, else
    `revolute_range` [rad] or `prismatic_range` [m] by the joint's type (a free-floating
    sphere counts as prismatic). The draw is clipped to the joint limits.
    The limb's base frame is welded to the world at `base_rpy_deg` [deg] (fixed-axis roll,
    pitch, yaw) and `base_translation` [m]; `position_limits` replaces joint limits
    (`{joint: [lower, upper]}`, e.g. to narrow the shoulder's translation); sensors are
    placed every `sensor_spacing` [m] along the capsules, and `leading_body` names the end
    effector where the limb has several equally deep ones (empty: the deepest body).
    """

    model: str = "sphere"
    base_translation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    base_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    position_limits: dict[str, list[float]] = field(default_factory=dict)
    leading_body: str = ""
    sensor_spacing: float = 0.05
    rest_pose: dict[str, float] = field(default_factory=dict)
    revolute_range: float = 0.0
    prismatic_range: float = 0.0
    joint_ranges: dict[str, float] = field(default_factory=dict)


@dataclass
class GarmentConfig:
    """The garment, where it hangs, what is pinned and which loops the route passes.

    Either `generator` (`tube`, `jacket`, `shorts`, `tshirt`: `models.garments.make_*`,
    with `resolution`) or `description`, the path of a garment description YAML (then the
    garment's own route and pins are used unless `route`/`pinned` are given here).
    The garment is posed from its canonical frame by `rpy_deg` [deg] then `translation`
    [m]; with `random_orientation` a rotation uniform on SO(3) drawn from the seed is
    applied first about the garment's centroid (the tube task).
    `route` and `pinned` are loop or pin-set names; empty means the garment's defaults.
    `resolution` [1/m] is mesh edges per metre (0: the generator's default).
    """

    generator: str = "tube"
    resolution: float = 0.0
    description: str = ""
    translation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    random_orientation: bool = False
    route: list[str] = field(default_factory=list)
    pinned: list[str] = field(default_factory=list)


@dataclass
class ControlConfig:
    """Parameters of the control loop.

    time_step [s]: period of the policy, IK and guide-path updates.
    lookahead [m]: how far ahead of the end effector the leading target runs on the path.
    leading_weight [-]: IK weight of the leading sensor relative to a trailing one (Eq. 4).
    length_scale [m]: one funnel unit of the sphere policy in metres on this limb.
    linear_speed [m/s]: speed of the leading sensor under the `linear` baseline.
    straight_path: the guide path is the fixed straight line through the route's initial
    loop centroids (the tube task) instead of a spline recomputed from the moving cloth.
    start_offset [m]: with `straight_path`, the limb's base is welded this far before the
    first route loop's centroid, on the line through the route's first and last loops.
    exit_offset [m]: the path ends this far beyond the last loop (along its normal).
    advance_radius [m], advance_step [m]: the path's progress point moves on by one step
    per control step while the end effector is within the radius of it.
    """

    time_step: float = 0.01
    lookahead: float = 0.1
    leading_weight: float = 40.0
    length_scale: float = 0.2
    linear_speed: float = 0.2
    straight_path: bool = False
    start_offset: float = 0.0
    exit_offset: float = 0.1
    advance_radius: float = 0.1
    advance_step: float = 0.01


@dataclass
class TimingConfig:
    """Phases of a trial [s]: cloth settling, joint interpolation, then control."""

    settle: float = 2.0
    interpolation: float = 2.0
    control: float = 10.0


@dataclass
class SensorConfig:
    """The haptic sensor model between the binned forces and the policy
    (`systems.force_binner.HapticSensorModel`).

    time_constant [s]: of its first-order low-pass (default: one scan period of a
    capacitive whole-arm skin, see `DEFAULT_SENSOR_TIME_CONSTANT`; 0 = no filter).
    noise [-]: half-width of the uniform noise added to each normalized force component
    (0 = none; the paper author's later code used 0.1), drawn from the scenario's seed.
    """

    time_constant: float = DEFAULT_SENSOR_TIME_CONSTANT
    noise: float = 0.0


@dataclass
class Scenario:
    """One dressing trial: task, controller (`haptic`, `linear`, `penalty`) and seed.

    f_max [N]: the force a sensor may exert on the cloth without tearing it (Eq. 2
    normalizes by it). 0 (the default): the garment's own F_max from the probe test
    (`diagrams.calibrate`, cached); a positive number: an explicit override, recorded as
    such in the trial record. f_max_scale [-]: a factor on that F_max (1: as measured or
    given; a sensitivity study sweeps it, e.g. 0.5 and 2). strain_limit [-]: the cloth
    tears when any edge is stretched beyond `(1 + strain_limit)` times its rest length.
    overforce_ends_trial: a sensed force above F_max ends the trial as `overforce` (else it
    is only recorded; see docs/architecture.md, "Tearing and force limits"). sensor: the
    haptic sensor model.
    policy_seed: which training seed's sphere policy the `haptic` and `penalty` controllers
    use (`models/policies/<name>/seed_<policy_seed>/`). policy: the `<name>` in place of the
    controller's own (`haptic_sphere`, `force_penalty`), e.g. `haptic_sphere_cloth`, the
    policy fine-tuned on the cloth (`training/finetune_on_cloth.py`); empty: the controller's.
    """

    task: str = ""
    controller: str = "haptic"
    seed: int = 0
    policy_seed: int = 0
    policy: str = ""
    limb: LimbConfig = field(default_factory=LimbConfig)
    garment: GarmentConfig = field(default_factory=GarmentConfig)
    cloth: ClothParams = field(default_factory=ClothParams)
    f_max: float = 0.0
    f_max_scale: float = 1.0
    strain_limit: float = 1.0
    overforce_ends_trial: bool = True
    sensor: SensorConfig = field(default_factory=SensorConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)


def known_tasks(scenarios_file: Path = SCENARIOS_FILE) -> list[str]:
    """Names of the scenarios in the file (top-level keys not starting with `_`)."""
    with open(scenarios_file) as f:
        document = yaml.safe_load(f)
    return [name for name in document if not name.startswith("_")]


def load_scenario(
    task: str,
    *,
    controller: str | None = None,
    seed: int | None = None,
    policy_seed: int | None = None,
    scenario_text: str = "",
    scenarios_file: Path = SCENARIOS_FILE,
) -> Scenario:
    """The named scenario, then `scenario_text` (YAML, any subset of fields) on top, then
    `controller`, `seed` and `policy_seed` when given. Raises ScenarioError for an unknown
    task or controller, a policy seed without a trained policy, or an override that does not
    parse."""
    tasks = known_tasks(scenarios_file)
    if task not in tasks:
        raise ScenarioError(f"unknown task {task!r}; known tasks: {', '.join(tasks)}")
    scenario = yaml_load_typed(schema=Scenario, filename=str(scenarios_file), child_name=task)
    if scenario_text.strip():
        try:
            scenario = yaml_load_typed(schema=Scenario, data=scenario_text, defaults=scenario)
        except RuntimeError as error:
            raise ScenarioError(f"bad scenario_text: {error}") from None
    if controller is not None:
        scenario.controller = controller
    if seed is not None:
        scenario.seed = seed
    if policy_seed is not None:
        scenario.policy_seed = policy_seed
    if scenario.controller not in CONTROLLERS:
        raise ScenarioError(
            f"unknown controller {scenario.controller!r}; known: {', '.join(CONTROLLERS)}"
        )
    if not scenario.f_max >= 0:
        raise ScenarioError(
            f"f_max must be 0 (the garment's probe F_max) or a positive override [N], "
            f"got {scenario.f_max}"
        )
    if not (scenario.sensor.time_constant >= 0 and scenario.sensor.noise >= 0):
        raise ScenarioError(
            f"sensor time_constant [s] and noise [-] must be >= 0, got "
            f"{scenario.sensor.time_constant}, {scenario.sensor.noise}"
        )
    if scenario.controller in CONTROLLER_POLICIES:
        name = scenario.policy or CONTROLLER_POLICIES[scenario.controller]
        policy_seed = scenario.policy_seed
        try:
            directory = policy_directory(name, max(policy_seed, 0))
        except ValueError as error:
            raise ScenarioError(f"policy {name!r}: {error}") from None
        if policy_seed < 0 or not directory.is_dir():
            where = f" ({directory} not found)" if policy_seed >= 0 else ""
            raise ScenarioError(
                f"policy_seed {policy_seed}: no trained {name} policy for it{where}; shipped "
                f"seeds: {', '.join(map(str, SHIPPED_SEEDS.get(name, ()))) or 'none'}"
            )
    return scenario


def use_garment_description(scenario: Scenario, path: Path | str) -> None:
    """Put the garment description at `path` into `scenario` with its own route and pins
    (`--garment FILE.yaml` of the command lines)."""
    scenario.garment.description = str(Path(path).resolve())
    scenario.garment.route = []
    scenario.garment.pinned = []
