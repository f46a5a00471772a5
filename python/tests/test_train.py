"""phaserl.train on Gymnasium environments: the run folder, determinism, errors, and learning."""

import math

import gymnasium as gym
import numpy as np
import pytest

import phaserl


def greedy_return(policy, env_id, episodes, seed, phase=None, **make):
    env = gym.make(env_id, **make)
    total = 0.0
    for e in range(episodes):
        obs, info = env.reset(seed=seed + e)
        done = False
        while not done:
            p = None if phase is None else phase(obs, info) % (2 * math.pi)
            _, action = policy.act(np.asarray(obs, dtype=np.float32), p)
            if isinstance(action, np.ndarray):
                action = action.astype(env.action_space.dtype)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            done = terminated or truncated
    return total / episodes


def pendulum_angle(obs, info):
    return math.atan2(obs[1], obs[0])


def test_run_folder_is_the_cli_s(tmp_path, cli):
    out = tmp_path / "run"
    seen = []
    r = phaserl.train(
        gym.make("phaserl/FreewayOnRamp-v0"),
        phase="phase",
        algo="dqn",
        variant="phase",
        steps=3000,
        seed=2,
        out=out,
        callback=seen.append,
    )
    assert (out / "policy.phrl").read_bytes() == r.policy_bytes
    lines = (out / "log.csv").read_text().splitlines()
    assert lines[0] == "episode,env_step,start_phase,steps,return"
    assert len(lines) - 1 == len(r.episodes) == len(seen) > 0
    assert seen[0].keys() == {"episode", "env_step", "start_phase", "steps", "return"}
    info = r.policy.info()
    assert info["variant"] == "phase" and info["provenance"]["environment"] == "phaserl/FreewayOnRamp-v0"
    assert "variant phase" in cli("inspect", str(out / "policy.phrl"))
    with pytest.raises(ValueError, match="already holds a run"):
        phaserl.train(gym.make("phaserl/FreewayOnRamp-v0"), phase="phase", steps=100, out=out)
    phaserl.train(gym.make("phaserl/FreewayOnRamp-v0"), phase="phase", steps=100, out=out, force=True)


@pytest.mark.parametrize(
    "make,flags",
    [
        ({"setting": "4:8,pi:0", "frames": 3}, ["--env", "freeway", "--setting", "4:8,pi:0"]),
    ],
)
def test_config_toml_is_the_one_the_cli_writes(tmp_path, cli, make, flags):
    """For the same settings, phaserl.train's config.toml is the CLI's, byte for byte."""
    py, cl = tmp_path / "py", tmp_path / "cli"
    phaserl.train(
        gym.make("phaserl/FreewayOnRamp-v0", **make),
        phase="phase",
        algo="dqn",
        variant="phase",
        k=5,
        steps=300,
        seed=3,
        out=py,
        lr=5e-4,
        gamma=0.95,
        huber=True,
    )
    cli(
        "train", *flags, "--algo", "dqn", "--variant", "phase", "--k", "5", "--steps", "300",
        "--seed", "3", "--lr", "5e-4", "--gamma", "0.95", "--huber", "--checkpoint-every", "0",
        "--quiet", "--out", str(cl),
    )
    want = (cl / "config.toml").read_text()
    assert "lr = 0.0005" in want and "huber = true" in want
    assert (py / "config.toml").read_text() == want


def test_same_seed_same_bytes():
    def run(seed):
        return phaserl.train(
            gym.make("Pendulum-v1"), phase=pendulum_angle, algo="td3", variant="phase",
            steps=600, seed=seed, hidden=(16, 16), learning_starts=200,
        )

    a, b, c = run(4), run(4), run(5)
    assert a.policy_bytes == b.policy_bytes
    assert [e["return"] for e in a.episodes] == [e["return"] for e in b.episodes]
    assert a.policy_bytes != c.policy_bytes


def test_errors_reach_the_caller():
    class Broken(gym.Wrapper):
        def step(self, action):
            if self.unwrapped._count >= 50:
                raise RuntimeError("the robot fell over")
            self.unwrapped._count += 1
            return self.env.step(action)

    env = gym.make("CartPole-v1")
    env.unwrapped._count = 0
    with pytest.raises(phaserl.EnvironmentFailure, match="step 51: the environment's step: "
                       "RuntimeError: the robot fell over") as e:
        phaserl.train(Broken(env), variant="np", steps=1000)
    assert isinstance(e.value.__cause__, RuntimeError)
    assert isinstance(e.value, phaserl.TrainingError)
    with pytest.raises(RuntimeError, match="callback says no"):
        phaserl.train(gym.make("CartPole-v1"), variant="np", steps=2000,
                      callback=lambda e: (_ for _ in ()).throw(RuntimeError("callback says no")))
    # The phase comes with every reset and step, so its failures name the step too, with the
    # original exception as their cause.
    with pytest.raises(phaserl.EnvironmentFailure, match="step 0: .*no 'phase' key") as e:
        phaserl.train(gym.make("CartPole-v1"), phase="phase", steps=100)
    assert isinstance(e.value.__cause__, KeyError)
    with pytest.raises(ValueError, match="reads a phase"):
        phaserl.train(gym.make("CartPole-v1"), variant="phase", steps=100)
    with pytest.raises(phaserl.EnvironmentFailure, match="not a finite number"):
        phaserl.train(gym.make("CartPole-v1"), phase=lambda o, i: float("nan"), steps=100)
    with pytest.raises(TypeError, match="Box actions"):
        phaserl.train(gym.make("CartPole-v1"), algo="td3", variant="np", steps=100)
    with pytest.raises(TypeError, match="Discrete actions"):
        phaserl.train(gym.make("Pendulum-v1"), algo="dqn", variant="np", steps=100)
    with pytest.raises(TypeError, match='no hyperparameter "actor_lr"'):
        phaserl.train(gym.make("CartPole-v1"), variant="np", steps=100, actor_lr=1e-3)
    with pytest.raises(ValueError, match="unknown variant"):
        phaserl.train(gym.make("CartPole-v1"), variant="nope", steps=100)
    with pytest.raises(ValueError, match="between 4 and 64"):
        phaserl.train(gym.make("CartPole-v1"), phase=lambda o, i: 0.0, k=2, steps=100)


KILL_AFTER_CHECKPOINT = """
import os, signal, sys
import gymnasium as gym
import phaserl

out = sys.argv[1]

def die_after_the_first_checkpoint(e):
    if e["env_step"] >= 800 and os.path.exists(os.path.join(out, "checkpoint.bin")):
        os.kill(os.getpid(), signal.SIGKILL)

phaserl.train(gym.make("Pendulum-v1"), **{settings}, out=out,
              callback=die_after_the_first_checkpoint)
"""

PENDULUM = dict(algo="td3", variant="np", steps=1500, seed=4, hidden=(32, 32),
                learning_starts=300, checkpoint_every=500, eval_every=500, eval_episodes=2)


def run_files(folder):
    names = ("policy.phrl", "log.csv", "eval.csv", "config.toml")
    return {name: (folder / name).read_bytes() for name in names}


def test_evaluations_during_training_leave_training_as_it_was(tmp_path):
    with_evals = tmp_path / "evals"
    r = phaserl.train(gym.make("Pendulum-v1"), **PENDULUM, out=with_evals)
    lines = (with_evals / "eval.csv").read_text().splitlines()
    assert [e["env_step"] for e in r.evaluations] == [600, 1000, 1500]
    assert lines[0] == "env_step,mean_return,mean_steps"
    # At the first episode start at or after every 500 steps (Pendulum's episodes are 200),
    # and at the end; two 200-step episodes each.
    assert [int(l.split(",")[0]) for l in lines[1:]] == [600, 1000, 1500]
    assert all(float(l.split(",")[2]) == 200.0 for l in lines[1:])
    without = tmp_path / "none"
    phaserl.train(gym.make("Pendulum-v1"), **dict(PENDULUM, eval_every=0), out=without)
    assert not (without / "eval.csv").exists()
    for name in ("policy.phrl", "log.csv"):
        assert (with_evals / name).read_bytes() == (without / name).read_bytes(), name


def test_a_killed_run_resumes_to_the_same_bytes(tmp_path):
    import subprocess
    import sys

    whole = tmp_path / "whole"
    phaserl.train(gym.make("Pendulum-v1"), **PENDULUM, out=whole)
    cut = tmp_path / "cut"
    script = KILL_AFTER_CHECKPOINT.replace("{settings}", repr(PENDULUM))
    r = subprocess.run([sys.executable, "-c", script, str(cut)], capture_output=True)
    assert r.returncode == -9, r.stderr.decode()
    assert (cut / "checkpoint.bin").exists() and not (cut / "policy.phrl").exists()
    seen = []
    phaserl.train(gym.make("Pendulum-v1"), **PENDULUM, out=cut, resume=True,
                  callback=lambda e: seen.append(e["env_step"]))
    # It went on from the checkpoint (at the episode start after step 500, or later), not from
    # the beginning.
    assert seen and min(seen) > 600, seen
    assert run_files(cut) == run_files(whole)


def test_dqn_stopped_by_its_callback_resumes_to_the_same_bytes(tmp_path):
    """The DQN loop's checkpoints: a run stopped by its own callback (after its first
    checkpoint) resumes to the bytes of one that ran through."""
    settings = dict(variant="np", steps=1500, seed=2, checkpoint_every=400, learning_starts=200)
    whole = tmp_path / "whole"
    phaserl.train(gym.make("CartPole-v1"), **settings, out=whole)
    cut = tmp_path / "cut"

    def stop(e):
        if e["env_step"] >= 900 and (cut / "checkpoint.bin").exists():
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        phaserl.train(gym.make("CartPole-v1"), **settings, out=cut, callback=stop)
    assert not (cut / "policy.phrl").exists()
    seen = []
    phaserl.train(gym.make("CartPole-v1"), **settings, out=cut, resume=True,
                  callback=lambda e: seen.append(e["env_step"]))
    assert min(seen) > 800, seen[:3]  # from the checkpoint after step 800, not from the start
    names = ("policy.phrl", "log.csv", "config.toml")
    assert {n: (cut / n).read_bytes() for n in names} == {n: (whole / n).read_bytes() for n in names}


class Faulty(gym.Wrapper):
    """Pendulum that goes wrong at one step: it raises, or gives NaN or the wrong shape."""

    def __init__(self, env, at, how):
        super().__init__(env)
        self.at, self.how, self.count = at, how, 0

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.count += 1
        if self.count == self.at:
            if self.how == "raise":
                raise OSError("the sensor is unplugged")
            obs = np.full(3, np.nan, np.float32) if self.how == "nan" else obs[:2]
        return obs, reward, terminated, truncated, info


@pytest.mark.parametrize("how, words", [
    ("raise", "OSError: the sensor is unplugged"),
    ("nan", "observation entry 0 is NaN"),
    ("shape", "gave 2 observation values"),
])
def test_a_faulty_environment_names_the_step_and_keeps_the_checkpoint(tmp_path, how, words):
    # Without evaluations, whose episodes would count among the wrapper's steps.
    settings = dict(PENDULUM, eval_every=0)
    out = tmp_path / how
    with pytest.raises(phaserl.EnvironmentFailure, match=f"step 700: .*{words}"):
        phaserl.train(Faulty(gym.make("Pendulum-v1"), 700, how), **settings, out=out)
    saved = (out / "checkpoint.bin").read_bytes()
    # The checkpoint of step 600 is whole: a sound environment resumes from it to the bytes of
    # a run that never failed.
    seen = []
    phaserl.train(gym.make("Pendulum-v1"), **settings, out=out, resume=True,
                  callback=lambda e: seen.append(e["env_step"]))
    assert min(seen) == 800, seen
    whole = tmp_path / "whole"
    phaserl.train(gym.make("Pendulum-v1"), **settings, out=whole)
    names = ("policy.phrl", "log.csv", "config.toml")
    assert {n: (out / n).read_bytes() for n in names} == {n: (whole / n).read_bytes() for n in names}
    assert saved


def test_resume_refuses_an_environment_that_its_seed_does_not_determine(tmp_path):
    class Unseeded(gym.Wrapper):
        def reset(self, seed=None, options=None):
            return self.env.reset(seed=None, options=options)

    # Evaluating during training puts the environment back with its seed: refused at once.
    with pytest.raises(phaserl.TrainingError, match="evaluation during training"):
        phaserl.train(Unseeded(gym.make("Pendulum-v1")), **PENDULUM, out=tmp_path / "eval")
    out = tmp_path / "run"
    cut = dict(PENDULUM, steps=700, eval_every=0)
    phaserl.train(Unseeded(gym.make("Pendulum-v1")), **cut, out=out)
    assert (out / "checkpoint.bin").exists()
    with pytest.raises(phaserl.TrainingError, match="cannot resume exactly"):
        phaserl.train(Unseeded(gym.make("Pendulum-v1")), **cut, out=out, resume=True)


def test_progress_as_a_tqdm_bar(capsys):
    pytest.importorskip("tqdm")  # .ci/run installs it; a bare checkout may not have it
    phaserl.train(gym.make("CartPole-v1"), variant="np", steps=300, progress="tqdm")
    err = capsys.readouterr().err
    assert "300/300" in err and "mean_return" in err, err
    with pytest.raises(ValueError, match="'tqdm'"):
        phaserl.train(gym.make("CartPole-v1"), variant="np", steps=10, progress="bar")


def test_dqn_learns_cartpole():
    # Three seeds, because one DQN policy at the end of training can be caught in a dip. A
    # random policy lasts about 22 steps; the median seed must last more than 4 times as long.
    returns = []
    for seed in (1, 2, 3):
        r = phaserl.train(
            gym.make("CartPole-v1"), algo="dqn", variant="np", steps=40_000, seed=seed,
            hidden=[64, 64], lr=6.3e-4, batch=64, epsilon_decay=10_000, epsilon_end=0.04,
            target_period=1000, updates_per_step=2, huber=True,
        )
        returns.append(greedy_return(r.policy, "CartPole-v1", 10, seed=100))
    assert sorted(returns)[1] > 100, returns


def test_td3_learns_pendulum():
    # Phase-TD3 with the pendulum's angle as the phase: above -400 within 20,000 steps for at
    # least 2 of 3 seeds (a random policy scores about -1200). Narrower networks than the
    # default 400-300 keep the test short; results/python.md has the default ones.
    returns = []
    for seed in (1, 2, 3):
        r = phaserl.train(
            gym.make("Pendulum-v1"), phase=pendulum_angle, algo="td3", variant="phase",
            steps=20_000, seed=seed, hidden=(64, 64),
        )
        returns.append(greedy_return(r.policy, "Pendulum-v1", 10, seed=100, phase=pendulum_angle))
    assert sum(r > -400 for r in returns) >= 2, returns


def test_cli_evaluates_and_replays_a_python_run(tmp_path, cli, cli_json):
    # Trained from Python on the Gymnasium port of a built-in world (3 stacked frames, as the CLI's
    # DQN uses): `phaserl eval` runs it on the CLI's own world, records it, and `replay` agrees.
    out = tmp_path / "run"
    phaserl.train(gym.make("phaserl/FreewayOnRamp-v0", frames=3), phase="phase", steps=3000, out=out)
    policy, log = out / "policy.phrl", tmp_path / "e.log"
    (e,) = cli_json("eval", str(policy), "--env", "freeway", "--setting", "8:8,pi:0", "--start", "5,0",
                    "--episodes", "3", "--json", "--record", str(log))
    assert e["episodes"] == 3
    assert "replayed bit for bit" in cli("replay", str(log), "--policy", str(policy))
    assert phaserl.replay(log, phaserl.Policy.load(policy))["exact"]
