"""CleanRL-style single-file PPO (continuous actions, PyTorch) on a Gymnasium sync vector env.

    python examples/cleanrl_ppo.py --task discharge --total-timesteps 200000 --seed 1

The environment is ``gym.make_vec(id, num_envs=8, vectorization_mode="sync")`` wrapped with
Gymnasium's vector ``RecordEpisodeStatistics`` and ``ClipAction``; the algorithm follows
CleanRL's ``ppo_continuous_action.py`` (Huang et al. 2022, "The 37 implementation details of
proximal policy optimization"): a tanh MLP actor with a state-independent log std and a separate
critic, GAE, clipped surrogate and value losses, advantage normalisation per minibatch, Adam with
linear learning-rate annealing, gradient clipping.

Gymnasium 1.x vector envs autoreset on the step *after* an episode ends (``NEXT_STEP``): that
step ignores its action, returns reward 0 and the first observation of the next episode. Those
transitions are masked out of the loss, and a truncated episode bootstraps from the value of its
final observation (the observation the reset step starts from).

Optional dependency: PyTorch (``pip install torch --index-url
https://download.pytorch.org/whl/cpu``).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np
from cohesive_hopper_envs import task_id, tasks


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="discharge", choices=sorted(tasks.TASKS))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--total-timesteps", type=int, default=100_000)
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--num-steps", type=int, default=128, help="rollout length per env")
    ap.add_argument("--learning-rate", type=float, default=3e-4)
    ap.add_argument("--gamma", type=float, default=0.995)
    ap.add_argument("--gae-lambda", type=float, default=0.95)
    ap.add_argument("--num-minibatches", type=int, default=4)
    ap.add_argument("--update-epochs", type=int, default=10)
    ap.add_argument("--clip-coef", type=float, default=0.2)
    ap.add_argument("--ent-coef", type=float, default=0.0)
    ap.add_argument("--vf-coef", type=float, default=0.5)
    ap.add_argument("--max-grad-norm", type=float, default=0.5)
    ap.add_argument("--backend", default=None)
    ap.add_argument("--json", default=None, help="write the episode returns and losses here")
    a = ap.parse_args(argv)
    if a.total_timesteps < a.num_envs * a.num_steps:
        ap.error("--total-timesteps must cover at least one rollout (num-envs x num-steps)")
    return a


def _torch() -> Any:
    try:
        import torch
    except ImportError:
        raise SystemExit(
            "this example needs PyTorch: pip install torch --index-url "
            "https://download.pytorch.org/whl/cpu"
        ) from None
    return torch


def make_agent(obs_dim: int, act_dim: int) -> Any:
    """Actor (mean of a diagonal Gaussian, state-independent log std) and critic MLPs."""
    torch = _torch()
    nn = torch.nn

    def layer(i: int, o: int, std: float = 2**0.5) -> Any:
        lin = nn.Linear(i, o)
        nn.init.orthogonal_(lin.weight, std)
        nn.init.constant_(lin.bias, 0.0)
        return lin

    class Agent(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.critic = nn.Sequential(
                layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, 1, 1.0)
            )
            self.actor_mean = nn.Sequential(
                layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, act_dim, 0.01)
            )
            self.actor_logstd = nn.Parameter(torch.zeros(1, act_dim))

        def value(self, x: Any) -> Any:
            return self.critic(x).squeeze(-1)

        def act(self, x: Any, action: Any = None) -> tuple[Any, Any, Any, Any]:
            mean = self.actor_mean(x)
            dist = torch.distributions.Normal(mean, self.actor_logstd.expand_as(mean).exp())
            if action is None:
                action = dist.sample()
            return action, dist.log_prob(action).sum(-1), dist.entropy().sum(-1), self.value(x)

    return Agent()


def gae(
    rewards: np.ndarray,
    values: np.ndarray,
    terms: np.ndarray,
    truncs: np.ndarray,
    valid: np.ndarray,
    next_value: np.ndarray,
    gamma: float,
    lam: float,
) -> np.ndarray:
    """Generalised advantage estimates [T, k] of a NEXT_STEP-autoreset rollout.

    Step t is (obs_t, a_t) -> (r_t, terminated_t, truncated_t, obs_{t+1}); ``valid[t]`` is False
    on an autoreset step (its advantage is 0 and it ends the recursion). A terminated step does
    not bootstrap; a truncated one bootstraps from V(obs_{t+1}), its final observation.
    """
    t_len = len(rewards)
    adv = np.zeros_like(rewards)
    last = np.zeros(rewards.shape[1])
    for t in reversed(range(t_len)):
        nxt = values[t + 1] if t + 1 < t_len else next_value
        delta = rewards[t] + gamma * nxt * (1.0 - terms[t]) - values[t]
        done = np.logical_or(terms[t], truncs[t])
        last = np.where(valid[t], delta + gamma * lam * (1.0 - done) * last, 0.0)
        adv[t] = last
    return adv


def main(argv: list[str] | None = None) -> dict[str, Any]:
    a = parse_args(argv)
    torch = _torch()
    import cohesive_hopper_envs  # noqa: F401  (registers the environments)
    import gymnasium as gym

    torch.manual_seed(a.seed)
    torch.set_num_threads(1)
    envs = gym.make_vec(
        task_id(a.task), num_envs=a.num_envs, vectorization_mode="sync", backend=a.backend
    )
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    envs = gym.wrappers.vector.ClipAction(envs)
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    act_dim = int(np.prod(envs.single_action_space.shape))
    agent = make_agent(obs_dim, act_dim)
    opt = torch.optim.Adam(agent.parameters(), lr=a.learning_rate, eps=1e-5)

    k, t_len = a.num_envs, a.num_steps
    batch = k * t_len
    mb = batch // a.num_minibatches
    n_updates = a.total_timesteps // batch
    obs_b = np.zeros((t_len, k, obs_dim), np.float32)
    act_b = np.zeros((t_len, k, act_dim), np.float32)
    logp_b, val_b, rew_b = (np.zeros((t_len, k), np.float32) for _ in range(3))
    term_b, trunc_b, valid_b = (np.zeros((t_len, k), bool) for _ in range(3))

    start = time.perf_counter()
    obs, _ = envs.reset(seed=a.seed)
    autoreset = np.zeros(k, bool)
    episodes: list[dict[str, float]] = []
    losses: list[dict[str, float]] = []
    step = 0
    for update in range(n_updates):
        for g in opt.param_groups:  # linear annealing of the learning rate
            g["lr"] = (1.0 - update / n_updates) * a.learning_rate
        for t in range(t_len):
            step += k
            obs_b[t], valid_b[t] = obs, ~autoreset
            with torch.no_grad():
                act, logp, _, val = agent.act(torch.as_tensor(obs))
            act_b[t], logp_b[t], val_b[t] = act.numpy(), logp.numpy(), val.numpy()
            obs, rew, term, trunc, info = envs.step(act.numpy())
            rew_b[t], term_b[t], trunc_b[t] = rew, term, trunc
            autoreset = term | trunc
            if "episode" in info:
                for i in np.flatnonzero(info["_episode"]):
                    episodes.append(
                        {
                            "step": step,
                            "return": float(info["episode"]["r"][i]),
                            "length": int(info["episode"]["l"][i]),
                        }
                    )
        with torch.no_grad():
            next_value = agent.value(torch.as_tensor(obs)).numpy()
        adv = gae(rew_b, val_b, term_b, trunc_b, valid_b, next_value, a.gamma, a.gae_lambda)
        ret = adv + val_b
        keep = valid_b.reshape(-1)
        b_obs = torch.as_tensor(obs_b.reshape(-1, obs_dim)[keep])
        b_act = torch.as_tensor(act_b.reshape(-1, act_dim)[keep])
        b_logp = torch.as_tensor(logp_b.reshape(-1)[keep])
        b_adv = torch.as_tensor(adv.reshape(-1)[keep], dtype=torch.float32)
        b_ret = torch.as_tensor(ret.reshape(-1)[keep], dtype=torch.float32)
        n = len(b_obs)
        rng = np.random.default_rng(a.seed + update)
        for _ in range(a.update_epochs):
            perm = rng.permutation(n)
            for s in range(0, n, mb):
                idx = torch.as_tensor(perm[s : s + mb])
                _, logp, ent, val = agent.act(b_obs[idx], b_act[idx])
                ratio = (logp - b_logp[idx]).exp()
                adv_m = b_adv[idx]
                adv_m = (adv_m - adv_m.mean()) / (adv_m.std(unbiased=False) + 1e-8)
                pg = torch.max(
                    -adv_m * ratio, -adv_m * ratio.clamp(1 - a.clip_coef, 1 + a.clip_coef)
                ).mean()
                v_loss = 0.5 * ((val - b_ret[idx]) ** 2).mean()
                loss = pg - a.ent_coef * ent.mean() + a.vf_coef * v_loss
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(agent.parameters(), a.max_grad_norm)
                opt.step()
        recent = [e["return"] for e in episodes[-20:]]
        losses.append({"step": step, "policy": pg.item(), "value": v_loss.item()})
        print(
            f"update {update + 1}/{n_updates}  steps {step}  episodes {len(episodes)}  "
            f"recent return {np.mean(recent) if recent else float('nan'):+.3f}  "
            f"({time.perf_counter() - start:.0f} s)",
            flush=True,
        )
    envs.close()
    out = {"args": vars(a), "episodes": episodes, "losses": losses, "steps": step}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f)
    return out


if __name__ == "__main__":
    main()
