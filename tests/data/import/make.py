"""Makes the import test data: ONNX graphs (torch.onnx.export and onnx.helper) with
onnxruntime's outputs, and small Stable-Baselines3 models with their recorded predictions.

Run from the repository root with a venv holding torch, onnx, onnxruntime, onnxscript,
stable-baselines3, gymnasium and safetensors (bench/peers/.venv has them):

    bench/peers/.venv/bin/python tests/data/import/make.py

CI needs none of them: it reads the files this writes. Every model is seeded, but torch and
SB3 versions may change the weights; the expected outputs are recorded from the same models,
so the files stay consistent with each other whatever made them.
"""

import json
import os
import sys

import numpy as np
import onnx
import onnxruntime as ort
import torch
from onnx import TensorProto, helper, numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))


def path(name):
    return os.path.join(HERE, name)


def record(name, observations, outputs, **extra):
    with open(path(name), "w") as f:
        json.dump(
            {
                "observations": np.asarray(observations, dtype=np.float32).tolist(),
                "outputs": np.asarray(outputs).tolist(),
                **extra,
            },
            f,
        )
        f.write("\n")


def ort_outputs(model_path, obs):
    sess = ort.InferenceSession(model_path, providers=["CPUExecutionProvider"])
    name = sess.get_inputs()[0].name
    return np.concatenate([sess.run(None, {name: o[None, :]})[0] for o in obs])


class Normalised(torch.nn.Module):
    """(x - mean) / std, then an MLP: what a PyTorch user exports with its input statistics."""

    def __init__(self, mean, std, net):
        super().__init__()
        self.register_buffer("mean", torch.tensor(mean))
        self.register_buffer("std", torch.tensor(std))
        self.net = net

    def forward(self, x):
        return self.net((x - self.mean) / self.std)


def torch_graphs(rng):
    torch.manual_seed(7)
    actor = Normalised(
        np.array([0.1, -0.2, 0.3, 0.0, 1.5], dtype=np.float32),
        np.array([1.0, 2.0, 0.5, 3.0, 1.25], dtype=np.float32),
        torch.nn.Sequential(
            torch.nn.Linear(5, 32), torch.nn.ReLU(),
            torch.nn.Linear(32, 32), torch.nn.ReLU(),
            torch.nn.Linear(32, 2), torch.nn.Tanh(),
        ),
    ).eval()
    x = torch.zeros(1, 5)
    out = path("actor_torch.onnx")
    torch.onnx.export(
        actor, (x,), out, input_names=["obs"], output_names=["action"],
        dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}}, dynamo=False,
    )
    obs = rng.normal(size=(64, 5)).astype(np.float32) * 2
    record("actor_torch.json", obs, ort_outputs(out, obs))

    q = torch.nn.Sequential(
        torch.nn.Linear(4, 24), torch.nn.Tanh(), torch.nn.Linear(24, 3)
    ).eval()
    out = path("q_torch_dynamo.onnx")
    torch.onnx.export(q, (torch.zeros(1, 4),), out, input_names=["obs"], dynamo=True,
                      external_data=False)
    obs = rng.normal(size=(64, 4)).astype(np.float32)
    record("q_torch_dynamo.json", obs, ort_outputs(out, obs))


def init(name, array):
    return numpy_helper.from_array(np.asarray(array, dtype=np.float32), name)


def save(model, name):
    onnx.checker.check_model(model)
    onnx.save(model, path(name))


def helper_graphs(rng):
    """MatMul + Add, Gemm with transB = 0 and alpha/beta, Sigmoid, Identity, a Constant node."""
    w1 = rng.normal(size=(6, 16)).astype(np.float32) * 0.4
    b1 = rng.normal(size=16).astype(np.float32) * 0.1
    w2 = rng.normal(size=(16, 8)).astype(np.float32) * 0.4
    b2 = rng.normal(size=8).astype(np.float32) * 0.1
    w3 = rng.normal(size=(4, 8)).astype(np.float32) * 0.4
    b3 = rng.normal(size=4).astype(np.float32) * 0.1
    nodes = [
        helper.make_node("Constant", [], ["mean"], name="mean",
                         value=init("mean_value", np.linspace(-1, 1, 6))),
        helper.make_node("Sub", ["x", "mean"], ["centred"], name="centre"),
        helper.make_node("MatMul", ["centred", "w1"], ["h1m"], name="fc1"),
        helper.make_node("Add", ["h1m", "b1"], ["h1"], name="fc1_bias"),
        helper.make_node("Sigmoid", ["h1"], ["a1"], name="act1"),
        helper.make_node("Gemm", ["a1", "w2", "b2"], ["h2"], name="fc2", alpha=0.5, beta=2.0),
        helper.make_node("Relu", ["h2"], ["a2"], name="act2"),
        helper.make_node("Identity", ["a2"], ["a2i"], name="same"),
        helper.make_node("Gemm", ["a2i", "w3", "b3"], ["q"], name="fc3", transB=1),
    ]
    graph = helper.make_graph(
        nodes, "q_helper",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N", 6])],
        [helper.make_tensor_value_info("q", TensorProto.FLOAT, ["N", 4])],
        [init("w1", w1), init("b1", b1), init("w2", w2), init("b2", b2), init("w3", w3),
         init("b3", b3)],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    save(model, "q_helper.onnx")
    obs = rng.normal(size=(64, 6)).astype(np.float32)
    record("q_helper.json", obs, ort_outputs(path("q_helper.onnx"), obs))

    def one_layer(name, input_type=TensorProto.FLOAT, dims=("N", 3), op=None, w_dtype=np.float32):
        w = numpy_helper.from_array(np.ones((3, 2), dtype=w_dtype), "w")
        node = op or helper.make_node("MatMul", ["x", "w"], ["y"], name="fc")
        graph = helper.make_graph(
            [node], name,
            [helper.make_tensor_value_info("x", input_type, list(dims))],
            [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N", 2])],
            [w],
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
        onnx.save(model, path(name + ".onnx"))

    # Refusals: each must give one line naming what is refused.
    one_layer("refuse_conv", op=helper.make_node("Conv", ["x", "w"], ["y"], name="conv1"))
    one_layer("refuse_float64_input", input_type=TensorProto.DOUBLE)
    one_layer("refuse_float64_weights", w_dtype=np.float64)
    one_layer("refuse_dynamic", dims=("N", "features"))


def sb3_models(rng):
    import gymnasium as gym
    from safetensors.torch import save_file
    from stable_baselines3 import DQN, SAC, TD3
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    def rollout_obs(env, n, seed):
        obs, _ = env.reset(seed=seed)
        out = []
        r = np.random.default_rng(seed)
        while len(out) < n:
            out.append(np.asarray(obs, dtype=np.float32))
            obs, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                obs, _ = env.reset(seed=int(r.integers(1 << 30)))
        return np.stack(out)

    # TD3 on Pendulum with VecNormalize: the actor, its bounds [-2, 2] and the statistics.
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_reward=False)
    venv.seed(1)
    td3 = TD3("MlpPolicy", venv, policy_kwargs={"net_arch": [32, 32]}, learning_starts=200,
              seed=1, device="cpu")
    td3.learn(1500)
    td3.save(path("sb3_td3_pendulum.zip"))
    venv.save(path("sb3_td3_pendulum_vecnormalize.pkl"))
    save_file({k: v.contiguous() for k, v in td3.policy.state_dict().items()},
              path("sb3_td3_pendulum.safetensors"))
    obs = rollout_obs(gym.make("Pendulum-v1"), 100, 11)
    normalised = venv.normalize_obs(obs)
    assert np.abs(normalised).max() < venv.clip_obs, "the recorded inputs must not be clipped"
    actions, _ = td3.predict(normalised, deterministic=True)
    record("sb3_td3_pendulum.json", obs, actions)

    # SAC with Tanh hidden layers (policy_kwargs pickled in the .zip) and no VecNormalize.
    sac = SAC("MlpPolicy", "Pendulum-v1", learning_starts=200, seed=2, device="cpu",
              policy_kwargs={"net_arch": [24, 24], "activation_fn": torch.nn.Tanh})
    sac.learn(800)
    sac.save(path("sb3_sac_pendulum.zip"))
    obs = rollout_obs(gym.make("Pendulum-v1"), 100, 12)
    actions, _ = sac.predict(obs, deterministic=True)
    record("sb3_sac_pendulum.json", obs, actions)

    # DQN on CartPole: Q-values and the greedy action.
    dqn = DQN("MlpPolicy", "CartPole-v1", policy_kwargs={"net_arch": [32, 32]},
              learning_starts=200, seed=3, device="cpu")
    dqn.learn(1500)
    dqn.save(path("sb3_dqn_cartpole.zip"))
    obs = rollout_obs(gym.make("CartPole-v1"), 100, 13)
    actions, _ = dqn.predict(obs, deterministic=True)
    with torch.no_grad():
        q = dqn.q_net(torch.as_tensor(obs)).numpy()
    record("sb3_dqn_cartpole.json", obs, q, actions=np.asarray(actions).tolist())



def sb3_cnn():
    """A CNN extractor, refused: DQN's CnnPolicy on a 36x36 image, untrained."""
    import gymnasium as gym
    from stable_baselines3 import DQN

    class Image(gym.Env):
        observation_space = gym.spaces.Box(0, 255, (36, 36, 1), np.uint8)
        action_space = gym.spaces.Discrete(2)

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            return np.zeros((36, 36, 1), np.uint8), {}

        def step(self, action):
            return np.zeros((36, 36, 1), np.uint8), 0.0, True, False, {}

    cnn = DQN("CnnPolicy", Image(), buffer_size=10, seed=4, device="cpu",
              policy_kwargs={"features_extractor_kwargs": {"features_dim": 8}})
    # Zeroed weights, deflated (SB3 stores its entries uncompressed): the refusal reads only
    # the keys, and zeros compress to almost nothing.
    with torch.no_grad():
        for p in cnn.policy.parameters():
            p.zero_()
    cnn.save(path("refuse_sb3_cnn.zip"))
    deflate(path("refuse_sb3_cnn.zip"))


def deflate(zip_path):
    import zipfile

    with zipfile.ZipFile(zip_path) as z:
        entries = [(i, z.read(i.filename)) for i in z.infolist()]
    with zipfile.ZipFile(zip_path, "w") as z:
        for info, data in entries:
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, data)


def main():
    rng = np.random.default_rng(2026)
    torch_graphs(rng)
    helper_graphs(rng)
    sb3_models(rng)
    sb3_cnn()
    print("versions:", "torch", torch.__version__, "onnx", onnx.__version__, "onnxruntime",
          ort.__version__, file=sys.stderr)


if __name__ == "__main__":
    main()
