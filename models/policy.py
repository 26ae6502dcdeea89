"""The trained haptic-sphere policy as data: ``policy.yaml`` plus plain numpy weights.

A policy directory holds ``policy.yaml`` (architecture, observation layout, action bound, time
step, provenance; see ``training/train.py``) and the weights file it names, an ``.npz`` that
loads with ``allow_pickle=False``. :class:`SpherePolicy` rebuilds the network in numpy; nothing
here imports torch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

FORMAT_VERSION = 1
POLICY_FILE = "policy.yaml"
SHIPPED_POLICIES = ("haptic_sphere", "force_penalty")
_ACTIVATIONS = {"tanh": np.tanh}


class PolicyFormatError(ValueError):
    """A policy directory is missing a file or holds something this loader cannot use."""


def policy_directory(name: str) -> Path:
    """``models/policies/<name>/``, e.g. for ``haptic_sphere`` (proposed) or ``force_penalty``
    (Baseline 2)."""
    if not name or Path(name).name != name:
        raise PolicyFormatError(f"policy name must be a plain directory name, got {name!r}")
    return Path(__file__).resolve().parent / "policies" / name


def clip_velocity(velocities: np.ndarray, bound: float) -> np.ndarray:
    """Velocities (n, 3) [m/s] clipped to the box ``[-bound, bound]^3`` and then to the ball
    ``||v|| <= bound``: the action the funnel applies and the policy returns."""
    boxed = np.clip(velocities, -bound, bound)
    norms = np.linalg.norm(boxed, axis=-1, keepdims=True)
    return boxed * np.minimum(1.0, bound / np.maximum(norms, 1e-12))


def weight_names(num_hidden: int) -> list[str]:
    """Array names in the weights file, in network order (torch ``Linear`` layout, ``(out,
    in)`` weights)."""
    names = []
    for layer in range(num_hidden):
        names += [f"hidden_{layer}_weight", f"hidden_{layer}_bias"]
    return names + ["output_weight", "output_bias"]


class SpherePolicy:
    """The deterministic action of the trained sphere policy, in numpy.

    Attributes:
        action_bound: [m/s], bound on the norm of the returned velocity (funnel units).
        time_step: [s], the funnel step the policy was trained with.
        sphere_radius: [m], the funnel sphere's radius.
        metadata: the whole ``policy.yaml`` as a dict.
    """

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], metadata: dict[str, Any]):
        self._layers = layers
        self._activation = _ACTIVATIONS[metadata["architecture"]["activation"]]
        self.metadata = metadata
        self.action_bound = float(metadata["action_bound"])
        self.time_step = float(metadata["time_step"])
        self.sphere_radius = float(metadata["sphere_radius"])

    @classmethod
    def load(cls, directory: str | Path) -> SpherePolicy:
        """Reads ``directory/policy.yaml`` and its weights; raises :class:`PolicyFormatError`."""
        directory = Path(directory)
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
        try:
            architecture = metadata["architecture"]
            sizes = [
                int(architecture["observation_size"]),
                *[int(size) for size in architecture["hidden_sizes"]],
                int(architecture["action_size"]),
            ]
            activation = architecture["activation"]
            weights_file = directory / metadata["weights"]
            for key in ("action_bound", "time_step", "sphere_radius"):
                float(metadata[key])
        except (KeyError, TypeError, ValueError) as error:
            raise PolicyFormatError(f"{yaml_path}: missing or bad entry {error}") from None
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

        names = weight_names(len(sizes) - 2)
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
                    f"expected {(size_out, size_in)} / {(size_out,)} from {POLICY_FILE}"
                )
            layers.append((weight.astype(np.float64), bias.astype(np.float64)))
        return cls(layers, metadata)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """Velocities (n, 3) [m/s, funnel units] for observations (n, 6) ``[target - x [m],
        normalized force [-]]``, clipped as the funnel clips them (:func:`clip_velocity`)."""
        hidden = np.asarray(observations, dtype=np.float64)
        if hidden.ndim != 2 or hidden.shape[1] != self._layers[0][0].shape[1]:
            raise ValueError(
                f"observations must have shape (n, {self._layers[0][0].shape[1]}), "
                f"got {hidden.shape}"
            )
        for weight, bias in self._layers[:-1]:
            hidden = self._activation(hidden @ weight.T + bias)
        weight, bias = self._layers[-1]
        return clip_velocity(hidden @ weight.T + bias, self.action_bound)
