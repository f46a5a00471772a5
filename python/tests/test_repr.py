"""Every public type's repr says what the object is in one short line, never its payload: a
trained actor's policy is megabytes, and a notebook prints whatever a cell returns."""

import gymnasium as gym

import phaserl
from conftest import DATA


def short(r: str) -> bool:
    return len(r) < 200 and "\n" not in r and "\\x" not in r


def test_train_result_names_the_folder_the_shape_and_the_time(tmp_path):
    out = tmp_path / "run"
    r = phaserl.train(gym.make("phaserl/FreewayOnRamp-v0"), phase="phase", steps=300, seed=1, out=out)
    text = repr(r)
    assert short(text), text
    assert str(out) in text and "seconds=" in text and "episodes=" in text, text
    assert "phase" in text and "obs=10" in text and f"{len(r.policy_bytes)} bytes" in text, text
    assert repr(r) == str(r)
    text = repr(phaserl.train(gym.make("phaserl/FreewayOnRamp-v0"), phase="phase", steps=300, seed=1))
    assert short(text) and "no folder" in text, text


def test_the_other_public_types_print_short():
    policy = phaserl.Policy.load(DATA / "actor_phase_i8.phrl")
    assert short(repr(policy)) and "phaserl.Policy" in repr(policy), repr(policy)
    for world, want in [
        (phaserl.FreewayOnRamp(setting="4:8,0:0"), "FreewayOnRamp(setting='4:8,0:0', frames=1)"),
        (phaserl.FlyingWithWind(p_wind=0.3, directions=4, frames=2), "FlyingWithWind(p_wind=0.3, directions=4, frames=2)"),
    ]:
        assert repr(world) == want
    err = phaserl.PolicyFileError("bad")
    assert short(repr(err))
