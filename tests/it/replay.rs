//! Episode logs: record an episode per policy kind through the trainer's evaluation (or a
//! synthetic sequence for the actor), replay it through the runtime bit for bit, and see a
//! flipped bit reported at exactly the step it was flipped in. (The committed logs in
//! `tests/data` are replayed by `runtime/tests/it/committed_logs.rs`, which `.ci/run` also runs
//! with the runtime built at opt-level 0, 3 and for the native CPU.)

use crate::support::provenance;
use phaserl_export::{Head, Variant};

use phaserl_export::log::Log;
use phaserl_runtime::replay::Difference;
use phaserl_runtime::{Policy, RecurrentState, Workspace, replay};
use phaserl_trainer::envs::NamedSetting;
use phaserl_trainer::experiments::eval::evaluate_recorded;
use phaserl_trainer::experiments::run::EnvSpec;
use phaserl_trainer::files::replay_log::Recorder;
use phaserl_trainer::nn::RecurrentNet;
use rand::RngExt;

fn replay_bytes(
    policy: &[u8],
    log: &[u8],
) -> phaserl_runtime::Result<phaserl_runtime::replay::Replay> {
    let policy = Policy::from_bytes(policy)?;
    let log = Log::parse(log)?;
    let mut ws = Box::new(Workspace::<512>::new());
    let mut state = [0.0f32; 64];
    replay(&policy, &log, &mut *ws, &mut state)
}

/// Records `episodes` greedy episodes of `policy` on `env` and returns the log.
fn record_episodes(env: &EnvSpec, policy: &[u8], frames: usize, episodes: usize) -> Vec<u8> {
    let p = Policy::from_bytes(policy).unwrap();
    let mut recorder = Recorder::new(&p, &env.name(), 17).unwrap();
    let mut e = env.build(Some((5, 0)), 17, frames).unwrap();
    evaluate_recorded(&mut e, Some(&p), episodes, 17, Some(&mut recorder)).unwrap();
    assert!(recorder.steps() > 0);
    recorder.into_bytes()
}

/// The three kinds, each with its log: a PF-MLP Q policy on Freeway (3 frames), a recurrent
/// Phase-DRQN-shaped policy on Wind, and a phase actor on a synthetic sequence.
fn kinds() -> Vec<(&'static str, Vec<u8>, Vec<u8>)> {
    let freeway = EnvSpec::Freeway {
        setting: NamedSetting::parse("8:8,pi:0").unwrap(),
    };
    let (_, q) = crate::support::random_policy(
        Variant::Functioned { control_points: 4 },
        &[30, 8, 8, 5],
        Head::QValues,
        false,
        3,
    );
    let q_log = record_episodes(&freeway, &q, 3, 2);

    let wind = EnvSpec::Wind {
        p_wind: 0.6,
        directions: 8,
    };
    let net = RecurrentNet::<f32>::new(
        Variant::Functioned { control_points: 4 },
        10,
        8,
        &[8, 5],
        &[
            phaserl_export::Activation::Relu,
            phaserl_export::Activation::Linear,
        ],
        &mut crate::support::rng(4),
    )
    .unwrap();
    let r = crate::support::recurrent_policy_bytes(&net);
    let r_log = record_episodes(&wind, &r, 1, 2);

    let actor = estimator_actor();
    let log = record_hops(&actor, None);
    vec![
        ("pf-mlp q", q, q_log),
        ("recurrent q", r, r_log),
        ("actor with estimator", actor, log),
    ]
}

/// A Hopper-shaped phase actor whose phase comes from its estimator (height in entry 0,
/// vertical velocity in entry 5).
fn estimator_actor() -> Vec<u8> {
    use phaserl_trainer::files::policy_file::{PolicyMeta, encode};
    let (mlp, _) = crate::support::random_policy(
        Variant::Functioned { control_points: 4 },
        &[11, 64, 64, 3],
        Head::Actor,
        true,
        5,
    );
    let (low, high) = ([-1.0f32, -0.5, -2.0], [1.0f32, 0.5, 2.0]);
    encode(
        &mlp,
        &PolicyMeta {
            head: Head::Actor,
            action_bounds: Some((&low, &high)),
            estimator: Some(phaserl_export::EstimatorSpec {
                height_index: 0,
                velocity_index: 5,
                phases: 8,
                low: 0.9,
                high: 1.5,
            }),
            provenance: provenance("hops", "init", 5),
        },
    )
    .unwrap()
}

/// Three "episodes" of 100 steps of a synthetic hop (height and its velocity, other entries
/// noise), acting as a device does: the estimator gives the phase. `skew` adds 0.1 to the
/// logged phase at one step, as a device with a broken estimator would.
fn record_hops(actor: &[u8], skew: Option<usize>) -> Vec<u8> {
    let p = Policy::from_bytes(actor).unwrap();
    let mut est = p.estimator().unwrap().expect("the actor has an estimator");
    let mut recorder = Recorder::new(&p, "hops", 0).unwrap();
    let mut ws = Box::new(Workspace::<512>::new());
    let mut state = RecurrentState::<1>::new();
    let mut rng = crate::support::rng(6);
    for t in 0..300 {
        if t % 100 == 0 {
            est.reset();
        }
        let mut obs: Vec<f32> = (0..11).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        let s = t as f32 * 0.35;
        obs[0] = 1.2 + 0.4 * s.sin();
        obs[5] = if t % 17 == 0 { 0.0 } else { s.cos() };
        let mut phase = est.phase(&obs).unwrap();
        if skew == Some(t) {
            phase += 0.1;
        }
        let d = p.step(&mut *ws, &mut state, &obs, phase).unwrap();
        recorder.push(t % 100 == 0, &obs, phase, &d).unwrap();
    }
    recorder.into_bytes()
}

#[test]
fn a_log_whose_phase_the_estimator_does_not_give_is_a_mismatch() {
    let actor = estimator_actor();
    let r = replay_bytes(&actor, &record_hops(&actor, Some(157))).unwrap();
    let m = r.mismatch.unwrap();
    assert_eq!((m.step, r.matched), (157, 157));
    assert!(
        matches!(m.difference, Difference::Phase { .. }),
        "{:?}",
        m.difference
    );
    // The estimated phases really move around the cycle.
    let log = record_hops(&actor, None);
    let phases: std::collections::BTreeSet<u32> = Log::parse(&log)
        .unwrap()
        .steps()
        .map(|s| s.unwrap().phase)
        .collect();
    assert!(phases.len() >= 8, "only {} distinct phases", phases.len());
}

fn step_count(log: &[u8]) -> usize {
    Log::parse(log).unwrap().steps().count()
}

#[test]
fn recorded_episodes_replay_bit_for_bit() {
    for (kind, policy, log) in kinds() {
        let r = replay_bytes(&policy, &log).unwrap();
        assert!(r.is_exact(), "{kind}: {:?}", r.mismatch);
        assert_eq!(r.matched, step_count(&log), "{kind}");
    }
}

/// Where step `step`'s `field` ("obs" or "outputs") starts in `log`.
fn offset_of(log: &[u8], step: usize, field: &str) -> usize {
    let parsed = Log::parse(log).unwrap();
    let s = parsed.steps().nth(step).unwrap().unwrap();
    let bytes = if field == "obs" { s.obs } else { s.outputs };
    bytes.as_ptr() as usize - log.as_ptr() as usize
}

#[test]
fn a_flipped_bit_is_reported_at_its_step() {
    for (kind, policy, log) in kinds() {
        let steps = step_count(&log);
        for step in [0, steps / 2, steps - 1] {
            // The lowest mantissa bit of output 1: the smallest change an f32 can carry.
            let mut bad = log.clone();
            bad[offset_of(&log, step, "outputs") + 4] ^= 1;
            let r = replay_bytes(&policy, &bad).unwrap();
            let m = r.mismatch.unwrap_or_else(|| panic!("{kind}: flip unseen"));
            assert_eq!(m.step, step, "{kind}");
            assert_eq!(r.matched, step, "{kind}");
            assert!(
                matches!(m.difference, Difference::Output { index: 1, .. }),
                "{kind}: {:?}",
                m.difference
            );
            // An input bit: the replayed outputs change at that very step.
            let mut bad = log.clone();
            bad[offset_of(&log, step, "obs") + 3] ^= 0x40;
            let m = replay_bytes(&policy, &bad).unwrap().mismatch.unwrap();
            assert_eq!(m.step, step, "{kind}: observation flip");
        }
    }
}

#[test]
fn a_log_of_another_policy_or_a_damaged_log_is_refused() {
    let kinds = kinds();
    let (_, q, q_log) = &kinds[0];
    let (_, r, _) = &kinds[1];
    assert!(matches!(
        replay_bytes(r, q_log),
        Err(phaserl_runtime::Error::LogPolicy { .. })
    ));
    // Cut mid-step: the steps before the cut match, the cut one cannot be decoded.
    let cut = offset_of(q_log, 3, "outputs") + 2;
    let rep = replay_bytes(q, &q_log[..cut]).unwrap();
    assert_eq!(rep.matched, 3);
    assert_eq!(rep.mismatch.unwrap().difference, Difference::Undecodable);
    assert!(replay_bytes(q, &q_log[..10]).is_err(), "a cut preamble");
    assert!(replay_bytes(q, b"PHRL not a log at all").is_err());
}
