"""The grid worlds as Gymnasium environments: the API checker, and the same episodes as
`phaserl eval --random` for the same seed."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import phaserl
from phaserl import _phaserl

WORLDS = [
    ("phaserl/FreewayOnRamp-v0", {"setting": "8:8,pi:0"}, ["--env", "freeway", "--setting", "8:8,pi:0"]),
    ("phaserl/FreewayOnRamp-v0", {"setting": "4:8,0:0"}, ["--env", "freeway", "--setting", "4:8,0:0"]),
    ("phaserl/FlyingWithWind-v0", {"p_wind": 0.6, "directions": 8}, ["--env", "wind", "--p-wind", "0.6", "--directions", "8"]),
    ("phaserl/FlyingWithWind-v0", {"p_wind": 0.3, "directions": 4}, ["--env", "wind", "--p-wind", "0.3", "--directions", "4"]),
]


@pytest.mark.parametrize("env_id,kwargs,_", WORLDS)
def test_check_env(env_id, kwargs, _):
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=5)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert 0.0 <= info["phase"] < 2 * np.pi


@pytest.mark.parametrize("env_id,kwargs,flags", WORLDS)
def test_random_episodes_match_cli(env_id, kwargs, flags, cli_json):
    seed, episodes = 3, 6
    (want,) = cli_json("eval", "--random", *flags, "--episodes", str(episodes), "--seed", str(seed), "--json")
    env = gym.make(env_id, **kwargs)
    actions = iter(_phaserl.random_actions(seed, env.action_space.n, 200_000))
    lengths, returns = [], []
    env.reset(seed=seed)
    for e in range(episodes):
        if e > 0:
            env.reset()
        n, ret = 0, 0.0
        while True:
            _, reward, terminated, truncated, _ = env.step(next(actions))
            n, ret = n + 1, ret + reward
            if terminated or truncated:
                break
        lengths.append(n)
        returns.append(ret)
    assert sum(lengths) / episodes == want["mean_steps"]
    assert sum(returns) / episodes == pytest.approx(want["mean_return"], rel=0, abs=1e-9)


def test_same_seed_same_episode():
    a = phaserl.FlyingWithWind()
    b = gym.make("phaserl/FlyingWithWind-v0")
    oa, _ = a.reset(seed=9)
    ob, _ = b.reset(seed=9)
    assert np.array_equal(oa, ob)
    for t in range(50):
        ra = a.step(t % 5)
        rb = b.step(t % 5)
        assert np.array_equal(ra[0], rb[0]) and ra[1:4] == rb[1:4] and ra[4] == rb[4]
        if ra[2] or ra[3]:
            break


def test_bad_arguments():
    with pytest.raises(ValueError, match="setting"):
        phaserl.FreewayOnRamp(setting="nonsense")
    env = phaserl.FreewayOnRamp()
    env.reset(seed=1)
    with pytest.raises(ValueError, match="not in"):
        env.step(7)


@pytest.mark.parametrize("env_id", ["phaserl/FreewayOnRamp-v0", "phaserl/FlyingWithWind-v0"])
@pytest.mark.parametrize("mode", ["ansi", "rgb_array"])
def test_render_modes_pass_check_env(env_id, mode):
    env = gym.make(env_id, render_mode=mode)
    assert mode in env.metadata["render_modes"]
    check_env(env.unwrapped)
    env.reset(seed=4)
    frame = env.render()
    if mode == "ansi":
        rows = frame.splitlines()
        assert len(rows) == 12 and all(len(r) == 12 for r in rows), frame
        assert frame.count("A") == 1 and frame.count("#") == 4, frame
        assert rows[0][0] == "1" and rows[0][-1] == "2", frame
    else:
        assert frame.dtype == np.uint8 and frame.shape == (12 * 16, 12 * 16, 3)
    # The picture follows the agent: a step that moves it changes the frame.
    def key(f):
        return f if isinstance(f, str) else f.tobytes()

    frames = {key(env.render())}
    for a in range(5):
        env.step(a)
        frames.add(key(env.render()))
    assert len(frames) > 1


def test_gymnasium_imports_phaserl_itself_with_the_module_prefix():
    """In a fresh interpreter, with no import of phaserl: Gymnasium 1.x reads no plugin entry
    points, and its own way to reach a package's environments is `module:id`, which imports
    the module before looking the id up."""
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym\n"
        "env = gym.make('phaserl:phaserl/FreewayOnRamp-v0', render_mode='ansi')\n"
        "from gymnasium.utils.env_checker import check_env\n"
        "check_env(env.unwrapped)\n"
        "env.reset(seed=1)\n"
        "print(env.render().count('A'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "1"

