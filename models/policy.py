"""The trained haptic-sphere policy as data: ``policy.yaml`` plus plain numpy weights.

A policy directory holds ``policy.yaml`` (frame, architecture, observation layout, action
bound, time step, provenance; see ``training/train.py``) and the weights file it names, an
``.npz`` that loads with ``allow_pickle=False``. :class:`SpherePolicy` rebuilds the network in
numpy; nothing here imports torch. The shipped policies live in
``models/policies/<name>/seed_<k>/``; loading ``models/policies/<name>/`` itself gives seed 0.

Frames (``frame:`` in ``policy.yaml``):

- ``world``: the MLP reads the observation ``[target - x, force]`` (6) as it is and returns
  the velocity (3), clipped to the box and then the ball of the action bound (the funnel's
  clipping).
- ``canonical``: the policy is equivariant under every rotation and reflection by
  construction. From each observation it builds the frame ``e1`` = unit target offset, ``e2`` =
  unit part of the force orthogonal to ``e1``. The MLP reads the observation's three
  coordinates in that frame, ``(offset . e1, force . e1, force . e2)``, and its two outputs are
  the velocity along ``e1`` and ``e2`` (:func:`canonical_velocities`). No velocity leaves the
  plane of offset and force: the funnel is a surface of revolution whose axis lies in that
  plane, so the task is symmetric under the reflection through it. Degenerate cases: a zero
  offset takes ``e1`` along the force (the limit of an offset that shrinks along the force); a
  zero force, or one parallel to the offset, has ``e2 = 0``; zero offset and force give
  ``e1 = e2 = 0``. The velocity is clipped to the ball of the action bound only (a box is not
  rotation invariant).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

FORMAT_VERSION = 2
POLICY_FILE = "policy.yaml"
SHIPPED_POLICIES = ("haptic_sphere", "force_penalty")
# The training seeds shipped per policy (models/policies/<name>/seed_<k>/).
SHIPPED_SEEDS = {"haptic_sphere": (0, 1, 2), "force_penalty": (0, 1, 2)}
SHIPPED = [(name, seed) for name in SHIPPED_POLICIES for seed in SHIPPED_SEEDS[name]]
# The shipped policy of each dressing controller that uses one.
CONTROLLER_POLICIES = {"haptic": "haptic_sphere", "penalty": "force_penalty"}
FRAMES = ("canonical", "world")
# (network inputs, network outputs) per frame.
NETWORK_SIZES = {"canonical": (3, 2), "world": (6, 3)}
# [m] or [-]: a target offset or an orthogonal force part at most this long counts as zero. It
# only decides which frame axis is undefined; equivariance does not depend on it (see above).
DEGENERATE_LENGTH = 1e-9
_ACTIVATIONS = {"tanh": np.tanh}


class PolicyFormatError(ValueError):
    """A policy directory is missing a file or holds something this loader cannot use."""


def policy_directory(name: str, seed: int = 0) -> Path:
    """``models/policies/<name>/seed_<seed>/``, e.g. for ``haptic_sphere`` (proposed) or
    ``force_penalty`` (Baseline 2), trained from TRPO seed ``seed``."""
    if not name or Path(name).name != name:
        raise PolicyFormatError(f"policy name must be a plain directory name, got {name!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise PolicyFormatError(f"policy seed must be a non-negative integer, got {seed!r}")
    return Path(__file__).resolve().parent / "policies" / name / f"seed_{seed}"


def clip_velocity(velocities: np.ndarray, bound: float) -> np.ndarray:
    """Velocities (n, 3) [m/s] clipped to the box ``[-bound, bound]^3`` and then to the ball
    ``||v|| <= bound``: the action the funnel applies and a world-frame policy returns."""
    return clip_to_ball(np.clip(velocities, -bound, bound), bound)


def clip_to_ball(velocities: np.ndarray, bound: float) -> np.ndarray:
    """Velocities (n, 3) [m/s] scaled down to norm ``bound`` where longer."""
    norms = np.linalg.norm(velocities, axis=-1, keepdims=True)
    return velocities * np.minimum(1.0, bound / np.maximum(norms, 1e-12))


def weight_names(num_hidden: int) -> list[str]:
    """Array names in the weights file, in network order (torch ``Linear`` layout, ``(out,
    in)`` weights)."""
    names = []
    for layer in range(num_hidden):
        names += [f"hidden_{layer}_weight", f"hidden_{layer}_bias"]
    return names + ["output_weight", "output_bias"]


def _unit_or_zero(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit rows (zero rows where not longer than ``DEGENERATE_LENGTH``) and their lengths
    (zero there too)."""
    norms = np.linalg.norm(vectors, axis=1, keepdims=True)
    defined = norms > DEGENERATE_LENGTH
    units = np.where(defined, vectors / np.maximum(norms, DEGENERATE_LENGTH), 0.0)
    return units, np.where(defined, norms, 0.0)[:, 0]


def canonical_frame(observations: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frame of each observation (n, 6) ``[target - x, force]`` and its coordinates in it.

    Returns:
        inputs: (n, 3) ``(offset . e1 [m], force . e1 [-], force . e2 [-])``, ``force . e2 >= 0``.
        e1, e2: (n, 3) orthonormal axes, or zero rows where undefined (module docstring).
    """
    offset, force = observations[:, :3], observations[:, 3:]
    offset_unit, offset_norm = _unit_or_zero(offset)
    e1 = np.where((offset_norm > 0)[:, None], offset_unit, _unit_or_zero(force)[0])
    force_along = np.sum(force * e1, axis=1)
    # force . e2 as the length of the orthogonal part: a dot product with e2 would carry
    # e2's rounding error along e1, large where the orthogonal part is small.
    e2, force_across = _unit_or_zero(force - force_along[:, None] * e1)
    inputs = np.stack([np.sum(offset * e1, axis=1), force_along, force_across], axis=1)
    return inputs, e1, e2


def canonical_velocities(
    network: Callable[[np.ndarray], np.ndarray], observations: np.ndarray
) -> np.ndarray:
    """Unclipped velocities (n, 3) of a canonical-frame ``network`` ((k, 3) -> (k, 2)).

    The velocity is ``u1 e1 + u2 e2`` with ``u1 = (N1(c) + N1(c')) / 2 - N1(0)`` and ``u2 =
    (N2(c) - N2(c')) / 2``, where ``c`` are the frame coordinates and ``c'`` the same with
    ``force . e2`` negated. The averages make the velocity independent of the sign chosen for
    ``e2``, so it is continuous where ``e2`` is undefined (``u2`` vanishes there); subtracting
    ``N1(0)`` makes zero offset and zero force give exactly zero velocity, for any weights.
    """
    inputs, e1, e2 = canonical_frame(observations)
    mirrored = inputs * np.array([1.0, 1.0, -1.0])
    outputs = network(np.vstack([inputs, mirrored, np.zeros((1, 3))]))
    direct, flipped, at_zero = outputs[: len(inputs)], outputs[len(inputs) : -1], outputs[-1]
    along_e1 = 0.5 * (direct[:, 0] + flipped[:, 0]) - at_zero[0]
    along_e2 = 0.5 * (direct[:, 1] - flipped[:, 1])
    return along_e1[:, None] * e1 + along_e2[:, None] * e2


class SpherePolicy:
    """The deterministic action of the trained sphere policy, in numpy.

    Attributes:
        frame: ``canonical`` or ``world`` (module docstring).
        action_bound: [m/s], bound on the norm of the returned velocity (funnel units).
        time_step: [s], the funnel step the policy was trained with.
        sphere_radius: [m], the funnel sphere's radius.
        metadata: the whole ``policy.yaml`` as a dict.
    """

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], metadata: dict[str, Any]):
        self._layers = layers
        self._activation = _ACTIVATIONS[metadata["architecture"]["activation"]]
        self.metadata = metadata
        self.frame = metadata["frame"]
        self.action_bound = float(metadata["action_bound"])
        self.time_step = float(metadata["time_step"])
        self.sphere_radius = float(metadata["sphere_radius"])

    @classmethod
    def load(cls, directory: str | Path) -> SpherePolicy:
        """Reads ``directory/policy.yaml`` and its weights (``directory/seed_0/`` where
        ``directory`` holds seeds); raises :class:`PolicyFormatError`."""
        directory = Path(directory)
        if not (directory / POLICY_FILE).is_file() and (directory / "seed_0").is_dir():
            directory = directory / "seed_0"
        yaml_path = directory / POLICY_FILE
        if not yaml_path.is_file():
            raise PolicyFormatError(f"no {POLICY_FILE} in {directory}")
        try:
            metadata = yaml.safe_load(yaml_path.read_text())
        except yaml.YAMLError as error:
            raise PolicyFormatError(f"{yaml_path} is not valid YAML: {error}") from None
        if not isinstance(metadata, dict):
            raise PolicyFormatError(f"{yaml_path} must hold a mapping")
        version = metadata.get("format_version")
        if version != FORMAT_VERSION:
            raise PolicyFormatError(
                f"{yaml_path}: unknown format_version {version!r} (this loader reads "
                f"{FORMAT_VERSION})"
            )
        frame = metadata.get("frame")
        if frame not in FRAMES:
            raise PolicyFormatError(
                f"{yaml_path}: unknown frame {frame!r}, expected one of {list(FRAMES)}"
            )
        try:
            architecture = metadata["architecture"]
            observation_size = int(architecture["observation_size"])
            action_size = int(architecture["action_size"])
            hidden_sizes = [int(size) for size in architecture["hidden_sizes"]]
            activation = architecture["activation"]
            weights_file = directory / metadata["weights"]
            for key in ("action_bound", "time_step", "sphere_radius"):
                float(metadata[key])
        except (KeyError, TypeError, ValueError) as error:
            raise PolicyFormatError(f"{yaml_path}: missing or bad entry {error}") from None
        if (observation_size, action_size) != (6, 3):
            raise PolicyFormatError(
                f"{yaml_path}: observation_size {observation_size} / action_size "
                f"{action_size}, expected 6 / 3"
            )
        if activation not in _ACTIVATIONS:
            raise PolicyFormatError(
                f"{yaml_path}: unknown activation {activation!r}, expected one of "
                f"{sorted(_ACTIVATIONS)}"
            )
        if not weights_file.is_file():
            raise PolicyFormatError(f"weights file {weights_file} not found")
        try:
            with np.load(weights_file, allow_pickle=False) as archive:
                arrays = {name: archive[name] for name in archive.files}
        except (OSError, ValueError) as error:
            raise PolicyFormatError(f"cannot read {weights_file}: {error}") from None

        network_in, network_out = NETWORK_SIZES[frame]
        sizes = [network_in, *hidden_sizes, network_out]
        names = weight_names(len(hidden_sizes))
        missing = [name for name in names if name not in arrays]
        if missing:
            raise PolicyFormatError(f"{weights_file} lacks arrays {missing}")
        layers = []
        for index, (size_in, size_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
            weight_name, bias_name = names[2 * index], names[2 * index + 1]
            weight, bias = arrays[weight_name], arrays[bias_name]
            if weight.shape != (size_out, size_in) or bias.shape != (size_out,):
                raise PolicyFormatError(
                    f"{weights_file}: {weight_name} {weight.shape} / {bias_name} {bias.shape}, "
                    f"expected {(size_out, size_in)} / {(size_out,)} for frame {frame}"
                )
            layers.append((weight.astype(np.float64), bias.astype(np.float64)))
        return cls(layers, metadata)

    def network(self, inputs: np.ndarray) -> np.ndarray:
        """The bare MLP: (k, 3) -> (k, 2) in the canonical frame, (k, 6) -> (k, 3) in world."""
        hidden = inputs
        for weight, bias in self._layers[:-1]:
            hidden = self._activation(hidden @ weight.T + bias)
        weight, bias = self._layers[-1]
        return hidden @ weight.T + bias

    def act(self, observations: np.ndarray) -> np.ndarray:
        """Velocities (n, 3) [m/s, funnel units] for observations (n, 6) ``[target - x [m],
        normalized force [-]]``, with norm at most ``action_bound``."""
        observations = np.asarray(observations, dtype=np.float64)
        if observations.ndim != 2 or observations.shape[1] != 6:
            raise ValueError(f"observations must have shape (n, 6), got {observations.shape}")
        if self.frame == "world":
            return clip_velocity(self.network(observations), self.action_bound)
        return clip_to_ball(canonical_velocities(self.network, observations), self.action_bound)
