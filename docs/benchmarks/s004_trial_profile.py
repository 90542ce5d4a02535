"""Profile one s004 learner trial at the paper's settings, cut to 2 episodes of <= 300 steps."""
import cProfile
import pstats
import sys
import tempfile
from pathlib import Path

from precise_insert.experiments import s004

algo = sys.argv[1] if len(sys.argv) > 1 else "qg-ddpg"
cfg = dict(s004._PAPER, train_episodes=2, train_max_steps=300, test_episodes=1, test_max_steps=50)
params = s004._learner_params(cfg, algo, 1e-3, 10, s004.BIG_MEMORY, s004.GRID_REWARD)
out = Path(tempfile.mkdtemp())
prof = cProfile.Profile()
prof.enable()
r = s004.learner_trial(out_dir=out, seed=0, **params)
prof.disable()
print(r["train_steps"], r["train_episodes"])
st = pstats.Stats(prof)
st.sort_stats("cumulative").print_stats(45)
st.sort_stats("tottime").print_stats(30)
