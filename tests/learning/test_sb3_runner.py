"""stable-baselines3 runner: configs, progress.csv, atomic checkpoints, exact resume, evaluation.

The fast tests drive the runner on a tiny 1-D reach env defined here (one
step costs microseconds); the training test runs sb3-sac on Skill-v0.
"""

import csv
import inspect
import math
import shutil
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC, TD3

from precise_insert.learning import sb3_checkpoint as ckpt
from precise_insert.learning.progress import COLUMNS, TIMING_COLUMNS, named_values
from precise_insert.learning.sb3_config import (
    PpoConfig,
    SacConfig,
    Td3Config,
    config_from_dict,
    config_to_dict,
    make_learner_config,
)
from precise_insert.learning.sb3_evaluate import success_by_radius, summarize
from precise_insert.learning.sb3_runner import RunSettings, evaluate_run, train

REACH_ID = "PreciseInsertTestReach-v0"
HORIZON = 10
TINY_OFF_POLICY = [
    "learner.net_arch=[8,8]",
    "learner.batch_size=8",
    "learner.learning_starts=10",
    "learner.buffer_size=500",
]


class Reach(gym.Env):
    """Move x toward a random target in [−0.5, 0.5]; success within 0.1; 10 steps at most.

    Reset info has ``hole_offset`` = (target, 0) m·0.02 (radius up to 10 mm);
    step info has ``max_radial_force`` = |a| and ``is_success``.
    """

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._x, self._target, self._t = 0.0, float(self.np_random.uniform(-0.5, 0.5)), 0
        return self._obs(), {"hole_offset": np.array([0.02 * self._target, 0.0])}

    def step(self, action):
        a = float(np.clip(action[0], -1.0, 1.0))
        self._x += 0.2 * a
        self._t += 1
        d = abs(self._x - self._target)
        success = d < 0.1
        info = {"is_success": success, "max_radial_force": abs(a)}
        return self._obs(), -d, success, (not success) and self._t >= HORIZON, info

    def _obs(self):
        return np.array([self._x, self._target], np.float32)


class CrashAt(gym.Wrapper):
    """Raise at the ``n``-th step (a killed process, as far as the run directory can tell)."""

    def __init__(self, env, n):
        super().__init__(env)
        self._left = n

    def step(self, action):
        self._left -= 1
        if self._left == 0:
            raise KeyboardInterrupt("simulated crash")
        return self.env.step(action)


@pytest.fixture(scope="module", autouse=True)
def _register_reach():
    if REACH_ID not in gym.registry:
        gym.register(id=REACH_ID, entry_point=Reach, disable_env_checker=True)


def _settings(**kw):
    base = dict(
        checkpoint_every=40, keep_checkpoints=3, eval_every=50, eval_episodes=3, eval_seed=5
    )
    return RunSettings(**{**base, **kw})


def _run(algorithm, out, total, *, overrides=(), resume=False, crash_at=None, **kw):
    factory = None
    if crash_at is not None:
        factory = lambda: CrashAt(gym.make(REACH_ID), crash_at)  # noqa: E731
    return train(
        algorithm,
        out_dir=out,
        total_steps=total,
        seed=4,
        learner_overrides=list(overrides),
        env_id=REACH_ID,
        settings=kw.pop("settings", _settings()),
        resume=resume,
        env_factory=factory,
        **kw,
    )


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _weights(checkpoint: Path, cls) -> dict:
    model = cls.load(checkpoint / "model.zip", device="cpu")
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


# ------------------------------------------------------------------- configs
def test_defaults_are_sb3_defaults_except_the_documented_choices():
    """Seed 003 names only γ = 0.99; every other default is the installed SB3's own."""
    choices = {"gamma": 0.99, "device": "cpu"}
    off = {**choices, "buffer_size": 200_000}
    env = Reach()
    for cls, config, expect in ((SAC, SacConfig(), off), (TD3, Td3Config(), off),
                                (PPO, PpoConfig(), choices)):
        params = inspect.signature(cls.__init__).parameters
        assert config.sb3_kwargs() == expect, (cls.__name__, config.sb3_kwargs())
        for name, value in config.effective().items():
            if name not in (*expect, "net_arch", "action_noise_sigma"):
                assert params[name].default == value, (cls.__name__, name, value)
        kwargs = {"buffer_size": 10} if cls is not PPO else {}
        policy = cls("MlpPolicy", env, **{**config.sb3_kwargs(), **kwargs}).policy
        arch = policy.net_arch if cls is not PPO else policy.net_arch["pi"]
        default_arch = {SAC: [256, 256], TD3: [400, 300], PPO: [64, 64]}[cls]
        assert list(arch) == default_arch, (cls.__name__, arch)
        assert config.net_arch is None, "None: the SB3 policy's own default"
    assert Td3Config().action_noise_sigma == 0.1 and SacConfig.learning_starts == 100
    assert Td3Config.learning_rate == 1e-3 and not hasattr(PpoConfig, "learning_starts")


def test_config_round_trips_and_reads_an_old_full_dict():
    cfg = make_learner_config("sb3-td3", ["learner.net_arch=[8,8]", "learner.tau=0.01"])
    data = config_to_dict(cfg)
    assert data == {"gamma": 0.99, "device": "cpu", "buffer_size": 200_000,
                    "action_noise_sigma": 0.1, "net_arch": [8, 8], "tau": 0.01}, data
    assert config_from_dict("sb3-td3", data) == cfg
    old = {**cfg.effective(), "net_arch": [8, 8]}  # run.json before issue 25: every field
    assert config_from_dict("sb3-td3", old) == cfg, "same effective values: same config"
    assert make_learner_config("sb3-td3") != cfg
    with pytest.raises(ValueError, match="unknown learner keys.*'bogus'"):
        config_from_dict("sb3-td3", {"bogus": 1})


def test_overrides_parse_by_field_type():
    cfg = make_learner_config(
        "sb3-sac",
        ["learner.learning_rate=1e-3", "learner.net_arch=[32, 16]", "learner.batch_size=7"],
    )
    assert (cfg.learning_rate, cfg.net_arch, cfg.batch_size) == (1e-3, (32, 16), 7)
    assert make_learner_config("sb3-td3", ["learner.action_noise_sigma=0"]).action_noise_sigma == 0
    kwargs = make_learner_config("sb3-ppo", ["learner.net_arch=8,8"]).sb3_kwargs()
    assert kwargs["policy_kwargs"] == {"net_arch": {"pi": [8, 8], "vf": [8, 8]}}


@pytest.mark.parametrize(
    ("algorithm", "item", "words"),
    [
        ("sb3-sac", "learner.bogus=1", ("learner.bogus", "bogus=1")),
        ("sb3-sac", "learner.batch_size=abc", ("learner.batch_size", "'abc'")),
        ("sb3-sac", "learner.gamma=1.5", ("learner.gamma", "1.5")),
        ("sb3-sac", "learner.tau=0", ("learner.tau", "0")),
        ("sb3-sac", "learner.learning_rate=nan", ("learner.learning_rate", "'nan'")),
        ("sb3-sac", "learner.ent_coef=-1", ("learner.ent_coef", "'-1'")),
        ("sb3-sac", "learner.net_arch=[0,4]", ("learner.net_arch", "(0, 4)")),
        ("sb3-td3", "learner.policy_delay=0", ("learner.policy_delay", "0")),
        ("sb3-ppo", "learner.batch_size=4096", ("learner.batch_size", "4096")),
        ("sb3-ppo", "learner.device=tpu", ("learner.device", "'tpu'")),
        ("sb3-sac", "batch_size=3", ("learner.KEY=VALUE", "batch_size=3")),
        ("sb3-sac", "learner.batch_size", ("learner.KEY=VALUE",)),
    ],
)
def test_bad_overrides_name_the_key_and_value(algorithm, item, words):
    with pytest.raises(ValueError) as err:
        make_learner_config(algorithm, [item])
    for word in words:
        assert word in str(err.value), f"{word!r} missing from {err.value}"


def test_unknown_algorithm_and_bad_settings_raise():
    with pytest.raises(ValueError, match="sb3-a2c"):
        make_learner_config("sb3-a2c")
    with pytest.raises(ValueError, match=r"run\.eval_episodes.*0"):
        RunSettings(eval_episodes=0).validate()
    with pytest.raises(ValueError, match=r"total_steps.*-5"):
        train("sb3-sac", out_dir="unused", total_steps=-5)


# ----------------------------------------------------------- radius buckets
def test_success_by_radius_matches_a_hand_made_table():
    radius_mm = [0.0, 2.5, 2.6, 4.0, 5.0, 7.0, 10.0, 12.0, 14.1, math.nan]
    success = [True, False, True, True, True, False, True, False, False, True]
    got = success_by_radius(np.array(radius_mm) * 1e-3, success)
    # By hand: ≤2.5: {0, 2.5} 1/2; ≤5: + {2.6, 4, 5} 4/5; ≤10: + {7, 10} 5/7; total 6/10.
    assert {k: (v["successes"], v["episodes"]) for k, v in got.items()} == {
        "le_2.5mm": (1, 2),
        "le_5mm": (4, 5),
        "le_10mm": (5, 7),
        "total": (6, 10),
    }
    assert got["le_10mm"]["success_rate"] == pytest.approx(5 / 7)
    empty = success_by_radius([0.02], [True])
    assert math.isnan(empty["le_2.5mm"]["success_rate"]) and empty["total"]["success_rate"] == 1
    with pytest.raises(ValueError, match="radius"):
        success_by_radius([-1e-3], [True])


def test_summarize_counts_skills_of_successful_episodes_only():
    rows = [
        {"success": True, "episode_length": 3, "episode_return": -1.0, "hole_radius_m": 0.001},
        {"success": True, "episode_length": 5, "episode_return": -2.0, "hole_radius_m": 0.006},
        {"success": False, "episode_length": 15, "episode_return": -9.0, "hole_radius_m": 0.012},
    ]
    s = summarize(rows)
    assert s["mean_skills_used"] == 4.0 and s["mean_episode_length"] == pytest.approx(23 / 3)
    assert s["success_rate"] == pytest.approx(2 / 3) and s["mean_return"] == -4.0
    assert s["success_by_radius"]["le_5mm"]["success_rate"] == 1.0


# ------------------------------------------------------------ runs on Reach
@pytest.fixture(scope="module")
def sac_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sac") / "run"
    result = _run("sb3-sac", out, 120, overrides=TINY_OFF_POLICY)
    return out, result


def test_progress_csv_is_well_formed(sac_run):
    out, result = sac_run
    with open(out / "progress.csv") as f:
        header = f.readline().strip().split(",")
    assert tuple(header) == COLUMNS
    rows = _rows(out / "progress.csv")
    assert len(rows) == result["episodes"] >= 120 // HORIZON
    steps = [int(r["steps"]) for r in rows]
    lengths = [int(r["episode_length"]) for r in rows]
    assert [int(r["episodes"]) for r in rows] == list(range(1, len(rows) + 1))
    assert steps == list(np.cumsum(lengths)), "step must be the env steps at each episode's end"
    for r in rows:
        # Reach ends early only on success, so success ⇔ length < HORIZON.
        assert (r["success"] == "1") == (int(r["episode_length"]) < HORIZON), r
        assert float(r["return"]) <= 0 and 0 <= float(r["max_radial_force"]) <= 1
        assert r["max_contact_force"] == "", "the one NaN convention: an empty cell"
        trained = int(r["steps"]) > 10 + int(r["episode_length"])  # learning_starts = 10
        losses = named_values(r)
        for key in ("actor_loss", "critic_loss", "ent_coef", "ent_coef_loss"):
            assert math.isfinite(losses[key]) if trained else True, (key, r)
        assert math.isfinite(float(r["updates_per_s"])) if trained else True, r
    evals = _rows(out / "evaluations.csv")
    assert [int(r["step"]) for r in evals] == [50, 100] and result["evaluations"] == 2
    episodes = _rows(out / "evaluation_episodes.csv")
    assert [int(r["seed"]) for r in episodes] == [5, 6, 7] * 2, "fixed evaluation seeds"
    first, second = episodes[:3], episodes[3:]
    assert [r["hole_radius_m"] for r in first] == [r["hole_radius_m"] for r in second]


def test_checkpoints_are_complete_directories(sac_run):
    out, result = sac_run
    root = out / "checkpoints"
    episode_ends = {int(r["steps"]) for r in _rows(out / "progress.csv")}
    names = sorted(p.name for p in root.iterdir())
    assert not [n for n in names if n.startswith(".")], f"temporary leftovers: {names}"
    assert len(names) <= 3 and result["checkpoint"] == str(root / names[-1])
    for name in names:
        files = {p.name for p in (root / name).iterdir()}
        assert files == {"model.zip", "replay_buffer.pkl", "state.json"}, (name, files)
        state = ckpt.read_state(root / name)
        assert int(name.removeprefix("step_")) == state["num_timesteps"]
        # Exact exactly when taken at an episode end, i.e. at the step of a progress row.
        assert state["exact_resume"] == (state["num_timesteps"] in episode_ends), state
        assert state["counters"]["rows_progress"] == sum(
            s <= state["num_timesteps"] for s in episode_ends
        )


def test_checkpoint_write_is_atomic(tmp_path):
    """A failure half-way through leaves the previous checkpoint as the newest one."""

    class FakeModel:
        num_timesteps = 10
        action_space = gym.spaces.Box(-1, 1, (1,))

        def save(self, path):
            Path(path).write_bytes(b"weights")

        def save_replay_buffer(self, path):
            Path(path).write_bytes(b"half")
            if self.num_timesteps == 20:
                raise OSError("disk full")

    model = FakeModel()
    first = ckpt.save_checkpoint(
        root=tmp_path, model=model, state={"n": 1}, with_replay=True, keep=5
    )
    model.num_timesteps = 20
    with pytest.raises(OSError, match="disk full"):
        ckpt.save_checkpoint(root=tmp_path, model=model, state={"n": 2}, with_replay=True, keep=5)
    assert ckpt.latest_checkpoint(tmp_path) == first and ckpt.read_state(first) == {"n": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == [first.name], "failed save leaves nothing"
    (tmp_path / ".tmp-step_0000000025-1").mkdir()  # as a killed process would leave it
    assert ckpt.latest_checkpoint(tmp_path) == first
    model.num_timesteps = 30
    third = ckpt.save_checkpoint(
        root=tmp_path, model=model, state={"n": 3}, with_replay=False, keep=1
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == [third.name], "prune keeps the newest"


@pytest.mark.parametrize(("algorithm", "cls"), [("sb3-sac", SAC), ("sb3-td3", TD3)])
def test_resume_after_a_crash_reproduces_the_uninterrupted_run(tmp_path, algorithm, cls):
    whole = _run(algorithm, tmp_path / "whole", 120, overrides=TINY_OFF_POLICY)
    with pytest.raises(KeyboardInterrupt):
        _run(algorithm, tmp_path / "cut", 120, overrides=TINY_OFF_POLICY, crash_at=95)
    assert len(_rows(tmp_path / "cut" / "progress.csv")) > 0
    resumed = _run(algorithm, tmp_path / "cut", 120, resume=True)
    start = ckpt.read_state(Path(resumed["resumed_from"]))
    assert 40 <= start["num_timesteps"] < 95 and start["exact_resume"]
    assert resumed["resume_exact"] is True and resumed["steps"] == whole["steps"] == 120
    a = _weights(Path(whole["checkpoint"]), cls)
    b = _weights(Path(resumed["checkpoint"]), cls)
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), f"{key} differs after resume"
    drop = set(TIMING_COLUMNS)  # wall-clock
    for name in ("progress.csv", "evaluations.csv", "evaluation_episodes.csv"):
        rows_a, rows_b = _rows(tmp_path / "whole" / name), _rows(tmp_path / "cut" / name)
        strip = [
            [{k: v for k, v in r.items() if k not in drop} for r in rows]
            for rows in (rows_a, rows_b)
        ]
        assert strip[0] == strip[1], f"{name} differs after resume"


def test_ppo_resume_continues_the_step_count(tmp_path):
    overrides = [
        "learner.n_steps=32",
        "learner.batch_size=16",
        "learner.net_arch=[8,8]",
        "learner.n_epochs=2",
    ]
    settings = _settings(checkpoint_every=32, eval_every=0)
    with pytest.raises(KeyboardInterrupt):
        _run("sb3-ppo", tmp_path / "ppo", 128, overrides=overrides, settings=settings, crash_at=80)
    latest = ckpt.latest_checkpoint(tmp_path / "ppo" / "checkpoints")
    state = ckpt.read_state(latest)
    assert state["num_timesteps"] == 64, "PPO checkpoints between rollouts of n_steps = 32"
    assert {p.name for p in latest.iterdir()} == {"model.zip", "state.json"}
    before = _weights(latest, PPO)
    resumed = _run("sb3-ppo", tmp_path / "ppo", 128, settings=settings, resume=True)
    assert resumed["steps"] == 128 and resumed["resumed_from"] == str(latest)
    after = _weights(Path(resumed["checkpoint"]), PPO)
    assert any(not torch.equal(before[k], after[k]) for k in before), "PPO did not update"
    rows = _rows(tmp_path / "ppo" / "progress.csv")
    assert int(rows[-1]["steps"]) <= 128 and all(
        int(b["steps"]) > int(a["steps"]) for a, b in zip(rows, rows[1:], strict=False)
    )
    assert any(math.isfinite(named_values(r).get("value_loss", math.nan)) for r in rows)


def test_evaluate_run_is_deterministic_and_consistent(sac_run):
    out, _ = sac_run
    first = evaluate_run(out, 4, 11)
    second = evaluate_run(out, 4, 11)
    assert [r["seed"] for r in first["table"]] == [11, 12, 13, 14]
    assert first["table"] == second["table"], "same checkpoint, same seeds: same episodes"
    table = first["table"]
    expect = success_by_radius([r["hole_radius_m"] for r in table], [r["success"] for r in table])
    assert first["success_by_radius"] == expect
    assert first["success_rate"] == pytest.approx(np.mean([r["success"] for r in table]))
    env = gym.make(REACH_ID)
    _, info = env.reset(seed=11)
    assert table[0]["hole_radius_m"] == pytest.approx(float(np.hypot(*info["hole_offset"])))
    with pytest.raises(ValueError, match="episodes"):
        evaluate_run(out, 0, 0)
    with pytest.raises(ValueError, match="run.json"):
        evaluate_run(out / "checkpoints", 1, 0)


def test_existing_run_needs_resume_and_resume_must_agree(sac_run):
    out, _ = sac_run
    with pytest.raises(ValueError, match="already holds a run"):
        _run("sb3-sac", out, 10)
    with pytest.raises(ValueError, match="algorithm 'sb3-td3'"):
        _run("sb3-td3", out, 10, resume=True)


# -------------------------------------------------------------- Skill-v0
@pytest.mark.training
def test_sac_on_skill_env_30_skills_finite_and_resumable(tmp_path):
    """30 skill executions of sb3-sac on Skill-v0; resume from the newest exact checkpoint.

    The resume replays two skills from a checkpoint at an episode end: the
    Drake env's reset must reproduce the stored observation (resume_exact).
    """
    overrides = ["learner.learning_starts=10", "learner.batch_size=16", "learner.buffer_size=1000"]
    settings = RunSettings(checkpoint_every=10, keep_checkpoints=5, eval_every=0)
    t0 = time.perf_counter()
    kw = dict(out_dir=tmp_path / "skill", seed=0, settings=settings)
    result = train("sb3-sac", total_steps=30, learner_overrides=overrides, **kw)
    t_train = time.perf_counter() - t0
    rows = _rows(tmp_path / "skill" / "progress.csv")
    assert result["steps"] == 30 and rows, "at least one finished episode"
    trained = [r for r in rows if int(r["steps"]) > 10 + int(r["episode_length"])]
    assert trained, "no episode after learning_starts"
    for r in trained:
        for key in ("actor_loss", "critic_loss", "ent_coef"):
            assert math.isfinite(named_values(r)[key]), (key, r)
    for r in rows:
        assert math.isfinite(float(r["max_radial_force"])) and float(r["return"]) <= 0
    root = tmp_path / "skill" / "checkpoints"
    exact = [p for p in ckpt.list_checkpoints(root) if ckpt.read_state(p)["exact_resume"]]
    assert exact, "no checkpoint at an episode end"
    for later in ckpt.list_checkpoints(root):
        if later.name > exact[-1].name:
            shutil.rmtree(later)
    step0 = ckpt.read_state(exact[-1])["num_timesteps"]
    resumed = train("sb3-sac", total_steps=step0 + 2, resume=True, **kw)
    assert resumed["steps"] == step0 + 2 and resumed["resumed_from"] == str(exact[-1])
    assert resumed["resume_exact"] is True, "Drake reset did not reproduce the checkpoint"
    again = _rows(tmp_path / "skill" / "progress.csv")
    drop = set(TIMING_COLUMNS)
    same = [{k: v for k, v in r.items() if k not in drop} for r in again]
    first = [{k: v for k, v in r.items() if k not in drop} for r in rows[: len(again)]]
    assert same == first, "resumed episodes differ from the uninterrupted ones"
    print(
        f"Skill-v0 sb3-sac: 30 skills in {t_train:.0f} s; resume from step {step0} "
        f"+2 skills, {len(again)} rows; total {time.perf_counter() - t0:.0f} s"
    )


@pytest.mark.parametrize("damage", ["model.zip", "state.json", "replay_buffer.pkl"])
def test_damaged_newest_checkpoint_is_named_and_resume_uses_the_previous(tmp_path, damage):
    out = tmp_path / "run"
    _run("sb3-sac", out, 90, overrides=TINY_OFF_POLICY)
    *_, previous, newest = ckpt.list_checkpoints(out / "checkpoints")
    path = newest / damage
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    if damage == "state.json":
        with pytest.raises(ValueError, match="damaged checkpoint file .*state.json"):
            ckpt.read_state(newest)
    if damage == "model.zip":
        shutil.rmtree(out / "final")  # evaluate loads final/ first; without it the newest
        with pytest.raises(ValueError, match=f"damaged checkpoint file '{path}': SB3 load failed"):
            evaluate_run(out, episodes=1, seed=0)
    warnings = []
    resumed = _run("sb3-sac", out, 100, resume=True, warn=warnings.append)
    assert resumed["resumed_from"] == str(previous) and resumed["steps"] == 100
    assert len(warnings) == 1 and str(path) in warnings[0] and str(previous) in warnings[0]
