"""policy_system + add_learned_controller: the env's episode, bitwise, in a plain Drake Simulator.

Ground truth is the env itself: each run is trained for a handful of steps in
a tmp folder, one seeded episode runs through ``load_trained``'s env and
policy (what ``precise-insert evaluate`` runs), and the same seed runs through
a diagram built from the station, :func:`add_learned_controller` and
:func:`policy_system`. The plant state (q, v) after every policy step must be
equal bitwise: the diagram holds the same floating-point operations in the
same order, so any difference is a wiring or timing error, not round-off.
"""

import json

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from precise_insert.envs.learned_controller import add_learned_controller
from precise_insert.learning import LearnedPolicySystem, policy_system
from precise_insert.learning.runs import RunSpec, build_run, load_trained, write_spec
from precise_insert.station import add_insertion_station

SEED = 11
RUNS = {
    # seed 000: DQfD on the discrete stage env (micro_peg), modulated steps
    "dqfd": (dict(max_episode_steps=12, learner={"torso": "mlp", "mlp_hidden": [8]},
                  loop={"learning_starts": 4, "batch_size": 4,
                        "learning_starts_episodes": 0}), 10),
    # seed 002: recurrent TD3 residual over the decaying blend (frame_insert), window 3
    "td3-recurrent": (dict(max_episode_steps=10, learner={
        "input_fc": [8], "lstm": 4, "output_fc": [8], "hidden": [8, 8, 8, 8], "window": 3},
        loop={"learning_starts": 4, "batch_size": 4, "random_steps": 2}), 8),
    # seed 004: DDPG residual torques over the hybrid controller (shaft_bearing); its steps
    # 9-11 are "late" ones (test_the_episodes_cover_steps_where_k_times_T_would_differ)
    "ddpg": (dict(max_episode_steps=12, learner={"hidden": [8, 8]},
                  loop={"learning_starts": 4, "batch_size": 4}), 8),
    # seed 004: the Qgraph-bounded DDPG on the same hybrid
    "qg-ddpg": (dict(max_episode_steps=5, learner={"hidden": [8, 8]},
                     loop={"learning_starts": 4, "batch_size": 4}), 6),
    # seed 002's task order (issue 30): the goal drawn first, the start 10 cm above it, then the
    # F/T sensor's episode seed (a sensed wrench), as EnvWiring.start repeats it
    "td3-recurrent-start-above": (dict(
        algorithm="td3-recurrent", max_episode_steps=6,
        overrides=["estimation.wrench_source=sensed"],
        env={"start_above_goal": 0.1,
             "termination": {"workspace_radius": 0.12, "workspace_height": 0.2}},
        learner={"input_fc": [8], "lstm": 4, "output_fc": [8], "hidden": [8, 8, 8, 8],
                 "window": 2},
        loop={"learning_starts": 4, "batch_size": 4, "random_steps": 2}), 6),
    # seed 001: NAF over a GMR base's force-dependent stage steps (pin_header)
    "naf": (dict(max_episode_steps=6, gmr_policy="{gmr}", learner={"hidden": [8, 8]},
                 loop={"learning_starts": 4, "batch_size": 4}), 8),
}


def _gmr_file(folder):
    """A GMR over [a, s]: a = [0, 0, −30 µm] + 0.5 µm/N · f (one Gaussian, known gain)."""
    from precise_insert.policies.gmr import GmrPolicy

    cov = np.zeros((6, 6))
    cov[:3, :3], cov[3:, 3:] = 1e-10 * np.eye(3), np.eye(3)
    cov[:3, 3:] = cov[3:, :3] = 5e-7 * np.eye(3)
    policy = GmrPolicy.from_mixture(weights=[1.0], means=[[0, 0, -30e-6, 0, 0, 0]],
                                    covariances=[cov], dim_a=3)
    return str(policy.save(folder / "gmr.npz"))


@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory):
    dirs = {}
    for name, (settings, steps) in RUNS.items():
        out = tmp_path_factory.mktemp(name)
        if settings.get("gmr_policy") == "{gmr}":
            settings = {**settings, "gmr_policy": _gmr_file(out)}
        settings = {"algorithm": name, **settings}
        spec = RunSpec(seed=3, buffer_size=200, **settings)
        run = build_run(spec)
        write_spec(spec, out)
        run.trainer(out, overwrite=True).learn(steps)
        run.env.close()
        dirs[name] = out
    return dirs


def _state(handles, context):
    return handles.plant.GetPositionsAndVelocities(handles.plant.GetMyContextFromRoot(context))


def _env_episode(run_dir):
    """(plant states after reset and after each step, the step end times, the actions)."""
    trained = load_trained(run_dir)
    env, policy = trained.env, trained.policy
    obs, info = env.reset(seed=SEED)
    policy.reset(info)
    sim = env.unwrapped.sim
    states, times, actions = [_state(sim.handles, sim.context)], [], []
    while True:
        action = policy.act(obs, info)
        actions.append(np.asarray(action))
        obs, _, terminated, truncated, info = env.step(action)
        states.append(_state(sim.handles, sim.context))
        times.append(sim.time)
        if terminated or truncated:
            break
    env.close()
    return np.array(states), times, actions


def _diagram(run_dir):
    policy = policy_system(run_dir)
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=policy.scenario)
    learned = add_learned_controller(builder=builder, station=station, policy_system=policy,
                                     scenario=policy.scenario)
    simulator = Simulator(builder.Build())
    return policy, station, learned, simulator


def _diagram_episode(run_dir, times):
    policy, station, learned, simulator = _diagram(run_dir)
    learned.start_episode(simulator, seed=SEED)
    states = [_state(station, simulator.get_context())]
    for t in times:
        simulator.AdvanceTo(t)
        states.append(_state(station, simulator.get_context()))
    return np.array(states), policy, learned, simulator


@pytest.mark.parametrize("name", sorted(RUNS))
def test_diagram_episode_equals_the_env_episode_bitwise(run_dirs, name):
    env_states, times, _ = _env_episode(run_dirs[name])
    states, policy, _, simulator = _diagram_episode(run_dirs[name], times)
    assert len(times) >= 2, f"{name}: the env episode ended after {len(times)} step(s)"
    moved = np.abs(env_states[-1] - env_states[0]).max()
    assert moved > 1e-5, f"{name}: the robot did not move ({moved!r}); the test would be vacuous"
    diff = np.abs(states - env_states).max(axis=1)
    bad = np.flatnonzero(diff)
    assert not bad.size, (f"{name}: diagram state differs from the env's from policy step "
                          f"{bad[0]} on (max |Δ| per step {diff.tolist()})")
    ctx = policy.GetMyContextFromRoot(simulator.get_context())
    assert policy.steps(ctx) == len(times), (
        f"{name}: the policy acted {policy.steps(ctx)} times over {len(times)} env steps")


def _ticks_where_k_T_differs(period: float, control_period: float, steps: int) -> list[int]:
    """Policy steps k whose first controller tick at/after the env's t_k (the accumulated
    AdvanceTo target) is not the first one at/after k·T (a plain periodic event's time)."""
    t, out = 0.0, []
    for k in range(1, steps + 1):
        t = t + period
        tick = round(k * period / control_period) * control_period
        if (tick >= t) != (tick >= k * period):
            out.append(k)
    return out


@pytest.mark.parametrize("name", ["dqfd", "ddpg"])
def test_the_episodes_cover_steps_where_k_times_T_would_differ(run_dirs, name):
    """The bitwise tests are not vacuous on timing: these episodes hold steps where a policy
    event at k·T would act one controller tick away from the env (policy_system acts at the
    env's instants instead)."""
    system = policy_system(run_dirs[name])
    _, times, _ = _env_episode(run_dirs[name])
    differ = _ticks_where_k_T_differs(system.policy_period, system.scenario.control_period,
                                      len(times) - 1)
    assert differ, (f"{name}: no step of the {len(times)}-step episode separates k·T from the "
                    f"env's t_k; lengthen it")


def test_the_policy_output_is_the_env_action_in_si_units(run_dirs):
    """td3-recurrent: action_commanded after step k = the learner's action k × residual_limit."""
    run_dir = run_dirs["td3-recurrent"]
    _, times, actions = _env_episode(run_dir)
    policy, _, learned, simulator = _diagram(run_dir)
    learned.start_episode(simulator, seed=SEED)
    limit = np.asarray(load_trained(run_dir).env.unwrapped.base_policy.limit)
    out = policy.get_output_port(0)
    for k, t in enumerate([0.0, *times[:-1]]):
        simulator.AdvanceTo(t + 1e-9)  # just past the policy instant
        got = out.Eval(policy.GetMyContextFromRoot(simulator.get_context()))
        want = np.clip(np.asarray(actions[k], float), -1, 1) * limit
        assert np.array_equal(got, want), f"step {k}: action_commanded {got} != {want} (SI)"


def test_restarting_or_restoring_the_context_restarts_the_recurrent_window(run_dirs):
    """The window and the clock are Context state: a second start_episode, or a context
    saved mid-episode and restored, replays the same trajectory bitwise."""
    run_dir = run_dirs["td3-recurrent"]
    env_states, times, _ = _env_episode(run_dir)
    policy, station, learned, simulator = _diagram(run_dir)
    for _ in range(2):  # the second episode must not see the first one's window
        learned.start_episode(simulator, seed=SEED)
        for t in times:
            simulator.AdvanceTo(t)
        final = _state(station, simulator.get_context())
        assert np.array_equal(final, env_states[-1]), "a restarted episode left the env's path"
    learned.start_episode(simulator, seed=SEED)
    simulator.AdvanceTo(times[2])
    saved = simulator.get_context().Clone()
    simulator.AdvanceTo(times[-1])
    first = _state(station, simulator.get_context())
    simulator.get_mutable_context().SetTimeStateAndParametersFrom(saved)
    simulator.Initialize()
    simulator.AdvanceTo(times[-1])
    again = _state(station, simulator.get_context())
    assert np.array_equal(first, again), "a restored mid-episode context did not replay"


def test_bad_run_dirs_and_checkpoints_are_named(tmp_path, run_dirs):
    with pytest.raises(ValueError, match="no run.json"):
        policy_system(tmp_path)
    toy = tmp_path / "toy"
    toy.mkdir()
    (toy / "run.json").write_text(json.dumps({"algorithm": "td3", "env_id": "Pendulum-v1"}))
    with pytest.raises(ValueError, match="Pendulum-v1"):
        policy_system(toy)
    with pytest.raises(ValueError, match="checkpoint 'nope' is not a checkpoint"):
        policy_system(run_dirs["dqfd"], checkpoint="nope")
    with pytest.raises(TypeError, match="checkpoint must be"):
        policy_system(run_dirs["dqfd"], checkpoint=1.5)
    system = policy_system(run_dirs["dqfd"], checkpoint="final")
    assert isinstance(system, LearnedPolicySystem) and system.info["weights"].endswith("final")
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=system.scenario)
    with pytest.raises(TypeError, match="policy_system must be a LeafSystem"):
        add_learned_controller(builder=builder, station=station, policy_system=object(),
                               scenario=system.scenario)


def _cli(*args):
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root), OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "precise_insert.cli", *args], cwd=root, env=env,
                          capture_output=True, text=True, timeout=300)


def _meshcat_paths(html: str) -> set[str]:
    """Meshcat paths the recording's (base64 msgpack) commands touch."""
    import base64
    import re

    blobs = [base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html)]
    return {m.decode() for b in blobs for m in re.findall(rb"/drake/[A-Za-z0-9_+./]+", b)}


def test_evaluate_html_records_the_first_episode_with_its_contact_forces(run_dirs, tmp_path):
    """ddpg on shaft_bearing touches the bearing in its 6 steps (radial force > 0): the
    recording holds the scene, an animation and hydroelastic contact-force arrows."""
    out = tmp_path / "episode.html"
    done = _cli("evaluate", str(run_dirs["ddpg"]), "--episodes", "1", "--html", str(out),
                "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["html"] == str(out) and out.stat().st_size > 100_000, (
        f"no recording written: {result.get('html')!r}, {out.stat().st_size} bytes")
    assert result["max_radial_force"] > 0, "the episode never touched: no force to show"
    html = out.read_text()
    paths = _meshcat_paths(html)
    assert "animation" in html, "the HTML holds no recorded animation"
    assert any(p.startswith("/drake/illustration/peg") for p in paths), sorted(paths)[:20]
    forces = [p for p in paths if p.startswith("/drake/contact_forces/") and "force_C_W" in p]
    assert forces, f"no contact force arrows in the recording: {sorted(paths)[:20]}"


def test_evaluate_html_refuses_an_unwritable_file_before_the_run(run_dirs, tmp_path):
    done = _cli("evaluate", str(run_dirs["dqfd"]), "--html", str(tmp_path / "no" / "x.html"))
    assert done.returncode == 2 and "--html" in done.stderr, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr


def test_readme_diagram_example_runs_and_logs_the_episode_contact_force(run_dirs, tmp_path):
    """The README's policy-system example, on a copy of the ddpg run at runs/ddpg: it plots the
    contact force, and its peak is at least evaluate's max contact force of that episode (the
    logger samples every simulator step of the same trajectory, and runs to the time limit)."""
    import re
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from precise_insert.learning.rollout import rollout

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "policy_system(" in b]
    assert len(blocks) == 1, "README must hold one policy_system example"
    assert len(blocks[0].strip().splitlines()) <= 30, "the README example grew past ~20 lines"
    shutil.copytree(run_dirs["ddpg"], tmp_path / "runs" / "ddpg")
    done = subprocess.run([sys.executable, "-c", blocks[0]], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    peak = float(re.search(r"peak contact force \[N\]: ([-0-9.e]+)", done.stdout).group(1))
    assert (tmp_path / "contact_force.png").stat().st_size > 1000, "no plot written"
    trained = load_trained(run_dirs["ddpg"])
    row = rollout(trained.env, trained.policy, seed=trained.seeds(1)[0])
    trained.env.close()
    assert row["max_contact_force"] > 0 and peak >= row["max_contact_force"], (
        f"logged peak {peak} N below the env episode's max contact force "
        f"{row['max_contact_force']} N")
