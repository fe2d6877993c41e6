"""A Paddle model of the shape of PARL's ``examples/MADDPG/simple_model.py`` (the same as
``tests/fixtures/parl/make_parl_reference.py``): actor obs -> 64 -> 64 -> act (ReLU, ReLU,
linear), critic concat(all obs, all act) -> 64 -> 64 -> 1, Xavier-uniform weights, Paddle's
default (zero) biases."""

from __future__ import annotations

import paddle
import paddle.nn as nn
import paddle.nn.functional as F
import parl


def _xavier():
    return paddle.ParamAttr(initializer=paddle.nn.initializer.XavierUniform())


class MAModel(parl.Model):
    def __init__(self, obs_dim: int, act_dim: int, critic_in_dim: int, hidden: int = 64):
        super().__init__()
        self.actor_model = ActorModel(obs_dim, act_dim, hidden)
        self.critic_model = CriticModel(critic_in_dim, hidden)

    def policy(self, obs):
        return self.actor_model(obs)

    def value(self, obs, act):
        return self.critic_model(obs, act)

    def get_actor_params(self):
        return self.actor_model.parameters()

    def get_critic_params(self):
        return self.critic_model.parameters()


class ActorModel(parl.Model):
    def __init__(self, obs_dim: int, act_dim: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim, hidden, weight_attr=_xavier())
        self.fc2 = nn.Linear(hidden, hidden, weight_attr=_xavier())
        self.fc3 = nn.Linear(hidden, act_dim, weight_attr=_xavier())

    def forward(self, obs):
        hid1 = F.relu(self.fc1(obs))
        hid2 = F.relu(self.fc2(hid1))
        return self.fc3(hid2)


class CriticModel(parl.Model):
    def __init__(self, critic_in_dim: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(critic_in_dim, hidden, weight_attr=_xavier())
        self.fc2 = nn.Linear(hidden, hidden, weight_attr=_xavier())
        self.fc3 = nn.Linear(hidden, 1, weight_attr=_xavier())

    def forward(self, obs_n, act_n):
        inputs = paddle.concat(obs_n + act_n, axis=1)
        hid1 = F.relu(self.fc1(inputs))
        hid2 = F.relu(self.fc2(hid1))
        return paddle.squeeze(self.fc3(hid2), axis=1)
