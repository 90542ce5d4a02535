"""Probe of seed 004's prior (issue 31): does the −15 N constant part insert on its own?

Runs Insertion-v0 as s004 builds it (hybrid base, the seed-004 env defaults) with
the zero residual, or with uniform random torques (``--random``), on the test
seeds of learner seed 0 (``core.eval_seeds(0, n)``), with extra scenario
overrides, and prints per episode the steps, whether it inserted and the depth
(mm) at steps 1, 11, 51 and the last.

    python docs/experiments/s004/prior_probe.py 4 pose_error.distribution=ring8 \
        pose_error.tilt=0.0349 contact.mu_static=0.2 contact.mu_dynamic=0.2
"""

import argparse
import time

import numpy as np

from precise_insert.learning.core import eval_seeds
from precise_insert.learning.runs import RunSpec, build_run


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("episodes", type=int)
    parser.add_argument("overrides", nargs="*")
    parser.add_argument("--random", action="store_true", help="uniform torques in ±3 N·m")
    parser.add_argument("--max-steps", type=int, default=200)
    args = parser.parse_args()
    run = build_run(RunSpec(algorithm="ddpg", seed=0, max_episode_steps=args.max_steps,
                            overrides=args.overrides), with_buffer=False)
    env, t0, inserted = run.env, time.time(), 0
    for k, seed in enumerate(eval_seeds(0, args.episodes)):
        env.reset(seed=seed)
        rng = np.random.default_rng(k)
        depth = []
        while True:
            a = (rng.uniform(-1, 1, 2) if args.random else np.zeros(2)).astype(np.float32)
            _, _, term, trunc, info = env.step(a)
            depth.append(1e3 * info["depth"])
            if term or trunc:
                break
        inserted += bool(info["is_success"])
        marks = [depth[i] for i in (0, 10, 50) if i < len(depth)] + [depth[-1]]
        print(f"episode {k}: {len(depth)} steps, inserted {bool(info['is_success'])}, depth mm "
              + " ".join(f"{d:.3f}" for d in marks))
    print(f"inserted {inserted}/{args.episodes}, wall {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
