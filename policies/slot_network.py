"""The learner's networks: a slot-shared scorer over the candidate table, as an SB3 policy.

One small MLP embeds every slot from its own feature row; the valid slots' embeddings are
pooled (mean and max) into a table context; a second MLP scores each slot from its embedding
and the context, and a third gives the "next viewpoint" logit and the value from the context.
Every slot is scored by the same weights, so what is learned about one candidate holds for
all 15 slots (a flat MLP over the table must learn it 15 times).

``SlotSharedDQNPolicy`` puts the same head in SB3's DQN: the slot scores are Q-values, the
"next viewpoint" logit the value of moving on, and actions the mask rules out get a constant
Q-value below any return.

The networks read only ``"candidates"`` and ``"action_mask"`` of the env's Dict observation
and ignore ``"depth"``, so a model saved with the env's own observation space predicts on what
``gym.make("shapegrasp_env:ShapeGrasp-Table-v0")`` returns. Loading needs nothing but this
module being importable: ``MaskablePPO.load(path)`` imports ``policies.slot_network`` by
itself when the project is installed (``pip install -e .``) or on ``sys.path``.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.dqn.policies import DQNPolicy, QNetwork
from torch import nn

TABLE_KEYS = ("candidates", "action_mask")
EMPTY_SLOT_Q = -1.0
"""Q-value of a masked action: below any return (rewards are 0 or 1), constant (no gradient)."""


def table_shape(observation_space: spaces.Dict) -> tuple[int, int]:
    """(K slots, F features) of a ShapeGrasp observation space; ValueError if it is not one."""
    if not isinstance(observation_space, spaces.Dict):
        raise ValueError(f"expected a Dict observation space, got {observation_space}")
    missing = [k for k in TABLE_KEYS if k not in observation_space.spaces]
    if missing:
        raise ValueError(f"the observation space has no {missing}; is it a ShapeGrasp env's?")
    k, f = observation_space["candidates"].shape
    if observation_space["action_mask"].shape != (k + 1,):
        raise ValueError(f"action_mask shape {observation_space['action_mask'].shape} does not "
                         f"fit {k} candidate slots (+ next viewpoint)")
    return int(k), int(f)


class TableExtractor(BaseFeaturesExtractor):
    """The candidate table and the mask, flattened; every other key (depth) is ignored."""

    def __init__(self, observation_space: spaces.Dict) -> None:
        k, f = table_shape(observation_space)
        super().__init__(observation_space, features_dim=k * f + k + 1)
        self.n_slots, self.n_features = k, f

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        table = observations["candidates"].reshape(-1, self.n_slots * self.n_features)
        mask = observations["action_mask"].reshape(-1, self.n_slots + 1).float()
        return th.cat([table.float(), mask], dim=1)


def _mlp(sizes: list[int], activation: type[nn.Module]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), activation()]
    return nn.Sequential(*layers)


class SlotSharedHead(nn.Module):
    """Per-slot logits (K) + the next-viewpoint logit as the actor's latent; the pooled
    context as the critic's latent (SB3's ``mlp_extractor`` interface)."""

    def __init__(self, n_slots: int, n_features: int, hidden: int = 64,
                 activation: type[nn.Module] = nn.Tanh) -> None:
        super().__init__()
        self.n_slots, self.n_features = n_slots, n_features
        self.embed = _mlp([n_features, hidden, hidden], activation)
        context = 2 * hidden + 1  # mean and max of the valid slots' embeddings, valid share
        self.slot_score = nn.Sequential(_mlp([hidden + context, hidden], activation),
                                        nn.Linear(hidden, 1))
        self.next_score = nn.Sequential(_mlp([context, hidden], activation),
                                        nn.Linear(hidden, 1))
        self.critic = _mlp([context, hidden], activation)
        self.latent_dim_pi = n_slots + 1
        self.latent_dim_vf = hidden

    def _split(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        k, f = self.n_slots, self.n_features
        table = features[:, : k * f].reshape(-1, k, f)
        valid = features[:, k * f : k * f + k] > 0.5
        return table, valid

    def _context(self, embedded: th.Tensor, valid: th.Tensor) -> th.Tensor:
        weight = valid.unsqueeze(-1).float()
        count = weight.sum(dim=1)
        mean = (embedded * weight).sum(dim=1) / count.clamp(min=1.0)
        # max over valid slots; a table with none pools to zeros
        masked = embedded.masked_fill(~valid.unsqueeze(-1), -1e4)
        peak = th.where(count > 0, masked.max(dim=1).values, th.zeros_like(mean))
        return th.cat([mean, peak, count / self.n_slots], dim=1)

    def _both(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        table, valid = self._split(features)
        embedded = self.embed(table)
        context = self._context(embedded, valid)
        expanded = context.unsqueeze(1).expand(-1, self.n_slots, -1)
        slot_logits = self.slot_score(th.cat([embedded, expanded], dim=-1)).squeeze(-1)
        logits = th.cat([slot_logits, self.next_score(context)], dim=1)
        return logits, context

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        logits, context = self._both(features)
        return logits, self.critic(context)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self._both(features)[0]

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        table, valid = self._split(features)
        return self.critic(self._context(self.embed(table), valid))


class _SlotTablePolicy:
    """What the PPO and DQN policies over the table share (mixed in before the SB3 policy
    class): the action space checked against the slots, the table extractor by default,
    ``net_arch`` replaced by the slot-shared head of width ``hidden``, and ``hidden`` saved
    with the constructor parameters instead of ``net_arch``."""

    hidden: int

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Discrete,
                 lr_schedule: Any, hidden: int = 64, **kwargs: Any) -> None:
        k, _ = table_shape(observation_space)
        if not isinstance(action_space, spaces.Discrete) or action_space.n != k + 1:
            raise ValueError(f"action space {action_space} does not fit {k} candidate slots")
        kwargs.setdefault("features_extractor_class", TableExtractor)
        kwargs.pop("net_arch", None)
        self.hidden = int(hidden)
        super().__init__(observation_space, action_space, lr_schedule,  # type: ignore[call-arg]
                         net_arch=[], **kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()  # type: ignore[misc]
        data["hidden"] = self.hidden
        data.pop("net_arch", None)
        return data


class SlotSharedPolicy(_SlotTablePolicy, MaskableActorCriticPolicy):
    """MaskablePPO policy whose action logits are the slot-shared head's scores.

    ``net_arch`` is ignored; ``hidden`` (policy_kwargs) sets the width of every layer.
    """

    def _build_mlp_extractor(self) -> None:
        k, f = table_shape(self.observation_space)
        self.mlp_extractor = SlotSharedHead(k, f, self.hidden, self.activation_fn)

    def _build(self, lr_schedule: Any) -> None:
        self._build_mlp_extractor()
        self.action_net = nn.Identity()  # the head's latent already is the K + 1 logits
        self.value_net = nn.Linear(self.mlp_extractor.latent_dim_vf, 1)
        if self.ortho_init:
            self.mlp_extractor.apply(partial(self.init_weights, gain=np.sqrt(2)))
            for head in (self.mlp_extractor.slot_score[-1], self.mlp_extractor.next_score[-1]):
                self.init_weights(head, gain=0.01)
            self.value_net.apply(partial(self.init_weights, gain=1.0))
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1),
                                              **self.optimizer_kwargs)


class SlotSharedQ(nn.Module):
    """Q-values of the K slots and "next viewpoint" from the slot-shared head's scores; the
    actions the mask rules out get ``EMPTY_SLOT_Q``, so the greedy action is always valid."""

    def __init__(self, n_slots: int, n_features: int, hidden: int,
                 activation: type[nn.Module]) -> None:
        super().__init__()
        self.head = SlotSharedHead(n_slots, n_features, hidden, activation)
        self.mask_start = n_slots * n_features

    def forward(self, features: th.Tensor) -> th.Tensor:
        q = self.head.forward_actor(features)
        valid = features[:, self.mask_start:] > 0.5
        return th.where(valid, q, th.full_like(q, EMPTY_SLOT_Q))


class SlotSharedQNetwork(QNetwork):
    """SB3's QNetwork with the slot-shared, masked Q head instead of an MLP."""

    def __init__(self, *args: Any, hidden: int = 64, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        k, f = table_shape(self.observation_space)
        self.q_net = SlotSharedQ(k, f, hidden, self.activation_fn)


class SlotSharedDQNPolicy(_SlotTablePolicy, DQNPolicy):
    """DQN policy over the candidate table: every slot's Q-value from the same small MLP.

    The mask is read from the observation, so plain ``DQN.load(path).predict(obs,
    deterministic=True)`` never picks an empty slot (``deterministic=False`` adds SB3's
    epsilon-greedy random actions, which may). ``net_arch`` is ignored; ``hidden`` sets the
    width of every layer.
    """

    def make_q_net(self) -> QNetwork:
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return SlotSharedQNetwork(**net_args, hidden=self.hidden).to(self.device)
