"""Trial functions for the sweep tests (importable by worker processes)."""

import numpy as np


def noisy_quadratic(*, out_dir, seed, scale=1.0):
    """A seeded 'training run': the mean of 1000 draws of scale·(x²), x ~ N(0, 1)."""
    rng = np.random.default_rng(seed)
    value = float(np.mean(scale * rng.normal(size=1000) ** 2))
    (out_dir / "progress.csv").write_text(f"step,value\n1000,{value!r}\n")
    return {"value": value}


def fails(*, out_dir, seed):
    raise RuntimeError(f"trial with seed {seed} failed on purpose")


def sleeps(*, out_dir, seed):
    """Write this worker's PID, then run far longer than any test waits."""
    import os
    import time

    (out_dir / "pid").write_text(str(os.getpid()))
    time.sleep(300)
    return {}
