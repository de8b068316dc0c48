"""The learning core against independent oracles: PPO's update, GAE, the semi-MDP discounts of
the CSO trainer and the navigation protocol's verdict.

Every expected value is written here, by hand (the numbers in the comments) or by a formula
written in this file (never the module's own functions or constants):

* PPO: a tiny agent (a linear categorical actor and a linear critic, float64), a hand-made
  rollout of 6 steps whose stored log-probabilities put the probability ratios inside the clip
  range, between eps and 2 eps and beyond 2 eps, one epoch of one minibatch, and plain SGD with
  lr = 1, so that the parameters move by exactly minus the gradient. The expected loss is the
  paper's formula (Schulman et al. 2017) written out below; autograd differentiates *that*.
* GAE: a 4-step semi-MDP episode computed by hand.
* The trainer: a scripted env and a fake agent whose critic is a known function of the map.
* The protocol: hand-made episode rows of two scripted controllers.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch
from torch import nn

from cso_tutorial.cso.ppo import PPOConfig, RolloutBuffer, compute_gae, ppo_update
from cso_tutorial.cso.train import run_training_episode, value_episode
from cso_tutorial.evaluation.nav_protocol import scripted_rows

DT = torch.float64

# ----------------------------------------------------------------------------------------------
# GAE on a hand-made semi-MDP episode


def test_gae_semi_mdp_with_a_done_and_a_bootstrap_matches_the_hand_computation():
    """gamma_step = 0.5, decisions of k = 1, 2, 1, 3 local steps -> discounts 0.5, 0.25, 0.5,
    0.125; lambda = 0.5; the episode ends with step 1; the last step bootstraps next_value = 8.

        delta_3 = 4 + 0.125 * 8 - 2           =  3
        delta_2 = 0 + 0.5 * V_3 - V_2 = 1 - 4  = -3
        delta_1 = 2 + 0 (done) - 1             =  1
        delta_0 = 1 + 0.5 * V_1 - 2            = -0.5
        A_3 = 3
        A_2 = -3 + 0.5 * 0.5 * 3               = -2.25
        A_1 = 1 (done: nothing from A_2)
        A_0 = -0.5 + 0.5 * 0.5 * 1             = -0.25
        returns = A + V                         = 1.75, 2, 1.75, 5
    """
    gamma_step = 0.5
    discounts = torch.tensor([[gamma_step**k] for k in (1, 2, 1, 3)])
    rewards = torch.tensor([[1.0], [2.0], [0.0], [4.0]])
    values = torch.tensor([[2.0], [1.0], [4.0], [2.0]])
    dones = torch.tensor([[0.0], [1.0], [0.0], [0.0]])
    adv, ret = compute_gae(rewards, values, dones, torch.tensor([8.0]), discounts, 0.5)
    assert adv[:, 0].tolist() == pytest.approx([-0.25, 1.0, -2.25, 3.0], abs=1e-6)
    assert ret[:, 0].tolist() == pytest.approx([1.75, 2.0, 1.75, 5.0], abs=1e-6)


def test_gae_ignores_next_value_when_the_last_step_ends_the_episode():
    """Same episode with dones = 0, 0, 0, 1: delta_3 = 4 - 2 = 2 (no bootstrap of 8),
    delta_2 = -3, delta_1 = 2 + 0.25 * 4 - 1 = 2, delta_0 = -0.5;
    A_3 = 2, A_2 = -3 + 0.25 * 2 = -2.5, A_1 = 2 + 0.125 * -2.5 = 1.6875,
    A_0 = -0.5 + 0.25 * 1.6875 = -0.078125."""
    discounts = torch.tensor([[0.5], [0.25], [0.5], [0.125]])
    rewards = torch.tensor([[1.0], [2.0], [0.0], [4.0]])
    values = torch.tensor([[2.0], [1.0], [4.0], [2.0]])
    dones = torch.tensor([[0.0], [0.0], [0.0], [1.0]])
    adv, _ = compute_gae(rewards, values, dones, torch.tensor([8.0]), discounts, 0.5)
    assert adv[:, 0].tolist() == pytest.approx([-0.078125, 1.6875, -2.5, 2.0], abs=1e-6)


def test_gae_with_a_scalar_gamma_and_lambda_one_is_the_discounted_return_minus_value():
    """lambda = 1, gamma = 0.5, no done, next_value = 8: the return of step t is the discounted
    reward sum plus gamma^(T - t) * 8; R_3 = 4 + 4 = 8, R_2 = 0 + 0.5 * 8 = 4,
    R_1 = 2 + 0.5 * 4 = 4, R_0 = 1 + 0.5 * 4 = 3."""
    rewards = torch.tensor([[1.0], [2.0], [0.0], [4.0]])
    values = torch.tensor([[2.0], [1.0], [4.0], [2.0]])
    dones = torch.zeros(4, 1)
    _, ret = compute_gae(rewards, values, dones, torch.tensor([8.0]), 0.5, 1.0)
    assert ret[:, 0].tolist() == pytest.approx([3.0, 4.0, 4.0, 8.0], abs=1e-6)


# ----------------------------------------------------------------------------------------------
# The CSO trainer's semi-MDP discounts and truncation bootstrap


class _Dist:
    """Always action 0 with log-probability -0.5."""

    def sample(self, generator=None):
        return torch.tensor([0])

    def log_prob(self, action):
        return torch.full((len(action),), -0.5)


class _FakeCsoAgent:
    """A critic that is a known function of the map: V(map) = 0.5 x (number of 1 cells)."""

    def distribution(self, obs):
        return _Dist()

    def get_value(self, obs):
        return 0.5 * obs["map"].float().sum(dim=(1, 2, 3))


class _ScriptedEnv:
    """Decision ``i`` pays ``reward`` after ``k`` local steps; the observation after ``i``
    decisions has ``i + 1`` cells set in its map (so V = 0.5 (i + 1) under the fake critic)."""

    def __init__(self, script):
        self.script = script  # (reward, k, terminated, truncated) per decision

    def _obs(self, i):
        m = np.zeros((6, 2, 2), dtype=np.uint8)
        m.reshape(-1)[: i + 1] = 1
        return {"map": m, "action_mask": np.array([True, True])}

    def reset(self, seed=None, options=None):
        self.i = 0
        return self._obs(0), {"steps": 0, "coverage": 0.0}

    def step(self, action):
        reward, k, terminated, truncated = self.script[self.i]
        self.i += 1
        info = {"local_curve": {"step": np.arange(k)}, "steps": self.i, "coverage": 0.1 * self.i}
        return self._obs(self.i), reward, terminated, truncated, info


# Decisions lasting 2, 0 (counts as 1) and 3 local steps; the last one runs out of budget.
TRUNCATED = [(1.0, 2, False, False), (2.0, 0, False, False), (4.0, 3, False, True)]


def _run(script, value=True):
    buffer = RolloutBuffer()
    row = run_training_episode(
        _ScriptedEnv(script),
        _FakeCsoAgent(),
        plan=None,
        reset_seed=0,
        buffer=buffer,
        gen=torch.Generator(),
        gamma=0.99,
        reward_scale=0.5,
        gamma_per_local_step=0.9,
        value=value,
    )
    return buffer, row


def test_decision_discount_is_gamma_per_local_step_to_the_number_of_local_steps():
    """0.9^3 = 0.729 for 3 local steps; a decision of 0 local steps counts as 1 (0.9); without a
    per-local-step gamma the per-decision gamma 0.99 applies whatever k is."""
    from cso_tutorial.cso.rollout import decision_discount  # the trainers' shared episode loop

    def info(k):
        return {"local_curve": {"step": np.arange(k)}}

    assert decision_discount(0.99, 0.9, info(3)) == pytest.approx(0.729, abs=1e-12)
    assert decision_discount(0.99, 0.9, info(1)) == pytest.approx(0.9, abs=1e-12)
    assert decision_discount(0.99, 0.9, info(0)) == pytest.approx(0.9, abs=1e-12)
    assert decision_discount(0.99, None, info(3)) == pytest.approx(0.99, abs=1e-12)


def test_trainer_discount_is_gamma_per_local_step_to_the_decisions_length():
    """k = 2, 0 (at least 1), 3 local steps -> 0.9^2 = 0.81, 0.9^1 = 0.9, 0.9^3 = 0.729."""
    buffer, _ = _run(TRUNCATED)
    discounts = buffer.stacked()["discounts"][:, 0].tolist()
    assert discounts == pytest.approx([0.81, 0.9, 0.729], abs=1e-6)


def test_trainer_bootstraps_a_truncated_episode_with_the_discounted_final_value():
    """Rewards scaled by 0.5: 0.5, 1.0, 2.0; the last decision is truncated after 3 local steps,
    so it adds 0.9^3 x V(final obs) = 0.729 x 0.5 x 4 cells = 1.458: 3.458. Dones 0, 0, 1."""
    buffer, _ = _run(TRUNCATED)
    out = buffer.stacked()
    assert out["rewards"][:, 0].tolist() == pytest.approx([0.5, 1.0, 3.458], abs=1e-6)
    assert out["dones"][:, 0].tolist() == [0.0, 0.0, 1.0]


def test_trainer_does_not_bootstrap_a_terminated_episode():
    """Terminated (the map is explored): the last reward stays 4 x 0.5 = 2.0."""
    script = TRUNCATED[:2] + [(4.0, 3, True, False)]
    buffer, _ = _run(script)
    assert buffer.stacked()["rewards"][:, 0].tolist() == pytest.approx([0.5, 1.0, 2.0], abs=1e-6)


def test_trainer_values_are_the_critic_of_each_acted_on_observation():
    """The observation of decision i has i + 1 cells set: V = 0.5, 1.0, 1.5."""
    buffer, _ = _run(TRUNCATED)
    assert buffer.stacked()["values"][:, 0].tolist() == pytest.approx([0.5, 1.0, 1.5], abs=1e-6)


def test_deferred_valuation_adds_the_same_truncation_bootstrap():
    """With ``value=False`` the episode is valued later (``value_episode``): the same values and
    the same bootstrapped last reward 2.0 + 0.729 x 2.0 = 3.458."""
    buffer, row = _run(TRUNCATED, value=False)
    value_episode(_FakeCsoAgent(), buffer, 0, row["bootstrap"])
    out = buffer.stacked()
    assert out["rewards"][:, 0].tolist() == pytest.approx([0.5, 1.0, 3.458], abs=1e-6)
    assert out["values"][:, 0].tolist() == pytest.approx([0.5, 1.0, 1.5], abs=1e-6)


# ----------------------------------------------------------------------------------------------
# PPO's update against the paper's formula


class TinyAgent(nn.Module):
    """A linear categorical actor over 3 actions and a linear critic, in float64."""

    def __init__(self) -> None:
        super().__init__()
        self.actor = nn.Linear(2, 3, bias=False, dtype=DT)
        self.critic = nn.Linear(2, 1, dtype=DT)
        with torch.no_grad():
            self.actor.weight.copy_(torch.tensor([[0.3, -0.2], [-0.5, 0.4], [0.1, 0.7]]))
            self.critic.weight.copy_(torch.tensor([[0.5, -0.3]]))
            self.critic.bias.fill_(0.1)

    def get_value(self, obs):
        return self.critic(obs).squeeze(-1)

    def get_action_and_value(self, obs, action=None, generator=None):
        dist = torch.distributions.Categorical(logits=self.actor(obs))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.get_value(obs)


EPS, ENT_COEF, VF_COEF, LAMBDA = 0.2, 0.05, 0.5, 0.8
OBS = torch.tensor(
    [[1.0, 0.5], [0.2, -1.0], [-0.7, 0.3], [0.9, 0.9], [-0.4, -0.8], [0.6, -0.2]], dtype=DT
)
ACTIONS = torch.tensor([0, 2, 1, 1, 0, 2])
REWARDS = torch.tensor([1.0, 0.0, 0.5, -1.0, 2.0, 0.3], dtype=DT)
DONES = torch.tensor([0.0, 0.0, 1.0, 0.0, 0.0, 0.0], dtype=DT)
# The rollout's values: the critic's current outputs are 0.45, 0.5, -0.34, 0.28, 0.14, 0.46,
# so samples 1, 3 and 5 moved by more than eps (value clipping is active there).
OLD_VALUES = torch.tensor([0.4, 1.0, -0.3, 0.8, 0.1, -0.2], dtype=DT)
# Semi-MDP discounts 0.9^k for decisions of k = 1, 2, 1, 3, 1, 2 local steps.
DISCOUNTS = torch.tensor([0.9**k for k in (1, 2, 1, 3, 1, 2)], dtype=DT)
NEXT_VALUE = torch.tensor([0.7], dtype=DT)
# Target ratios: two inside [0.8, 1.2], two between eps and 2 eps (|r - 1| = 0.3), two beyond
# 2 eps (1.6 and 0.5).
RATIOS = [1.05, 0.9, 1.3, 0.7, 1.6, 0.5]


def reference_advantages() -> torch.Tensor:
    """GAE as the forward sum A_t = sum_l (prod_{j<l} gamma_{t+j} lambda (1 - d_{t+j})) delta_{t+l}
    (a different evaluation order from the module's reversed recursion)."""
    n = len(REWARDS)
    v_next = torch.cat([OLD_VALUES[1:], NEXT_VALUE])
    delta = REWARDS + DISCOUNTS * v_next * (1 - DONES) - OLD_VALUES
    adv = torch.zeros(n, dtype=DT)
    for t in range(n):
        weight = 1.0
        for u in range(t, n):
            adv[t] += weight * delta[u]
            weight = weight * DISCOUNTS[u] * LAMBDA * (1 - DONES[u])
    return adv


def reference_loss(agent: TinyAgent, old_logprobs: torch.Tensor) -> dict[str, torch.Tensor]:
    """The PPO loss written from the paper: -L_clip + c_v L_V - c_e H, advantages normalised
    over the minibatch by mean and sample standard deviation (n - 1, as CleanRL's torch.std)."""
    adv = reference_advantages()
    returns = adv + OLD_VALUES
    n = len(adv)
    mean = adv.sum() / n
    std = torch.sqrt(((adv - mean) ** 2).sum() / (n - 1))
    norm_adv = (adv - mean) / (std + 1e-8)

    logp_all = torch.log_softmax(agent.actor(OBS), dim=-1)
    logp = logp_all[torch.arange(n), ACTIONS]
    entropy = -(logp_all.exp() * logp_all).sum(-1)
    ratio = torch.exp(logp - old_logprobs)
    clipped = torch.clamp(ratio, 1 - EPS, 1 + EPS)
    l_clip = torch.minimum(ratio * norm_adv, clipped * norm_adv).mean()  # the paper's min

    v = agent.critic(OBS)[:, 0]
    v_clip = OLD_VALUES + torch.clamp(v - OLD_VALUES, -EPS, EPS)
    v_loss = 0.5 * torch.maximum((v - returns) ** 2, (v_clip - returns) ** 2).mean()
    total = -l_clip + VF_COEF * v_loss - ENT_COEF * entropy.mean()
    out = {
        "policy_loss": -l_clip,
        "value_loss": v_loss,
        "entropy": entropy.mean(),
        "norm_adv": norm_adv,
        "v": v,
        "v_clip": v_clip,
        "returns": returns,
    }
    return {"loss": total, **{k: t.detach() for k, t in out.items()}}


@pytest.fixture(scope="module")
def ppo_case():
    """One PPO update of the tiny agent on the hand-made rollout, and the reference."""
    torch.manual_seed(0)
    agent = TinyAgent()
    with torch.no_grad():
        logp_now = agent.get_action_and_value(OBS, ACTIONS)[1]
    old_logprobs = logp_now - torch.log(torch.tensor(RATIOS, dtype=DT))
    before = copy.deepcopy(agent)

    rollout = {
        "obs": OBS[:, None],
        "actions": ACTIONS[:, None],
        "logprobs": old_logprobs[:, None],
        "rewards": REWARDS[:, None],
        "dones": DONES[:, None],
        "values": OLD_VALUES[:, None],
        "discounts": DISCOUNTS[:, None],
    }
    config = PPOConfig(
        num_envs=1,
        num_steps=6,
        gae_lambda=LAMBDA,
        update_epochs=1,
        num_minibatches=1,
        norm_adv=True,
        clip_coef=EPS,
        clip_vloss=True,
        ent_coef=ENT_COEF,
        vf_coef=VF_COEF,
        max_grad_norm=1e9,
        target_kl=None,
    )
    optimizer = torch.optim.SGD(agent.parameters(), lr=1.0)
    stats = ppo_update(
        agent, optimizer, rollout, NEXT_VALUE, config, generator=torch.Generator().manual_seed(0)
    )

    ref = reference_loss(before, old_logprobs)
    grads = torch.autograd.grad(ref["loss"], list(before.parameters()))
    return {"stats": stats, "agent": agent, "before": before, "ref": ref, "grads": grads}


def test_ppo_case_makes_every_term_observable(ppo_case):
    """Preconditions of the data (not of the module): a non-zero mean advantage, advantages of
    both signs, value clipping that changes the loss in some sample."""
    ref = ppo_case["ref"]
    adv = reference_advantages()
    assert abs(float(adv.mean())) > 0.1
    assert (ref["norm_adv"] > 0).any() and (ref["norm_adv"] < 0).any()
    unclipped = (ref["v"] - ref["returns"]) ** 2
    clipped = (ref["v_clip"] - ref["returns"]) ** 2
    assert ((clipped - unclipped).abs() > 1e-3).any()


def test_ppo_policy_loss_is_the_negated_clipped_surrogate(ppo_case):
    """policy_loss = -mean(min(r A, clip(r, 1 - eps, 1 + eps) A)), A normalised."""
    expected = float(ppo_case["ref"]["policy_loss"])
    assert ppo_case["stats"]["policy_loss"] == pytest.approx(expected, abs=1e-10)


def test_ppo_value_loss_is_the_pessimistic_clipped_value_loss(ppo_case):
    """value_loss = 0.5 mean(max((V - R)^2, (V_clip - R)^2)), V_clip = V_old + clip(V - V_old)."""
    expected = float(ppo_case["ref"]["value_loss"])
    assert ppo_case["stats"]["value_loss"] == pytest.approx(expected, abs=1e-10)


def test_ppo_reports_the_mean_entropy(ppo_case):
    """entropy = mean over samples of -sum_a p log p of the categorical."""
    expected = float(ppo_case["ref"]["entropy"])
    assert ppo_case["stats"]["entropy"] == pytest.approx(expected, abs=1e-10)


def test_ppo_approx_kl_is_the_mean_of_r_minus_1_minus_log_r(ppo_case):
    """approx_kl = mean((r - 1) - log r) over the six target ratios."""
    expected = sum((r - 1) - math.log(r) for r in RATIOS) / len(RATIOS)
    assert ppo_case["stats"]["approx_kl"] == pytest.approx(expected, abs=1e-10)


def test_ppo_clipfrac_counts_ratios_outside_one_plus_minus_eps(ppo_case):
    """|r - 1| > 0.2 for 1.3, 0.7, 1.6 and 0.5: 4 of 6 samples."""
    assert ppo_case["stats"]["clipfrac"] == pytest.approx(4 / 6, abs=1e-6)  # a float32 mean


def test_ppo_step_is_minus_the_gradient_of_the_total_loss(ppo_case):
    """SGD at lr = 1 with no effective gradient clipping: new params = old - grad(loss), the loss
    with the entropy bonus *subtracted* (c_e = 0.05 > 0)."""
    after = list(ppo_case["agent"].parameters())
    for p_after, p_before, g in zip(
        after, ppo_case["before"].parameters(), ppo_case["grads"], strict=True
    ):
        torch.testing.assert_close(p_after.detach(), (p_before - g).detach(), atol=1e-10, rtol=0)


# ----------------------------------------------------------------------------------------------
# The navigation protocol's verdict: success is higher-is-better


def _episodes(successes: set[int], n: int = 20) -> list[dict]:
    """Episode rows of seeds 0 .. n-1: a success in ``successes``, a timeout otherwise."""
    return [
        {
            "seed": s,
            "success": s in successes,
            "collision": False,
            "timeout": s not in successes,
            "out_of_range": False,
            "path_length": 5.0,
            "start_distance": 4.0,
        }
        for s in range(n)
    ]


# The plain gap follower succeeds on seeds 0, 1 (10 %); the guided one on seeds 0 .. 17 (90 %),
# so the guided minus plain difference is +1 on 16 of the 20 episodes, 0 on the other 4: +0.8.
PLAIN, GUIDED = _episodes({0, 1}), _episodes(set(range(18)))


def _row(rows, name):
    (row,) = [r for r in rows if r["configuration"] == name]
    return row


def test_protocol_calls_a_higher_success_rate_better():
    """The guided follower (90 %) against the plain one (10 %): +0.8, interval above 0."""
    row = _row(scripted_rows(PLAIN, GUIDED), "scripted: gap follower + map guide")
    assert row["success"] == pytest.approx(0.9)
    assert row["vs_gap_follower"] == pytest.approx(0.8)
    assert row["vs_low"] > 0
    assert row["verdict"] == "better"


def test_protocol_calls_a_lower_success_rate_worse():
    """The plain follower (10 %) against the guided one (90 %): -0.8, interval below 0."""
    row = _row(scripted_rows(PLAIN, GUIDED), "scripted: gap follower")
    assert row["success"] == pytest.approx(0.1)
    assert row["vs_guided_follower"] == pytest.approx(-0.8)
    assert row["vs_guided_high"] < 0
    assert row["verdict_guided"] == "worse"
