"""The sphere policy's mean action in torch, in the frames of ``models/policy.py``.

:class:`SphereActorMean` computes what ``SpherePolicy.act`` computes (the canonical frame, the
sign-averaged outputs, the ball clip), differentiably, so that TRPO trains the function that
is shipped. :class:`SpherePolicyNetwork` is the stable-baselines3 actor-critic that uses it as
the mean of its diagonal Gaussian; the critic is sb3's usual 2 x 32 tanh MLP on the raw
observation.
"""

from __future__ import annotations

from functools import partial

import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from models.policy import DEGENERATE_LENGTH, FRAMES, NETWORK_SIZES

HIDDEN_SIZES = (32, 32)


def _unit_or_zero(vectors: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``models.policy._unit_or_zero``: unit rows and lengths, zero where degenerate."""
    squared = (vectors * vectors).sum(dim=1, keepdim=True)
    defined = squared > DEGENERATE_LENGTH**2
    # The unused branch of torch.where still back-propagates: keep its norm away from zero.
    norms = torch.sqrt(torch.where(defined, squared, torch.ones_like(squared)))
    units = torch.where(defined, vectors / norms, torch.zeros_like(vectors))
    return units, torch.where(defined, norms, torch.zeros_like(norms))[:, 0]


def canonical_frame(observations: torch.Tensor):
    """``models.policy.canonical_frame`` in torch: (n, 3) inputs, (n, 3) ``e1``, ``e2``."""
    offset, force = observations[:, :3], observations[:, 3:]
    offset_unit, offset_norm = _unit_or_zero(offset)
    e1 = torch.where((offset_norm > 0)[:, None], offset_unit, _unit_or_zero(force)[0])
    force_along = (force * e1).sum(dim=1)
    e2, force_across = _unit_or_zero(force - force_along[:, None] * e1)
    inputs = torch.stack([(offset * e1).sum(dim=1), force_along, force_across], dim=1)
    return inputs, e1, e2


class SphereActorMean(torch.nn.Module):
    """Observations (n, 6) -> mean velocities (n, 3) [funnel m/s].

    ``canonical``: ``models.policy.canonical_velocities`` clipped to the ball of
    ``action_bound``; ``world``: the bare MLP, unclipped (the funnel clips the action).
    """

    def __init__(self, frame: str, action_bound: float, hidden_sizes=HIDDEN_SIZES):
        super().__init__()
        if frame not in FRAMES:
            raise ValueError(f"frame must be one of {list(FRAMES)}, got {frame!r}")
        self.frame = frame
        self.action_bound = float(action_bound)
        size_in, size_out = NETWORK_SIZES[frame]
        self.hidden = torch.nn.ModuleList()
        for size in hidden_sizes:
            self.hidden.append(torch.nn.Linear(size_in, size))
            size_in = size
        self.output = torch.nn.Linear(size_in, size_out)

    def network(self, inputs: torch.Tensor) -> torch.Tensor:
        hidden = inputs
        for layer in self.hidden:
            hidden = torch.tanh(layer(hidden))
        return self.output(hidden)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        if self.frame == "world":
            return self.network(observations)
        inputs, e1, e2 = canonical_frame(observations)
        mirrored = inputs * inputs.new_tensor([1.0, 1.0, -1.0])
        n = len(inputs)
        outputs = self.network(torch.cat([inputs, mirrored, inputs.new_zeros((1, 3))]))
        direct, flipped, at_zero = outputs[:n], outputs[n:-1], outputs[-1]
        along_e1 = 0.5 * (direct[:, 0] + flipped[:, 0]) - at_zero[0]
        along_e2 = 0.5 * (direct[:, 1] - flipped[:, 1])
        velocities = along_e1[:, None] * e1 + along_e2[:, None] * e2
        norms = torch.sqrt((velocities * velocities).sum(dim=1, keepdim=True) + 1e-24)
        return velocities * torch.clamp(self.action_bound / norms, max=1.0)

    def arrays(self) -> dict[str, np.ndarray]:
        """Weights under the names of ``models.policy.weight_names`` (``(out, in)``)."""
        arrays = {}
        for index, layer in enumerate(self.hidden):
            arrays[f"hidden_{index}_weight"] = layer.weight.detach().cpu().numpy()
            arrays[f"hidden_{index}_bias"] = layer.bias.detach().cpu().numpy()
        arrays["output_weight"] = self.output.weight.detach().cpu().numpy()
        arrays["output_bias"] = self.output.bias.detach().cpu().numpy()
        return arrays


class SpherePolicyNetwork(ActorCriticPolicy):
    """sb3's actor-critic with :class:`SphereActorMean` as the Gaussian's mean.

    The policy branch of sb3's MLP extractor is empty, so the mean reads the raw observation;
    the value branch is 2 x 32 tanh. Weights start as sb3 starts its own (orthogonal, gain
    sqrt(2) for hidden layers, 0.01 for the action output).
    """

    def __init__(self, *args, frame: str = "canonical", action_bound: float = 1.0, **kwargs):
        self._frame = frame
        self._action_bound = action_bound
        kwargs.setdefault("net_arch", {"pi": [], "vf": list(HIDDEN_SIZES)})
        kwargs.setdefault("activation_fn", torch.nn.Tanh)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        self.action_net = SphereActorMean(self._frame, self._action_bound)
        if self.ortho_init:
            self.action_net.hidden.apply(partial(self.init_weights, gain=np.sqrt(2)))
            self.action_net.output.apply(partial(self.init_weights, gain=0.01))
        self.optimizer = self.optimizer_class(
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )
