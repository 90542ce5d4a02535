"""Multiply-adds of one update of recurrent TD3 (w=20) vs the FF TD3 of the bench, by forward hooks."""
import numpy as np, torch
from torch import nn
from precise_insert.learning.recurrent_td3 import RecurrentTD3, RecurrentTD3Config
from precise_insert.learning.replay import ReplayBuffer
from precise_insert.learning.core import seed_everything
seeds = seed_everything(0); rng = np.random.default_rng(0)
n, obs_dim, a_dim, ep_len = 20_000, 12, 3, 100
buf = ReplayBuffer(n, (obs_dim,), (a_dim,), rng=seeds.buffer_rng)
step = np.arange(n) % ep_len
buf.add_batch(rng.normal(size=(n, obs_dim)).astype(np.float32), rng.uniform(-1,1,(n,a_dim)).astype(np.float32), -np.ones(n),
              rng.normal(size=(n, obs_dim)).astype(np.float32), np.zeros(n,bool), step==ep_len-1, episode_id=np.arange(n)//ep_len, step_in_episode=step)
low, high = -np.ones(a_dim), np.ones(a_dim)
for name, cfg in [("recurrent", RecurrentTD3Config()), ("ff", RecurrentTD3Config(recurrent=False))]:
    L = RecurrentTD3(obs_dim, low, high, cfg)
    macs = [0]
    def hook(m, inp, out):
        x = inp[0]
        if isinstance(m, nn.Linear):
            macs[0] += x.numel() // x.shape[-1] * m.in_features * m.out_features
        elif isinstance(m, nn.LSTM):
            rows = x.data.shape[0] if hasattr(x, "batch_sizes") else x.numel() // x.shape[-1]
            macs[0] += rows * 4 * m.hidden_size * (m.input_size + m.hidden_size)
    hs = [mod.register_forward_hook(hook) for mod in L.modules().values() if isinstance(mod, nn.Module) for mod in mod.modules() if isinstance(mod,(nn.Linear,nn.LSTM))]
    for _ in range(2):  # the second has the delayed actor update
        L.update(buf.sample(64, gamma=L.gamma, seq_len=L.seq_len))
    print(name, "forward MACs over 2 updates:", macs[0])
