"""The outcome of one dressing trial: success, time to completion, failure cause.

Success (paper, section IV): the end effector passes out through the last loop of the
route, i.e. crosses the loop's plane within one mean loop radius of its centre
(`systems.loop_crossing`). Failures: `torn` (a sensor's normalized force exceeds
`force_limit`, i.e. F_max, or an edge's strain exceeds `strain_limit`), `stalled` (no
success within `control_duration` of control, the hand staying within `stall_distance` of
where it was `stall_window` before the end), `timeout` (any other end of the control time
without success), `unstable` (the cloth simulator reports a blow-up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from systems.guide_path import checked_loop
from systems.loop_crossing import loop_crossing

FAILURES = ("torn", "timeout", "unstable", "stalled")

# Discrete state layout: flags and maxima, the hand at the start of control, at the
# previous update, and at the start of the stall window.
_DECIDED, _SUCCESS, _FAILURE, _TIME, _MAX_FORCE, _STARTED, _MAX_STRAIN = range(7)
_ANCHORED, _EXCURSION = 7, 8
_START, _PREVIOUS, _ANCHOR = slice(9, 12), slice(12, 15), slice(15, 18)
_STATE_SIZE = 18


@dataclass
class TrialOutcome:
    """`decided`: the trial is over; `success`; `failure`: one of FAILURES or None;
    `time_to_completion` [s] from the start of control (success only) or None;
    `max_normalized_force` [-]: largest sensor force / F_max seen during control;
    `max_edge_strain` [-]: largest edge strain seen during control."""

    decided: bool = False
    success: bool = False
    failure: str | None = None
    time_to_completion: float | None = None
    max_normalized_force: float = 0.0
    max_edge_strain: float = 0.0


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
    stretched to twice its rest length); success when the end effector's step since the
    previous update crosses the plane fitted to `last_loop` (vertex indices), oriented
    along the route (from `previous_loop`'s centroid, or the hand's position at the start
    of control when None, toward the last loop), from the near to the far side within one
    mean loop radius of its centre (`loop_crossing`); a crossing further out is no
    success. At the end of control: `stalled` if the end effector stayed within
    `stall_distance` [m] of its position `stall_window` [s] (at most the whole
    control phase) before the end, else
    `timeout`. A torn step is not a success. `monitor` stops a Simulator once decided.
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
        stall_window: float = 2.0,
        stall_distance: float = 0.01,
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
        if not (stall_window > 0 and stall_distance > 0):
            raise ValueError("stall_window and stall_distance must be positive")
        # A control phase shorter than the window is watched whole.
        self._stall_window = min(float(stall_window), self._control_duration)
        self._stall_distance = float(stall_distance)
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
        self._state_index = self.DeclareDiscreteState(_STATE_SIZE)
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
            max_edge_strain=float(state[_MAX_STRAIN]),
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
            state[_PREVIOUS] = hand
        forces = self._haptic_forces_port.Eval(context).reshape(-1, 3)
        force = float(np.linalg.norm(forces, axis=1).max())
        state[_MAX_FORCE] = max(state[_MAX_FORCE], force)
        strain = self._max_edge_strain_port.Eval(context)[0]
        state[_MAX_STRAIN] = max(state[_MAX_STRAIN], strain)
        vertices = self._vertex_positions_port.Eval(context).reshape(-1, 3)
        loop_points = vertices[self._last_loop]
        before = (
            state[_START]
            if self._previous_loop is None
            else vertices[self._previous_loop].mean(axis=0)
        )
        crossing = loop_crossing(
            state[_PREVIOUS], hand, loop_points, loop_points.mean(axis=0) - before
        )
        state[_PREVIOUS] = hand
        if force > self._force_limit or strain > self._strain_limit:
            state[[_DECIDED, _FAILURE]] = [1, 1 + FAILURES.index("torn")]
        elif crossing is not None and crossing.inside:
            state[[_DECIDED, _SUCCESS, _TIME]] = [1, 1, max(elapsed, 0.0)]
        if elapsed >= self._control_duration - self._stall_window - 0.5 * self._time_step:
            if not state[_ANCHORED]:
                state[_ANCHORED] = 1
                state[_ANCHOR] = hand
            excursion = float(np.linalg.norm(hand - state[_ANCHOR]))
            state[_EXCURSION] = max(state[_EXCURSION], excursion)
        if not state[_DECIDED] and elapsed >= self._control_duration - 0.5 * self._time_step:
            stalled = state[_EXCURSION] < self._stall_distance
            cause = "stalled" if stalled else "timeout"
            state[[_DECIDED, _FAILURE]] = [1, 1 + FAILURES.index(cause)]
        discrete_state.set_value(self._state_index, state)
