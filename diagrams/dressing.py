"""The dressing Diagram of one scenario (paper, section III-B; wiring in ../shared/DESIGN.md).

    HapticIK --joint_positions--> ManipulatorGeometry --capsules--> ClothSimulator
        ^                              |  sensor_positions              | vertex_positions,
        |                              v                                v contact_forces
        +--sensor_velocities-- controller <--haptic_forces-- ContactForceBinner
                                   ^
                                   +--leading_target-- GuidePath <-- cloth, sensors
    TrialMonitor watches sensors, forces, cloth strain and status; the limb is drawn
    through MultibodyPositionToGeometryPose -> SceneGraph (-> MeshcatVisualizer and the
    ClothVisualizer when a Meshcat is given).

`MakeDressingDiagram(scenario, meshcat=None)` returns the diagram and a `DressingHandles`
with its systems, the posed garment and the initial condition drawn from the scenario's
seed. Every random number comes from `np.random.default_rng(scenario.seed)`, drawn in a
fixed order (garment orientation, then joints in the plant's position order).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointIndex
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from diagrams.scenarios import GarmentConfig, LimbConfig, Scenario, ScenarioError
from models.garments import GENERATORS, Garment, GarmentError, load_garment_description
from models.policy import SpherePolicy, policy_directory
from systems.cloth import ClothParams, ClothSimulator
from systems.cloth_visualizer import ClothVisualizer
from systems.force_binner import ContactForceBinner
from systems.guide_path import GuidePath
from systems.haptic_ik import HapticIK
from systems.haptic_policy import HapticSpherePolicy, LinearController
from systems.manipulator import ManipulatorGeometry, add_manipulator, place_sensors
from systems.trial_monitor import TrialMonitor

POLICIES = {"haptic": "haptic_sphere", "penalty": "force_penalty"}


@dataclass
class DressingHandles:
    """The parts of a dressing Diagram that a trial or a test needs to reach.

    `garment`: the posed garment (rest positions in the world [m]); `pinned_indices`;
    `route_loops`: vertex index arrays of the route; `q_rest`, `q_initial` (nq,) [m, rad];
    `initial_condition`: the values drawn from the seed (JSON-able);
    `meshcat_visualizer` and `cloth_visualizer` are None without a Meshcat.
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph
    cloth: ClothSimulator
    geometry: ManipulatorGeometry
    binner: ContactForceBinner
    controller: HapticSpherePolicy | LinearController
    guide_path: GuidePath
    ik: HapticIK
    monitor: TrialMonitor
    garment: Garment
    pinned_indices: np.ndarray
    route_loops: list[np.ndarray]
    q_rest: np.ndarray
    q_initial: np.ndarray
    initial_condition: dict
    cloth_params: ClothParams
    meshcat_visualizer: MeshcatVisualizer | None = None
    cloth_visualizer: ClothVisualizer | None = None


def uniform_rotation(rng: np.random.Generator) -> np.ndarray:
    """A rotation matrix (3, 3) uniform on SO(3): a normalized 4D Gaussian quaternion."""
    w, x, y, z = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def make_garment(config: GarmentConfig, rng: np.random.Generator) -> tuple[Garment, dict]:
    """The scenario's garment posed in the world, and what was drawn for it (JSON-able)."""
    try:
        if config.description:
            garment = load_garment_description(Path(config.description))
        elif config.generator in GENERATORS:
            generator = GENERATORS[config.generator]
            garment = generator(config.resolution) if config.resolution else generator()
        else:
            raise ScenarioError(
                f"unknown garment generator {config.generator!r}; known: "
                f"{', '.join(GENERATORS)} (or give a description YAML)"
            )
        garment = garment.transformed(1.0, config.translation, config.rpy_deg)
        drawn = {}
        if config.random_orientation:
            rotation = uniform_rotation(rng)
            centroid = garment.vertices.mean(axis=0)
            garment.vertices = (garment.vertices - centroid) @ rotation.T + centroid
            drawn["garment_rotation"] = rotation.round(12).tolist()
        if config.route:
            garment.route = list(config.route)
        if config.pinned:
            garment.pinned = list(config.pinned)
        garment.validate()
    except GarmentError as error:
        raise ScenarioError(str(error)) from None
    if len(garment.route) < 1:
        raise ScenarioError(f"garment {garment.name!r} has no route")
    return garment, drawn


def _joints_by_position(plant: MultibodyPlant) -> list:
    joints = [None] * plant.num_positions()
    for index in range(plant.num_joints()):
        joint = plant.get_joint(JointIndex(index))
        for k in range(joint.num_positions()):
            joints[joint.position_start() + k] = joint
    return joints


def draw_initial_pose(
    plant: MultibodyPlant, limb: LimbConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, dict]:
    """`q_rest`, `q_initial` (nq,) [m, rad] and the drawn offsets by joint name: each joint
    uniform in [-r, r] around its rest value (see `LimbConfig`), clipped to its limits."""
    joints = _joints_by_position(plant)
    names = [joint.name() for joint in joints]
    unknown = sorted(set(limb.rest_pose) | set(limb.joint_ranges) - set(names))
    unknown = [name for name in unknown if name not in names]
    if unknown:
        raise ScenarioError(f"limb {limb.model!r} has no joints {unknown}; joints: {names}")
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    q_rest = np.array([limb.rest_pose.get(name, 0.0) for name in names])
    outside = [
        n for n, q, lo, hi in zip(names, q_rest, lower, upper, strict=True) if not lo <= q <= hi
    ]
    if outside:
        raise ScenarioError(f"rest pose outside the joint limits at {outside}")
    offsets = {}
    for joint in joints:
        default = limb.revolute_range if joint.type_name() == "revolute" else limb.prismatic_range
        half_width = limb.joint_ranges.get(joint.name(), default)
        offsets[joint.name()] = float(rng.uniform(-half_width, half_width)) if half_width else 0.0
    q_initial = np.clip(q_rest + np.array([offsets[name] for name in names]), lower, upper)
    return q_rest, q_initial, {"joint_offsets": offsets}


def _limb_base_pose(scenario: Scenario, garment: Garment) -> tuple[RigidTransform, np.ndarray]:
    """Where the limb's base is welded, and for a straight path its fixed points (P, 3) [m]
    (an empty array otherwise)."""
    limb, control = scenario.limb, scenario.control
    rotation = RollPitchYaw(np.deg2rad(limb.base_rpy_deg)).ToRotationMatrix()
    if not control.straight_path:
        return RigidTransform(rotation, np.asarray(limb.base_translation, float)), np.zeros((0, 3))
    first = garment.loop_centroid(garment.route[0])
    last = garment.loop_centroid(garment.route[-1])
    direction = (last - first) / np.linalg.norm(last - first)
    start = first - control.start_offset * direction
    end = last + control.exit_offset * direction
    return RigidTransform(rotation, start), np.array([start, end])


def MakeDressingDiagram(scenario: Scenario, meshcat=None) -> tuple[Diagram, DressingHandles]:
    """Build the dressing Diagram of `scenario`; draw the limb and cloth into `meshcat`
    when one is given (nothing is drawn otherwise). Raises ScenarioError for a scenario
    that cannot be built."""
    rng = np.random.default_rng(scenario.seed)
    garment, drawn = make_garment(scenario.garment, rng)
    cloth_params = dataclasses.replace(scenario.cloth)
    for name, value in garment.material.items():
        if not hasattr(cloth_params, name):
            raise ScenarioError(f"garment material names unknown cloth parameter {name!r}")
        setattr(cloth_params, name, type(getattr(cloth_params, name))(value))
    try:
        cloth_params.validate()
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    control, timing = scenario.control, scenario.timing

    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    plant = MultibodyPlant(time_step=0.0)
    plant.set_name("limb_plant")
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    X_WB, fixed_points = _limb_base_pose(scenario, garment)
    limits = {name: tuple(bounds) for name, bounds in scenario.limb.position_limits.items()}
    try:
        add_manipulator(plant, scenario.limb.model, X_WB, limits)
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    plant.Finalize()
    try:
        sensors = place_sensors(
            plant, scene_graph, scenario.limb.sensor_spacing, scenario.limb.leading_body or None
        )
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    q_rest, q_initial, drawn_pose = draw_initial_pose(plant, scenario.limb, rng)
    drawn.update(drawn_pose)

    num_vertices, num_sensors = garment.num_vertices, len(sensors)
    pinned_indices = garment.pinned_indices()
    route_loops = [garment.loops[name] for name in garment.route]
    control_start = timing.settle + timing.interpolation

    geometry = builder.AddNamedSystem(
        "manipulator_geometry", ManipulatorGeometry(plant, scene_graph, sensors)
    )
    cloth = builder.AddNamedSystem(
        "cloth",
        ClothSimulator(
            garment.vertices, garment.faces, pinned_indices, cloth_params, geometry.num_capsules()
        ),
    )
    binner = builder.AddNamedSystem(
        "force_binner", ContactForceBinner(num_vertices, num_sensors, scenario.f_max)
    )
    if scenario.controller == "linear":
        controller = LinearController(num_sensors, control.linear_speed, control.time_step)
    else:
        policy = SpherePolicy.load(policy_directory(POLICIES[scenario.controller]))
        controller = HapticSpherePolicy(policy, num_sensors, control.length_scale)
    builder.AddNamedSystem(f"{scenario.controller}_controller", controller)
    guide_kwargs = dict(
        time_step=control.time_step,
        control_start_time=control_start,
        exit_offset=control.exit_offset,
        advance_radius=control.advance_radius,
        advance_step=control.advance_step,
        lookahead=control.lookahead,
    )
    if control.straight_path:
        guide = GuidePath(num_vertices, num_sensors, fixed_points=fixed_points, **guide_kwargs)
    else:
        guide = GuidePath(num_vertices, num_sensors, route_loops=route_loops, **guide_kwargs)
    builder.AddNamedSystem("guide_path", guide)
    ik = builder.AddNamedSystem(
        "haptic_ik",
        HapticIK(
            plant,
            sensors,
            q_rest,
            q_initial,
            time_step=control.time_step,
            settle_time=timing.settle,
            interpolation_time=timing.interpolation,
            leading_weight=control.leading_weight,
        ),
    )
    monitor = builder.AddNamedSystem(
        "trial_monitor",
        TrialMonitor(
            num_vertices,
            num_sensors,
            route_loops[-1],
            route_loops[-2] if len(route_loops) > 1 else None,
            control_start_time=control_start,
            control_duration=timing.control,
            strain_limit=scenario.strain_limit,
            force_limit=1.0,
            time_step=control.time_step,
        ),
    )
    to_pose = builder.AddNamedSystem(
        "limb_pose", MultibodyPositionToGeometryPose(plant, input_multibody_state=False)
    )

    connect = builder.Connect
    joint_positions = ik.get_joint_positions_output_port()
    sensor_positions = geometry.get_sensor_positions_output_port()
    vertex_positions = cloth.get_vertex_positions_output_port()
    haptic_forces = binner.get_haptic_forces_output_port()
    leading_target = guide.get_leading_target_output_port()
    connect(joint_positions, geometry.get_joint_positions_input_port())
    connect(joint_positions, to_pose.get_input_port())
    connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
    connect(geometry.get_capsules_output_port(), cloth.get_capsules_input_port())
    connect(vertex_positions, binner.get_vertex_positions_input_port())
    connect(cloth.get_contact_forces_output_port(), binner.get_contact_forces_input_port())
    connect(sensor_positions, binner.get_sensor_positions_input_port())
    connect(vertex_positions, guide.get_vertex_positions_input_port())
    connect(sensor_positions, guide.get_sensor_positions_input_port())
    connect(sensor_positions, controller.get_sensor_positions_input_port())
    connect(leading_target, controller.get_leading_target_input_port())
    if isinstance(controller, HapticSpherePolicy):
        connect(haptic_forces, controller.get_haptic_forces_input_port())
    connect(controller.get_sensor_velocities_output_port(), ik.get_sensor_velocities_input_port())
    connect(sensor_positions, monitor.get_sensor_positions_input_port())
    connect(haptic_forces, monitor.get_haptic_forces_input_port())
    connect(vertex_positions, monitor.get_vertex_positions_input_port())
    connect(cloth.get_max_edge_strain_output_port(), monitor.get_max_edge_strain_input_port())
    connect(cloth.get_cloth_status_output_port(), monitor.get_cloth_status_input_port())

    meshcat_visualizer = cloth_visualizer = None
    if meshcat is not None:
        # A translucent limb shows the haptic sensors along its medial axis.
        params = MeshcatVisualizerParams(
            role=Role.kIllustration,
            prefix="limb",
            enable_alpha_slider=True,
            initial_alpha_slider_value=0.45,
        )
        meshcat_visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
        # The garments hang below the world origin, where the ground grid would cut them.
        meshcat.SetProperty("/Grid", "visible", False)
        low, high = garment.vertices.min(axis=0), garment.vertices.max(axis=0)
        centre = (low + high) / 2.0
        size = float(np.max(high - low))
        meshcat.SetCameraPose(centre + size * np.array([0.9, -1.6, 0.5]), centre)
        cloth_visualizer = builder.AddNamedSystem(
            "cloth_visualizer",
            ClothVisualizer(meshcat, garment.faces, num_sensors, num_vertices=num_vertices),
        )
        connect(vertex_positions, cloth_visualizer.get_vertex_positions_input_port())
        connect(sensor_positions, cloth_visualizer.get_sensor_positions_input_port())
        connect(haptic_forces, cloth_visualizer.get_haptic_forces_input_port())
        connect(leading_target, cloth_visualizer.get_leading_target_input_port())
        connect(guide.get_guide_curve_output_port(), cloth_visualizer.get_guide_curve_input_port())

    diagram = builder.Build()
    diagram.set_name(f"dressing_{scenario.task}_{scenario.controller}")
    handles = DressingHandles(
        plant=plant,
        scene_graph=scene_graph,
        cloth=cloth,
        geometry=geometry,
        binner=binner,
        controller=controller,
        guide_path=guide,
        ik=ik,
        monitor=monitor,
        garment=garment,
        pinned_indices=pinned_indices,
        route_loops=route_loops,
        q_rest=q_rest,
        q_initial=q_initial,
        initial_condition=drawn,
        cloth_params=cloth_params,
        meshcat_visualizer=meshcat_visualizer,
        cloth_visualizer=cloth_visualizer,
    )
    return diagram, handles
