"""phaserl.from_onnx and phaserl.from_sb3 against the recorded outputs in tests/data/import
(onnxruntime's, and SB3's model.predict(obs, deterministic=True)), made by its make.py. No torch,
onnx or SB3 is needed here; the tolerance is float32's (see tests/it/import.rs)."""

import json

import numpy as np
import pytest

import phaserl
from conftest import DATA

IMPORT = DATA / "import"
ATOL = RTOL = 2e-6


def recorded(name):
    with open(IMPORT / f"{name}.json") as f:
        r = json.load(f)
    obs = np.asarray(r["observations"], dtype=np.float32)
    out = np.asarray(r["outputs"], dtype=np.float32).reshape(len(obs), -1)
    return obs, out, r.get("actions")


@pytest.mark.parametrize("name", ["actor_torch", "q_torch_dynamo", "q_helper"])
def test_onnx_outputs_match_onnxruntime(name):
    policy = phaserl.from_onnx(IMPORT / f"{name}.onnx")
    obs, want, _ = recorded(name)
    got = np.stack([policy.act(o)[0] for o in obs])
    np.testing.assert_allclose(got, want, atol=ATOL, rtol=RTOL)


@pytest.mark.parametrize(
    "name, vecnormalize",
    [
        ("sb3_td3_pendulum", "sb3_td3_pendulum_vecnormalize.pkl"),
        ("sb3_sac_pendulum", None),
        ("sb3_dqn_cartpole", None),
    ],
)
def test_sb3_policies_match_model_predict(name, vecnormalize, tmp_path):
    vn = IMPORT / vecnormalize if vecnormalize else None
    policy = phaserl.from_sb3(IMPORT / f"{name}.zip", vecnormalize=vn)
    obs, want, actions = recorded(name)
    decisions = [policy.act(o) for o in obs]
    if actions is None:
        got = np.stack([np.atleast_1d(action) for _, action in decisions])
    else:
        got = np.stack([outputs for outputs, _ in decisions])
        assert [action for _, action in decisions] == actions
    np.testing.assert_allclose(got, want, atol=ATOL, rtol=RTOL)
    # Saved and loaded again, it is the same file.
    policy.save(tmp_path / "p.phrl")
    assert phaserl.Policy.load(tmp_path / "p.phrl").to_bytes() == policy.to_bytes()


def test_a_state_dict_with_flag_bounds_is_the_zip_policy():
    vn = IMPORT / "sb3_td3_pendulum_vecnormalize.pkl"
    a = phaserl.from_sb3(IMPORT / "sb3_td3_pendulum.zip", vecnormalize=vn)
    b = phaserl.from_sb3(
        IMPORT / "sb3_td3_pendulum.safetensors",
        vecnormalize=vn,
        action_low=-2.0,
        action_high=[2.0],
    )
    assert a.to_bytes() == b.to_bytes()


@pytest.mark.parametrize(
    "file, words",
    [
        ("refuse_conv.onnx", "node 'conv1' (Conv): unsupported operator"),
        ("refuse_float64_input.onnx", "element type float64"),
        ("refuse_float64_weights.onnx", "node 'fc' (MatMul): tensor 'w' is float64"),
        ("refuse_dynamic.onnx", "dynamic shape"),
        ("refuse_sb3_cnn.zip", "CNN features extractor"),
    ],
)
def test_unsupported_models_raise_one_line(file, words):
    load = phaserl.from_sb3 if file.endswith(".zip") else phaserl.from_onnx
    with pytest.raises(phaserl.UnsupportedModelError) as e:
        load(IMPORT / file)
    assert words in str(e.value) and "\n" not in str(e.value)
    assert isinstance(e.value, ValueError)
