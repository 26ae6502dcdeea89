"""The outcome of one dressing trial: success, time to completion, failure cause.

Success (paper, section IV): the end effector passes out through the last loop of the
route. Failures: `torn` (a sensor's normalized force exceeds `force_limit`, i.e. F_max,
or an edge's strain exceeds `strain_limit`), `timeout` (no success within
`control_duration` of control), `unstable` (the cloth simulator reports a blow-up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from systems.guide_path import checked_loop, fit_loop_plane

FAILURES = ("torn", "timeout", "unstable")

# Discrete state layout.
_DECIDED, _SUCCESS, _FAILURE, _TIME, _MAX_FORCE, _ENTERED, _STARTED = range(7)
_START = slice(7, 10)


@dataclass
class TrialOutcome:
    """`decided`: the trial is over; `success`; `failure`: one of FAILURES or None;
    `time_to_completion` [s] from the start of control (success only) or None;
    `max_normalized_force` [-]: largest sensor force / F_max seen during control."""

    decided: bool = False
    success: bool = False
    failure: str | None = None
    time_to_completion: float | None = None
    max_normalized_force: float = 0.0


def exit_plane_coordinates(
    point: np.ndarray, loop_points: np.ndarray, direction: np.ndarray
) -> tuple[float, float, float]:
    """Where `point` (3,) [m] lies relative to a loop (n, 3) [m] crossed along `direction`
    (3,): signed distance [m] beyond the loop's fitted plane (positive = past the loop
    along the route), distance [m] from the loop's axis (the plane normal through its
    centroid), and the loop's mean radius [m] in its plane."""
    centroid, normal = fit_loop_plane(loop_points, direction)
    offset = point - centroid
    along = float(offset @ normal)
    lateral = float(np.linalg.norm(offset - along * normal))
    rim = loop_points - centroid
    rim -= np.outer(rim @ normal, normal)
    return along, lateral, float(np.linalg.norm(rim, axis=1).mean())


class TrialMonitor(LeafSystem):
    """Decides the trial from the limb's sensors and the cloth.

    Input ports: `sensor_positions` (3S) [m] (row 0 = end effector), `haptic_forces`
    (3S) [-] (f / F_max), `vertex_positions` (3N) [m], `max_edge_strain` (1) [-],
    `cloth_status` (1) (0 ok, non-zero unstable).
    Output port `trial_outcome`: an AbstractValue holding a `TrialOutcome`.

    Every `time_step` [s] until decided: `unstable` at any time; during control, i.e.
    from `control_start_time` [s] for `control_duration` [s]: `torn` if any sensor's
    force magnitude exceeds `force_limit` [-] (1 = F_max) or `max_edge_strain` exceeds
    `strain_limit` [-] (edge length / rest length - 1; the default 1.0 means an edge
    stretched to twice its rest length); success when the end effector, having been on
    the near side, is more than `exit_margin` [m] beyond the plane fitted to `last_loop`
    (vertex indices), oriented along the route (from `previous_loop`'s centroid, or the
    hand's position at the start of control when None, toward the last loop), and within
    `axis_radius_scale` loop radii of the loop's axis; `timeout` at the end of control.
    A torn step is not a success. `monitor` stops a Simulator once decided.
    """

    def __init__(
        self,
        num_vertices: int,
        num_sensors: int,
        last_loop: np.ndarray,
        previous_loop: np.ndarray | None = None,
        *,
        control_start_time: float = 4.0,
        control_duration: float = 10.0,
        strain_limit: float = 1.0,
        force_limit: float = 1.0,
        exit_margin: float = 0.02,
        axis_radius_scale: float = 1.5,
        time_step: float = 0.01,
    ):
        super().__init__()
        self._last_loop = checked_loop(last_loop, num_vertices, "last_loop")
        self._previous_loop = (
            None
            if previous_loop is None
            else checked_loop(previous_loop, num_vertices, "previous_loop")
        )
        if not (control_duration > 0 and strain_limit > 0 and force_limit > 0 and time_step > 0):
            raise ValueError(
                "control_duration, strain_limit, force_limit, time_step must be positive"
            )
        self._control_start_time = float(control_start_time)
        self._control_duration = float(control_duration)
        self._strain_limit = float(strain_limit)
        self._force_limit = float(force_limit)
        self._exit_margin = float(exit_margin)
        self._axis_radius_scale = float(axis_radius_scale)
        self._time_step = float(time_step)

        self._sensor_positions_port = self.DeclareVectorInputPort(
            name="sensor_positions", size=3 * num_sensors
        )
        self._haptic_forces_port = self.DeclareVectorInputPort(
            name="haptic_forces", size=3 * num_sensors
        )
        self._vertex_positions_port = self.DeclareVectorInputPort(
            name="vertex_positions", size=3 * num_vertices
        )
        self._max_edge_strain_port = self.DeclareVectorInputPort(name="max_edge_strain", size=1)
        self._cloth_status_port = self.DeclareVectorInputPort(name="cloth_status", size=1)
        self._state_index = self.DeclareDiscreteState(10)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._time_step, offset_sec=0.0, update=self._update
        )
        self._trial_outcome_port = self.DeclareAbstractOutputPort(
            "trial_outcome",
            lambda: AbstractValue.Make(TrialOutcome()),
            self._calc_trial_outcome,
            prerequisites_of_calc={self.xd_ticket()},
        )

    def get_sensor_positions_input_port(self):
        return self._sensor_positions_port

    def get_haptic_forces_input_port(self):
        return self._haptic_forces_port

    def get_vertex_positions_input_port(self):
        return self._vertex_positions_port

    def get_max_edge_strain_input_port(self):
        return self._max_edge_strain_port

    def get_cloth_status_input_port(self):
        return self._cloth_status_port

    def get_trial_outcome_output_port(self):
        return self._trial_outcome_port

    def outcome(self, context) -> TrialOutcome:
        """The outcome recorded in this system's `context`."""
        state = context.get_discrete_state(self._state_index).value()
        failure = int(state[_FAILURE])
        return TrialOutcome(
            decided=bool(state[_DECIDED]),
            success=bool(state[_SUCCESS]),
            failure=FAILURES[failure - 1] if failure else None,
            time_to_completion=float(state[_TIME]) if state[_SUCCESS] else None,
            max_normalized_force=float(state[_MAX_FORCE]),
        )

    def monitor(self, root_context) -> EventStatus:
        """For `Simulator.set_monitor`: terminates the simulation once decided."""
        outcome = self.outcome(self.GetMyContextFromRoot(root_context))
        if outcome.decided:
            return EventStatus.ReachedTermination(self, "trial decided")
        return EventStatus.DidNothing()

    def _calc_trial_outcome(self, context, output):
        output.set_value(self.outcome(context))

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state_index).value().copy()
        if state[_DECIDED]:
            return
        time = context.get_time()
        if self._cloth_status_port.Eval(context)[0] != 0:
            state[[_DECIDED, _FAILURE]] = [1, 1 + FAILURES.index("unstable")]
            discrete_state.set_value(self._state_index, state)
            return
        # Half a step of slack: periodic event times carry rounding error.
        elapsed = time - self._control_start_time
        if elapsed < -0.5 * self._time_step:
            return
        hand = self._sensor_positions_port.Eval(context)[:3]
        if not state[_STARTED]:
            state[_STARTED] = 1
            state[_START] = hand
        forces = self._haptic_forces_port.Eval(context).reshape(-1, 3)
        force = float(np.linalg.norm(forces, axis=1).max())
        state[_MAX_FORCE] = max(state[_MAX_FORCE], force)
        strain = self._max_edge_strain_port.Eval(context)[0]
        vertices = self._vertex_positions_port.Eval(context).reshape(-1, 3)
        loop_points = vertices[self._last_loop]
        before = (
            state[_START]
            if self._previous_loop is None
            else vertices[self._previous_loop].mean(axis=0)
        )
        along, lateral, radius = exit_plane_coordinates(
            hand, loop_points, loop_points.mean(axis=0) - before
        )
        if force > self._force_limit or strain > self._strain_limit:
            state[[_DECIDED, _FAILURE]] = [1, 1 + FAILURES.index("torn")]
        elif along > self._exit_margin:
            if state[_ENTERED] and lateral <= self._axis_radius_scale * radius:
                state[[_DECIDED, _SUCCESS, _TIME]] = [1, 1, max(elapsed, 0.0)]
        else:
            state[_ENTERED] = 1
        if not state[_DECIDED] and elapsed >= self._control_duration - 0.5 * self._time_step:
            state[[_DECIDED, _FAILURE]] = [1, 1 + FAILURES.index("timeout")]
        discrete_state.set_value(self._state_index, state)
