"""Policy.load / act / act_batch / step / estimate_phase / replay against the CLI: both are the
same runtime, so the outputs agree bit for bit."""

import numpy as np
import pytest

import phaserl
from conftest import DATA

FEED_FORWARD = [
    "q_phase",
    "q_phase_i8",
    "q_phase_int",
    "actor_phase",
    "actor_phase_f16",
    "actor_phase_i8",
    "actor_phase_int",
    "actor_table_int",
]
RECURRENT = ["drqn_phase", "drqn_phase_f16"]


def load(name):
    return phaserl.Policy.load(DATA / f"{name}.phrl")


def numbers(v):
    # repr of a float32's exact value as a Python float: the CLI parses it back to the same float32.
    return ",".join(repr(float(x)) for x in np.asarray(v, dtype=np.float32))


def observations(policy, n, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (n, policy.observation_dim)).astype(np.float32)


def same_bits(a, b):
    a = np.asarray(a, dtype=np.float32)
    b = np.asarray(b, dtype=np.float32)
    return a.shape == b.shape and np.array_equal(a.view(np.uint32), b.view(np.uint32))


@pytest.mark.parametrize("name", FEED_FORWARD)
def test_act_equals_cli(name, cli_json):
    p = load(name)
    for i, obs in enumerate(observations(p, 4, seed=len(name))):
        args = [str(DATA / f"{name}.phrl"), "--obs", numbers(obs), "--json"]
        phase = None if p.has_estimator else float(np.float32(0.7 * i + 0.1))
        if phase is not None:
            args += ["--phase", repr(phase)]
        (want,) = cli_json("act", *args)
        outputs, action = p.act(obs, phase=phase)
        assert outputs.dtype == np.float32
        assert same_bits(outputs, want["outputs"]), (name, i)
        if p.head == "q":
            assert action == want["action"]
        else:
            assert same_bits(action, want["action"])


@pytest.mark.parametrize("name", RECURRENT)
def test_recurrent_sequence_equals_cli(name, cli_json):
    p = load(name)
    assert p.is_recurrent
    obs = observations(p, 6, seed=7)
    phases = [float(np.float32(0.9 * t)) for t in range(len(obs))]
    want = cli_json(
        "act",
        str(DATA / f"{name}.phrl"),
        "--obs",
        ";".join(numbers(o) for o in obs),
        "--phase",
        ";".join(repr(x) for x in phases),
        "--json",
    )
    state = p.initial_state()
    assert state.shape == (p.info()["layers"][0]["hidden"],)
    for t, (o, ph) in enumerate(zip(obs, phases)):
        outputs, action, state = p.step(o, ph, state)
        assert same_bits(outputs, want[t]["outputs"]), t
        assert action == want[t]["action"]


def test_info_equals_inspect_json(cli_json):
    for name in FEED_FORWARD + RECURRENT:
        (want,) = cli_json("inspect", str(DATA / f"{name}.phrl"), "--json")
        assert load(name).info() == want


def test_load_from_bytes_and_path_agree():
    raw = (DATA / "q_phase.phrl").read_bytes()
    a, b = phaserl.Policy.load(raw), phaserl.Policy.load(str(DATA / "q_phase.phrl"))
    obs = observations(a, 1)[0]
    assert same_bits(a.act(obs, 1.0)[0], b.act(obs, 1.0)[0])
    assert phaserl.Policy.load(bytearray(raw)).info()["crc32"] == a.info()["crc32"]


@pytest.mark.parametrize("name", [*FEED_FORWARD, "hopper_phase_i8"])
@pytest.mark.parametrize("rows, order", [(50, "sorted"), (203, "random")])
def test_act_batch_equals_act(name, rows, order):
    """Every row bit for bit `act`'s, whether the rows run sixteen at a time through the
    batched kernel (sorted by the weight sets their phases use, or not) or one at a time (the
    integer and recurrent networks)."""
    p = load(name)
    obs = observations(p, rows, seed=3)
    if p.has_estimator:
        phases = None
    elif order == "sorted":
        phases = np.linspace(0, 6.2, len(obs), dtype=np.float32)
    else:
        phases = np.random.default_rng(5).uniform(-7, 13, len(obs)).astype(np.float32)
    outputs, actions = p.act_batch(obs, phases)
    assert outputs.shape == (len(obs), p.output_dim)
    for i, o in enumerate(obs):
        want_out, want_action = p.act(o, None if phases is None else float(phases[i]))
        assert same_bits(outputs[i], want_out)
        if p.head == "q":
            assert actions[i] == want_action
        else:
            assert same_bits(actions[i], want_action)


def test_estimate_phase():
    p = load("actor_phase")
    obs = observations(p, 5, seed=11)
    one = p.estimate_phase(obs[0])
    assert isinstance(one, float) and 0.0 <= one < 2 * np.pi
    seq = p.estimate_phase(obs)
    assert seq.shape == (5,) and seq[0] == np.float32(one)
    with pytest.raises(phaserl.PolicyInputError, match="no phase estimator"):
        load("q_phase").estimate_phase(observations(load("q_phase"), 1)[0])


@pytest.mark.parametrize(
    "name",
    [
        "q_phase",
        "drqn_phase",
        "actor_phase",
        "actor_phase_f16",
        "actor_phase_i8",
        "q_phase_i8",
        "drqn_phase_f16",
        "hopper_phase_i8",
        "q_phase_int",
        "drqn_phase_int",
        "actor_phase_int",
        "actor_table_int",
        "hopper_phase_int",
    ],
)
def test_replay_committed_logs(name):
    r = phaserl.replay(DATA / f"{name}.log", load(name))
    assert r["exact"], r
    assert r["matched"] > 0 and r["first_mismatch"] is None and r["difference"] is None


def test_tampered_log_fails(tmp_path):
    log = bytearray((DATA / "q_phase.log").read_bytes())
    log[len(log) // 2] ^= 0x40
    bad = tmp_path / "bad.log"
    bad.write_bytes(bytes(log))
    try:
        r = phaserl.replay(bad, load("q_phase"))
    except phaserl.PolicyFileError as e:
        assert "bad.log" in str(e)
    else:
        assert not r["exact"] and r["first_mismatch"] is not None and r["difference"]


def test_log_of_another_policy_is_refused():
    with pytest.raises(phaserl.PolicyFileError, match="made by policy"):
        phaserl.replay(DATA / "q_phase.log", load("q_phase_i8"))


# Bad input: a typed exception with the runtime's message, never a crash.


def test_corrupted_and_truncated_files(tmp_path):
    raw = (DATA / "q_phase.phrl").read_bytes()
    with pytest.raises(phaserl.PolicyFileError):
        phaserl.Policy.load(raw[: len(raw) // 2])
    flipped = bytearray(raw)
    flipped[len(raw) // 2] ^= 1
    with pytest.raises(phaserl.PolicyFileError, match="(?i)checksum|crc"):
        phaserl.Policy.load(bytes(flipped))
    with pytest.raises(phaserl.PolicyFileError):
        phaserl.Policy.load(b"")
    with pytest.raises(OSError, match="missing.phrl"):
        phaserl.Policy.load(tmp_path / "missing.phrl")
    with pytest.raises(TypeError):
        phaserl.Policy.load(42)
    assert issubclass(phaserl.PolicyFileError, phaserl.PolicyError)


def test_bad_observations():
    p = load("q_phase")
    good = observations(p, 1)[0]
    nan = good.copy()
    nan[3] = np.nan
    with pytest.raises(phaserl.PolicyInputError, match="entry 3 is not a finite number"):
        p.act(nan, 0.0)
    with pytest.raises(phaserl.PolicyInputError, match="expects"):
        p.act(good[:-1], 0.0)
    with pytest.raises(TypeError, match="float32"):
        p.act(good.astype(np.float64), 0.0)
    with pytest.raises(phaserl.PolicyInputError, match="one-dimensional"):
        p.act(good[None, :], 0.0)
    with pytest.raises(phaserl.PolicyInputError, match="not a finite number"):
        p.act(good, float("nan"))
    with pytest.raises(phaserl.PolicyInputError, match="reads a phase"):
        p.act(good)
    with pytest.raises(TypeError):
        p.act("not numbers", 0.0)
    # A strided (non-contiguous) float32 view is read correctly, not refused.
    wide = np.repeat(good, 2)[::2]
    assert same_bits(p.act(wide, 0.5)[0], p.act(good, 0.5)[0])
    # A list of numbers is fine.
    assert same_bits(p.act([float(x) for x in good], 0.5)[0], p.act(good, 0.5)[0])


def test_bad_batches_and_states():
    p = load("q_phase")
    obs = observations(p, 3)
    with pytest.raises(TypeError, match="float32"):
        p.act_batch(obs.astype(np.float64), np.zeros(3, np.float32))
    with pytest.raises(phaserl.PolicyInputError, match="3 observations but 2 phases"):
        p.act_batch(obs, np.zeros(2, np.float32))
    with pytest.raises(phaserl.PolicyInputError, match="columns"):
        p.act_batch(obs[:, :-1].copy(), np.zeros(3, np.float32))
    bad = obs.copy()
    bad[2, 0] = np.inf
    with pytest.raises(phaserl.PolicyInputError, match="not a finite number"):
        p.act_batch(bad, np.zeros(3, np.float32))
    r = load("drqn_phase")
    with pytest.raises(phaserl.PolicyInputError, match="recurrent"):
        r.act(observations(r, 1)[0], 0.0)
    with pytest.raises(phaserl.PolicyInputError, match="state has 3 values"):
        r.step(observations(r, 1)[0], 0.0, np.zeros(3, np.float32))
    est = load("actor_phase")
    with pytest.raises(phaserl.PolicyInputError, match="estimator"):
        est.act(observations(est, 1)[0], phase=1.0)
