"""``precise-insert bench learners``: our learner updates/s vs stable-baselines3; PER vs cpprb.

Rows ``learners``: our TD3 vs SB3's TD3 (Pendulum-sized: 3 observations, 1
action) with the same 256-256 networks and batch 256, and our DQN (the DQfD
learner with n = 1, λ_E = λ2 = 0, plain 256-256 MLP Q-net and SB3's
max_a Q_target(s', a) target, ``double_q=False``; rows before 2026-12-24's
ninth session used DQfD's double-DQN target, one forward pass more) vs
SB3's DQN (CartPole-sized: 4 observations, 2 actions), each pair
from replay filled with the same random transitions. One gradient step
includes sampling the batch on both sides. The two sides alternate in
``--rounds`` rounds of ``--updates`` steps in one process; the best round
of each side is reported (the least-disturbed one on a shared machine).

Rows ``replay``: prioritized sample (batch 64, β = 0.4) + priority update at
capacity ``--capacity`` (1e6), ours (:class:`~precise_insert.learning.replay.ReplayBuffer`,
which also gathers the batch into torch tensors) vs cpprb's
``PrioritizedReplayBuffer`` (numpy dicts), interleaved the same way.

JSON: ``{"machine", "rows": [{"learner", "peer", "batch", "updates_per_s",
"peer_updates_per_s", "ratio"}], "replay": [{"op", "capacity", "batch",
"us_per_op", "peer", "peer_us_per_op"}], "qgraph": {...}}``; the recurrent TD3
row and the ``qgraph`` costs: :mod:`precise_insert.benchmarks.learners_seed`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--updates", type=int, default=200, help="gradient steps per round (200)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (3)")
    parser.add_argument("--capacity", type=int, default=1_000_000, help="PER capacity (1e6)")
    parser.add_argument("--per-ops", type=int, default=2000, help="PER ops per round (2000)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1)")


def _fill(rng, n, obs_dim, discrete, act_dim=1):
    obs = rng.normal(size=(n, obs_dim)).astype(np.float32)
    nxt = rng.normal(size=(n, obs_dim)).astype(np.float32)
    act = (rng.integers(0, 2, n) if discrete else rng.uniform(-1, 1, (n, act_dim))).astype(
        np.int64 if discrete else np.float32
    )
    rew = rng.normal(size=n).astype(np.float32)
    done = rng.random(n) < 0.01
    return obs, act, rew, nxt, done


def _our_buffer(data, discrete, rng):
    from precise_insert.learning.replay import ReplayBuffer

    obs, act, rew, nxt, done = data
    n = obs.shape[0]
    buf = ReplayBuffer(n, obs.shape[1:], () if discrete else act.shape[1:], rng=rng,
                       action_dtype=np.int64 if discrete else np.float32)
    ep = np.cumsum(np.r_[0, done[:-1]])
    buf.add_batch(obs, act, rew.astype(np.float64), nxt, done, np.zeros(n, bool),
                  episode_id=ep, step_in_episode=np.zeros(n, np.int64))
    return buf


def _sb3_fill(model, data, discrete):
    obs, act, rew, nxt, done = data
    rb = model.replay_buffer
    for i in range(obs.shape[0]):
        a = act[i : i + 1].reshape(1, -1) if not discrete else act[i : i + 1]
        rb.add(obs[i : i + 1], nxt[i : i + 1], a, rew[i : i + 1], done[i : i + 1], [{}])


def _sb3_model(kind, env_id, seed):
    import gymnasium as gym
    from stable_baselines3 import DQN, TD3
    from stable_baselines3.common.logger import configure

    env = gym.make(env_id)
    if kind == "td3":
        model = TD3("MlpPolicy", env, batch_size=256, seed=seed, device="cpu",
                    policy_kwargs={"net_arch": [256, 256]}, buffer_size=20000)
    else:
        model = DQN("MlpPolicy", env, batch_size=256, seed=seed, device="cpu",
                    policy_kwargs={"net_arch": [256, 256]}, buffer_size=20000)
    model.set_logger(configure(None, []))
    return model


def _interleave(fns: dict, rounds: int, count: int) -> dict:
    best = {name: float("inf") for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn(count)
            best[name] = min(best[name], time.perf_counter() - t0)
    return {name: count / t for name, t in best.items()}


def _td3_row(args, seed):
    from precise_insert.learning.core import seed_everything
    from precise_insert.learning.td3 import TD3, TD3Config

    seeds = seed_everything(seed)
    data = _fill(np.random.default_rng(seed), 20000, 3, False)
    buf = _our_buffer(data, False, seeds.buffer_rng)
    ours = TD3(3, [-2.0], [2.0], TD3Config(hidden=(256, 256)))
    model = _sb3_model("td3", "Pendulum-v1", seed)
    _sb3_fill(model, (data[0], data[1] * 2.0, *data[2:]), False)

    def run_ours(n):
        for _ in range(n):
            ours.update(buf.sample(256, gamma=ours.gamma))

    ups = _interleave({"ours": run_ours,
                       "sb3": lambda n: model.train(gradient_steps=n, batch_size=256)},
                      args.rounds, args.updates)
    return _row("td3", "stable-baselines3 TD3", ups)


def _dqn_row(args, seed):
    from precise_insert.learning.core import seed_everything
    from precise_insert.learning.dqfd import DQfD, DQfDConfig
    from precise_insert.learning.networks import MlpQNetwork

    seeds = seed_everything(seed)
    data = _fill(np.random.default_rng(seed + 1), 20000, 4, True)
    buf = _our_buffer(data, True, seeds.buffer_rng)
    # SB3's DQN: one-step max_a Q_target(s', a) target, no margin or L2 term
    cfg = DQfDConfig(gamma=0.99, n_step=1, lambda_e=0.0, lambda_l2=0.0, torso="mlp",
                     adam_eps=1e-8, lr=1e-4, double_q=False)
    ours = DQfD(4, 2, cfg, q_net=MlpQNetwork(4, 2, (256, 256), dueling=False))
    model = _sb3_model("dqn", "CartPole-v1", seed)
    _sb3_fill(model, data, True)

    def run_ours(n):
        for _ in range(n):
            ours.update(buf.sample(256, gamma=ours.gamma))

    ups = _interleave({"ours": run_ours,
                       "sb3": lambda n: model.train(gradient_steps=n, batch_size=256)},
                      args.rounds, args.updates)
    return _row("dqn (dqfd n=1, no margin/L2, max target)", "stable-baselines3 DQN", ups)


def _row(learner, peer, ups):
    return {"learner": learner, "peer": peer, "batch": 256, "updates_per_s": ups["ours"],
            "peer_updates_per_s": ups["sb3"], "ratio": ups["ours"] / ups["sb3"]}


def _per_rows(args, seed):
    from cpprb import PrioritizedReplayBuffer

    from precise_insert.learning.replay import PrioritySpec, ReplayBuffer

    cap = args.capacity
    rng = np.random.default_rng(seed)
    obs, act, rew, nxt, done = _fill(rng, cap, 3, False)
    ours = ReplayBuffer(cap, (3,), (1,), rng=np.random.default_rng(seed),
                        priority=PrioritySpec(alpha=0.6))
    ep = np.cumsum(np.r_[0, done[:-1]])
    ours.add_batch(obs, act, rew.astype(np.float64), nxt, done, np.zeros(cap, bool),
                   episode_id=ep, step_in_episode=np.zeros(cap, np.int64))
    peer = PrioritizedReplayBuffer(cap, {"obs": {"shape": 3}, "act": {"shape": 1}, "rew": {},
                                         "next_obs": {"shape": 3}, "done": {}}, alpha=0.6)
    peer.add(obs=obs, act=act, rew=rew, next_obs=nxt, done=done.astype(np.float32))
    td_rng = np.random.default_rng(seed + 2)
    tds = np.abs(td_rng.normal(size=(64, 64)))

    def run_ours(n):
        for k in range(n):
            b = ours.sample(64, beta=0.4)
            ours.update_priorities(b.indices, tds[k % 64])

    def run_peer(n):
        for k in range(n):
            b = peer.sample(64, beta=0.4)
            peer.update_priorities(b["indexes"], tds[k % 64] + 1e-6)

    ops = _interleave({"ours": run_ours, "cpprb": run_peer}, args.rounds, args.per_ops)
    return [{"op": "per_sample_update", "capacity": cap, "batch": 64,
             "us_per_op": 1e6 / ops["ours"], "peer": "cpprb PrioritizedReplayBuffer",
             "peer_us_per_op": 1e6 / ops["cpprb"]}]


def run(args: argparse.Namespace, scenario) -> dict:
    """Run the benchmark; returns the JSON object of the module docstring."""
    import torch

    from precise_insert.benchmarks.sim import machine_info

    if args.scenario or args.scenario_file or args.overrides:
        raise ValueError(
            "bench learners: --scenario, --scenario-file and --set do not apply (synthetic replay)"
        )
    for name in ("updates", "rounds", "capacity", "per_ops", "threads"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    torch.set_num_threads(args.threads)
    seed = scenario.seed
    from precise_insert.benchmarks.learners_seed import qgraph_row, recurrent_td3_row

    rows = [_td3_row(args, seed), _dqn_row(args, seed),
            recurrent_td3_row(args, seed, _interleave)]
    return {"machine": machine_info(), "threads": args.threads, "rows": rows,
            "replay": _per_rows(args, seed), "qgraph": qgraph_row(args, seed)}


def format_human(result: dict) -> str:
    """The two tables."""
    lines = [f"{'learner':32s} {'ours/s':>9} {'peer/s':>9} {'ratio':>6}  peer"]
    for r in result["rows"]:
        lines.append(f"{r['learner']:32s} {r['updates_per_s']:9.1f} "
                     f"{r['peer_updates_per_s']:9.1f} {r['ratio']:6.2f}  {r['peer']}")
    lines.append(f"{'replay op':32s} {'ours µs':>9} {'peer µs':>9} {'ratio':>6}  peer")
    for r in result["replay"]:
        lines.append(f"{r['op'] + ' @' + str(r['capacity']):32s} {r['us_per_op']:9.1f} "
                     f"{r['peer_us_per_op']:9.1f} {r['us_per_op'] / r['peer_us_per_op']:6.2f}  "
                     f"{r['peer']}")
    q = result.get("qgraph")
    if q:
        lines.append(f"qgraph bounds (batch {q['batch']}): {q['bounds_torch_hook_us']:.1f} µs, "
                     f"DDPG update {q['ddpg_update_us']:.1f} µs, share "
                     f"{100 * q['bound_share_of_update']:.1f} %")
    return "\n".join(lines)
