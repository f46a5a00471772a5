//! The grid worlds' rules: moves, walls, obstacles, goal rewards at known clock values, the wind's
//! push frequency and hold, frame stacking, and determinism.

use phaserl_trainer::envs::{
    Action, Environment, FlyingWithWind, FrameStack, FreewayOnRamp, FreewaySetting, GridConfig,
    Move, WindConfig,
};
use std::f32::consts::{PI, TAU};

fn mv(m: Move) -> Action<'static> {
    Action::Discrete(Move::ALL.iter().position(|&x| x == m).unwrap())
}

fn cells(obs: &[f32]) -> Vec<(i32, i32)> {
    obs.chunks(2)
        .map(|c| ((c[0] * 11.0).round() as i32, (c[1] * 11.0).round() as i32))
        .collect()
}

fn freeway(start: Option<(i32, i32)>, setting: &str) -> FreewayOnRamp {
    FreewayOnRamp::new(
        GridConfig {
            start,
            ..GridConfig::default()
        },
        FreewaySetting::parse(setting).unwrap(),
    )
    .unwrap()
}

#[test]
fn moves_and_walls() {
    let mut env = freeway(Some((0, 0)), "8:8,pi:0");
    env.step(mv(Move::Down));
    assert_eq!(env.agent(), (0, 0), "the bottom wall blocks");
    env.step(mv(Move::Left));
    assert_eq!(env.agent(), (0, 0), "the left wall blocks");
    env.step(mv(Move::Up));
    assert_eq!(env.agent(), (0, 1));
    env.step(mv(Move::Right));
    assert_eq!(env.agent(), (1, 1));
    env.step(mv(Move::Stay));
    assert_eq!(env.agent(), (1, 1));
    assert_eq!(
        cells(env.observation())[0],
        (1, 1),
        "the observation holds the agent's cell"
    );
}

#[test]
fn obstacles_move_and_are_never_overlapped() {
    for seed in 0..20 {
        let mut env = freeway(None, "4:8,0:0");
        env.reset(Some(seed));
        let mut moved = 0;
        let mut last = cells(env.observation())[1..].to_vec();
        for t in 0..3000u64 {
            let s = env.step(Action::Discrete(((t * 7 + seed) % 5) as usize));
            let c = cells(env.observation());
            assert!(
                !c[1..].contains(&c[0]),
                "seed {seed} step {t}: agent {:?} on an obstacle {:?}",
                c[0],
                &c[1..]
            );
            for (j, o) in c[1..].iter().enumerate() {
                assert_eq!(o.1, [2, 4, 6, 8][j], "obstacles keep to their rows");
                assert!((1..=10).contains(&o.0));
            }
            if c[1..] != last[..] {
                moved += 1;
            }
            last = c[1..].to_vec();
            if s.terminated || s.truncated {
                env.reset(None);
            }
        }
        assert_eq!(moved, 3000, "obstacles move every step");
    }
}

#[test]
fn goal_rewards_follow_the_clock() {
    // Start next to goal 1 (0, 11), wait until the clock reads t, step up onto the goal.
    for (setting, t) in [
        ("8:8,pi:0", 0u64),
        ("8:8,pi:0", 8),
        ("4:8,0:0", 16),
        ("4:8,pi:0", 40),
        ("8:8,0:0", 63),
    ] {
        let mut env = freeway(Some((0, 10)), setting);
        while env.clock() % 64 != t {
            env.step(mv(Move::Stay));
        }
        env.reset(None);
        let p = env.phase();
        assert!((p - TAU * t as f32 / 64.0).abs() < 1e-6);
        let s = env.step(mv(Move::Up));
        let sp = FreewaySetting::parse(setting).unwrap();
        let expected = 20.0 * (sp.omega[0] / 4.0 * p + sp.phi[0]).sin() + 5.0;
        assert!(s.terminated);
        assert!(
            (s.reward - expected).abs() < 1e-4,
            "{setting} t={t}: {} vs {expected}",
            s.reward
        );
    }
    // Goal 2, and the -1 of an ordinary step.
    let mut env = freeway(Some((11, 10)), "4:8,0:0");
    let s = env.step(mv(Move::Left));
    assert_eq!((s.reward, s.terminated), (-1.0, false));
    env.reset(None);
    let p = env.phase();
    env.step(mv(Move::Right));
    let s = env.step(mv(Move::Up));
    assert!(s.terminated);
    assert!((s.reward - (20.0 * (2.0 * (p + TAU / 64.0)).sin() + 5.0)).abs() < 1e-4);
    assert!((FreewaySetting::parse("8:8,pi:0").unwrap().phi[0] - PI).abs() < 1e-6);
}

#[test]
fn episodes_are_truncated_at_the_cap() {
    let mut env = FreewayOnRamp::new(
        GridConfig {
            start: Some((5, 0)),
            max_steps: 50,
            ..GridConfig::default()
        },
        FreewaySetting::parse("8:8,0:0").unwrap(),
    )
    .unwrap();
    for i in 1..=50 {
        let s = env.step(mv(Move::Stay));
        assert_eq!(s.truncated, i == 50);
        assert!(!s.terminated);
    }
}

fn wind(p_wind: f32, directions: u32, seed: u64) -> FlyingWithWind {
    let grid = GridConfig {
        start: Some((5, 10)),
        seed,
        ..GridConfig::default()
    };
    FlyingWithWind::new(
        grid,
        WindConfig {
            p_wind,
            directions,
            ..WindConfig::default()
        },
    )
    .unwrap()
}

#[test]
fn wind_pushes_with_its_probability_along_its_direction() {
    for p_wind in [0.0f32, 0.2, 0.6, 1.0] {
        let (mut pushes, mut total) = (0u32, 0u32);
        for seed in 0..20 {
            let mut env = wind(p_wind, 8, seed);
            for _ in 0..2000 {
                env.reset(None);
                let (dx, dy) = env.wind_delta();
                env.step(mv(Move::Stay));
                let (x, y) = env.agent();
                if (x, y) != (5, 10) {
                    assert_eq!((x - 5, y - 10), (dx, dy), "pushed against the wind");
                    pushes += 1;
                }
                total += 1;
            }
        }
        let rate = pushes as f32 / total as f32;
        assert!(
            (rate - p_wind).abs() < 0.01,
            "p_wind {p_wind}: pushed {rate}"
        );
    }
}

#[test]
fn wind_direction_holds_four_steps_and_covers_every_direction() {
    for k in [4u32, 8] {
        let mut env = wind(0.5, k, 3);
        let mut seen = std::collections::BTreeSet::new();
        let mut phases = Vec::new();
        for _ in 0..4000 {
            phases.push(env.phase());
            seen.insert((env.phase() / TAU * k as f32).round() as u32);
            if env.step(mv(Move::Stay)).terminated {
                env.reset(None);
            }
        }
        assert_eq!(seen.len(), k as usize);
        for block in phases.chunks(4) {
            assert!(
                block.iter().all(|&p| p == block[0]),
                "the wind changed within a hold"
            );
        }
    }
}

#[test]
fn frame_stack_repeats_the_first_frame_then_shifts() {
    let mut env = FrameStack::new(freeway(Some((5, 0)), "8:8,pi:0"), 3);
    assert_eq!(env.observation_dim(), 30);
    let first = env.observation().to_vec();
    assert_eq!(first[..10], first[10..20]);
    assert_eq!(first[..10], first[20..30]);
    env.step(mv(Move::Up));
    let second = env.observation().to_vec();
    assert_eq!(
        second[10..20],
        first[..10],
        "the previous frame moves back one slot"
    );
    assert_eq!(cells(&second[..2])[0], (5, 1));
    env.reset(None);
    let o = env.observation();
    assert_eq!(o[..10], o[20..30]);
}

#[test]
fn same_seed_same_episodes() {
    let run = || {
        let mut env = freeway(None, "4:8,pi:0");
        env.reset(Some(11));
        let mut trace = Vec::new();
        for t in 0..500 {
            let s = env.step(Action::Discrete(t % 5));
            trace.push((
                env.observation().to_vec(),
                s.reward.to_bits(),
                env.phase().to_bits(),
            ));
            if s.terminated || s.truncated {
                env.reset(None);
            }
        }
        trace
    };
    assert_eq!(run(), run());
}

/// The text frame is the observation drawn: the agent and every obstacle where the observation
/// puts them, the goals in the top corners; a frame stack draws its newest frame.
#[test]
fn the_text_frame_draws_the_observation() {
    let mut env = FrameStack::new(freeway(Some((5, 0)), "8:8,pi:0"), 3);
    env.reset(Some(1));
    for step in 0..20 {
        let text = env.text_frame().unwrap();
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(rows.len(), 12);
        let at = |(x, y): (i32, i32)| rows[(11 - y) as usize].as_bytes()[x as usize] as char;
        let drawn = cells(&env.observation()[..10]);
        assert_eq!(at(drawn[0]), 'A', "step {step}\n{text}");
        for &o in &drawn[1..] {
            assert_eq!(at(o), '#', "step {step}\n{text}");
        }
        assert_eq!((at((0, 11)), at((11, 11))), ('1', '2'), "{text}");
        assert_eq!(text.matches('#').count(), 4);
        env.step(mv(Move::ALL[step % 5]));
    }
}
