"""The Gymnasium environments (omms.envs): the checker, determinism, the loop they drive."""
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import subprocess  # noqa: E402
import sys  # noqa: E402

import omms.envs  # noqa: E402,F401  (asking for the environments registers them)
from omms import scenario as sc  # noqa: E402
from omms.sim import laws  # noqa: E402


def test_import_omms_registers_nothing_and_make_finds_them_by_module():
    code = ("import gymnasium, omms; assert 'omms/Paper-v0' not in gymnasium.registry; "
            "env = gymnasium.make('omms.envs:omms/Paper-v0', duration=0.1); "
            "print(env.unwrapped.__class__.__name__)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "OMMSEnv"


def test_registered_when_asked_for_and_passes_the_checker():
    env = gymnasium.make("omms/Paper-v0", duration=1.0)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (21,) and env.action_space.shape == (6,)


def _episode(env, seed, policy, steps):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(policy(obs))
        out.append(np.append(obs, r))
        if term or trunc:
            break
    return out, term, trunc, info


def test_same_seed_same_episode_other_seed_other_friction():
    env = gymnasium.make("omms/Paper-v0", duration=0.5)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, 6) * [0.05, 0.05, 0.05, 5, 5, 5] for _ in range(50)]
    it = iter(actions)
    a = _episode(env, 7, lambda o: next(it), 50)[0]
    it = iter(actions)
    b = _episode(env, 7, lambda o: next(it), 50)[0]
    it = iter(actions)
    c = _episode(env, 8, lambda o: next(it), 50)[0]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_the_paper_law_as_an_agent_follows_the_path_and_truncates_at_the_end():
    """Oracle: omms.simulate with the same law; the agent's observations are its inputs."""
    env = gymnasium.make("omms/Paper-v0", duration=3.0).unwrapped
    law = laws.PaperLaw()
    s = sc.load("paper")
    law.reset(laws.Model(*_model(s)), 0.01)

    def policy(o):
        y, ref = env._observe()
        cmd = law.step(0.0, y, ref)
        return np.array((*cmd.tau, *cmd.u))
    steps, term, trunc, info = _episode(env, 0, policy, 1000)
    assert trunc and not term and len(steps) == 301
    r = omms.simulate(s, duration=3.0)
    # Every column but the paper's log, which an agent does not write (NaN).
    from omms.kernels.records import COLUMNS, PaperLog
    cols = [i for i, c in enumerate(COLUMNS) if c not in PaperLog._fields]
    np.testing.assert_array_equal(env._out.T[:300, cols], r.data[:300, cols])
    assert np.all(np.isnan(np.delete(env._out.T[:300], cols, axis=1)))
    assert steps[-1][-1] > 0.1              # the reward at the end, on the path


def _model(s):
    from omms.sim import pack
    ctl = pack.controller_record(s)
    return ctl.model, ctl.gains.theta_d, ctl.p_P, s.controller, False, s.engine


def test_losing_the_path_terminates():
    env = gymnasium.make("omms/Paper-v0", duration=5.0)
    steps, term, trunc, info = _episode(env, 0, lambda o: np.array([0, 0, 0, 24.0, -24, 24]),
                                        500)
    assert term and not trunc and info["status"] == "lost tracking"
    assert max(abs(info["e_true"][0]), abs(info["e_true"][1])) > 0.05


def test_the_twin_environment_steps():
    pytest.importorskip("mujoco")
    env = gymnasium.make("omms/PaperTwin-v0", duration=0.1)
    obs, _ = env.reset(seed=1)
    for _ in range(10):
        obs, r, term, trunc, info = env.step(np.zeros(6))   # no torque: the arm sags
    assert trunc and not term and np.all(np.isfinite(obs)) and 0.0 < r <= 1.0
    assert info["e_true"][0] < -0.015      # 19.4 mm after 0.1 s without torque
