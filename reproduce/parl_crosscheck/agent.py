"""PARL 2.2.1's ``examples/MADDPG/simple_agent.py`` (paddle dygraph), ported line for line.

One ``MAAgent`` per agent, each with its own ``parl.utils.ReplayMemory`` (1e5), its own
call counter and its own minibatch index. Differences from the example, all
parameterised with the example's values as defaults: the memory size, the cadence (100)
and the warm-up (``batch_size * 25``) are arguments, so a short test can warm up sooner;
``learn`` returns ``None`` (not ``0.0``) when it does not update, so rounds can be counted;
``predict`` (greedy evaluation, which the driver never runs) is left out.
"""

from __future__ import annotations

import paddle
import parl
from parl.utils import ReplayMemory


class MAAgent(parl.Agent):
    def __init__(
        self,
        algorithm,
        agent_index: int,
        obs_dim_n: list[int],
        act_dim_n: list[int],
        batch_size: int = 1024,
        memory_size: int = int(1e5),
        min_memory_size: int | None = None,
        learn_every: int = 100,
    ):
        assert isinstance(agent_index, int)
        assert isinstance(obs_dim_n, list)
        assert isinstance(act_dim_n, list)
        assert isinstance(batch_size, int)
        self.agent_index = agent_index
        self.obs_dim_n = obs_dim_n
        self.act_dim_n = act_dim_n
        self.batch_size = batch_size
        self.n = len(act_dim_n)
        self.learn_every = learn_every

        self.memory_size = int(memory_size)
        self.min_memory_size = batch_size * 25 if min_memory_size is None else min_memory_size
        self.rpm = ReplayMemory(
            max_size=self.memory_size,
            obs_dim=self.obs_dim_n[agent_index],
            act_dim=self.act_dim_n[agent_index],
        )
        self.global_train_step = 0

        super().__init__(algorithm)

        # Attention: In the beginning, sync target model totally.
        self.alg.sync_target(decay=0)

    def sample(self, obs, use_target_model=False):
        """The noisy Gumbel-softmax action of one observation (``MADDPG.sample``)."""
        obs = paddle.to_tensor(obs.reshape(1, -1), dtype="float32")
        act = self.alg.sample(obs, use_target_model=use_target_model)
        return act.detach().cpu().numpy().flatten()

    def learn(self, agents):
        """Sample a batch, compute target_q and train; ``None`` when it does not update."""
        self.global_train_step += 1

        # only update parameter every 100 steps
        if self.global_train_step % self.learn_every != 0:
            return None

        if self.rpm.size() <= self.min_memory_size:
            return None

        batch_obs_n = []
        batch_act_n = []
        batch_obs_next_n = []

        # sample batch
        rpm_sample_index = self.rpm.make_index(self.batch_size)
        for i in range(self.n):
            batch_obs, batch_act, _, batch_obs_next, _ = agents[i].rpm.sample_batch_by_index(
                rpm_sample_index
            )
            batch_obs_n.append(batch_obs)
            batch_act_n.append(batch_act)
            batch_obs_next_n.append(batch_obs_next)
        _, _, batch_rew, _, batch_isOver = self.rpm.sample_batch_by_index(rpm_sample_index)
        batch_obs_n = [paddle.to_tensor(obs, dtype="float32") for obs in batch_obs_n]
        batch_act_n = [paddle.to_tensor(act, dtype="float32") for act in batch_act_n]
        batch_rew = paddle.to_tensor(batch_rew, dtype="float32")
        batch_isOver = paddle.to_tensor(batch_isOver, dtype="float32")

        # compute target q
        target_act_next_n = []
        batch_obs_next_n = [paddle.to_tensor(obs, dtype="float32") for obs in batch_obs_next_n]
        for i in range(self.n):
            target_act_next = agents[i].alg.sample(batch_obs_next_n[i], use_target_model=True)
            target_act_next = target_act_next.detach()
            target_act_next_n.append(target_act_next)
        target_q_next = self.alg.Q(batch_obs_next_n, target_act_next_n, use_target_model=True)
        target_q = batch_rew + self.alg.gamma * (1.0 - batch_isOver) * target_q_next.detach()

        # learn
        critic_cost = self.alg.learn(batch_obs_n, batch_act_n, target_q)
        return float(critic_cost.cpu().detach().numpy())

    def add_experience(self, obs, act, reward, next_obs, terminal):
        self.rpm.append(obs, act, reward, next_obs, terminal)
