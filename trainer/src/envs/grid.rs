//! The two 12 x 12 cyclic grid worlds: Freeway On-Ramp (cyclic reward) and Flying with Wind
//! (cyclic dynamics), on one shared grid.
//!
//! Rules fixed here where the paper leaves them open (`docs/environments.md` has them all):
//! - Obstacles: four, on rows 2, 4, 6 and 8, each sliding back and forth between columns 1 and
//!   10, one cell per step (period 18), started 4 steps apart along that cycle. Their positions
//!   are a function of the global clock alone.
//! - A step, in order: the agent moves (a move off the grid or into an obstacle leaves it in
//!   place); in Flying with Wind, with probability `p_wind`, the wind pushes it one cell along
//!   the current wind direction, blocked the same way; arriving on a goal ends the episode; then
//!   the clock advances, the obstacles move, and an obstacle that moves onto the agent pushes it
//!   one cell along its own motion (that cell is always free: obstacles keep to columns 1..=10
//!   and to their own rows). So the agent never shares a cell with an obstacle.
//! - A goal's Freeway reward uses the phase the agent saw when it chose the move that arrived.
//! - The clock and the wind process are global: they run on across episodes.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use super::{Action, ActionSpace, Environment, Step};
use crate::{Error, Result};

const TAU: f32 = std::f32::consts::TAU;

/// The five moves, in action-index order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Move {
    /// `y + 1`.
    Up,
    /// `y - 1`.
    Down,
    /// `x - 1`.
    Left,
    /// `x + 1`.
    Right,
    /// No movement.
    Stay,
}

impl Move {
    /// All moves; a move's action index is its position here.
    pub const ALL: [Move; 5] = [Move::Up, Move::Down, Move::Left, Move::Right, Move::Stay];

    fn delta(self) -> (i32, i32) {
        match self {
            Move::Up => (0, 1),
            Move::Down => (0, -1),
            Move::Left => (-1, 0),
            Move::Right => (1, 0),
            Move::Stay => (0, 0),
        }
    }
}

/// The grid shared by both worlds. Every constant is configurable; the defaults are those of
/// `docs/environments.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridConfig {
    /// Columns.
    pub width: i32,
    /// Rows.
    pub height: i32,
    /// The two goal cells; goal 1 first.
    pub goals: [(i32, i32); 2],
    /// Where episodes start; `None`: a uniformly random free cell (training).
    pub start: Option<(i32, i32)>,
    /// The row of each obstacle.
    pub obstacle_rows: Vec<i32>,
    /// The columns an obstacle slides between.
    pub obstacle_span: (i32, i32),
    /// Each obstacle's starting offset along its back-and-forth cycle.
    pub obstacle_offsets: Vec<u64>,
    /// Reward of every step that does not end on a goal.
    pub step_reward: f32,
    /// Steps after which an episode is truncated.
    pub max_steps: u32,
    /// Seed of the environment's random source.
    pub seed: u64,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig {
            width: 12,
            height: 12,
            goals: [(0, 11), (11, 11)],
            start: None,
            obstacle_rows: vec![2, 4, 6, 8],
            obstacle_span: (1, 10),
            obstacle_offsets: vec![0, 4, 8, 12],
            step_reward: -1.0,
            max_steps: 1000,
            seed: 0,
        }
    }
}

/// The evaluation start cell, `(5, 0)`: the paper writes "(0, 5)" and calls it equidistant from
/// the two goals, which only `(5, 0)` nearly is (16 and 17 moves).
pub const EVAL_START: (i32, i32) = (5, 0);

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Grid {
    cfg: GridConfig,
    clock: u64,
    agent: (i32, i32),
    steps: u32,
    obs: Vec<f32>,
    rng: Xoshiro256PlusPlus,
}

impl Grid {
    fn new(cfg: GridConfig) -> Result<Self> {
        let (lo, hi) = cfg.obstacle_span;
        if cfg.width < 2 || cfg.height < 2 || lo < 0 || hi >= cfg.width || lo >= hi {
            return Err(Error::Usage(
                "grid: need width, height >= 2 and 0 <= span low < span high < width".into(),
            ));
        }
        if cfg.obstacle_rows.len() != cfg.obstacle_offsets.len() {
            return Err(Error::Usage("grid: one offset per obstacle row".into()));
        }
        let inside =
            |(x, y): (i32, i32)| (0..cfg.width).contains(&x) && (0..cfg.height).contains(&y);
        if !cfg.goals.iter().all(|&g| inside(g)) || cfg.start.is_some_and(|s| !inside(s)) {
            return Err(Error::Usage(
                "grid: goals and start must lie on the grid".into(),
            ));
        }
        let rng = Xoshiro256PlusPlus::seed_from_u64(cfg.seed);
        let obs = vec![0.0; 2 + 2 * cfg.obstacle_rows.len()];
        let mut g = Grid {
            agent: cfg.start.unwrap_or((0, 0)),
            cfg,
            clock: 0,
            steps: 0,
            obs,
            rng,
        };
        g.reset(None);
        Ok(g)
    }

    /// Column of obstacle `j` at clock `t`.
    fn obstacle_x(&self, j: usize, t: u64) -> i32 {
        let (lo, hi) = self.cfg.obstacle_span;
        let len = (hi - lo) as u64;
        let u = (t + self.cfg.obstacle_offsets[j]) % (2 * len);
        lo + if u <= len { u } else { 2 * len - u } as i32
    }

    fn obstacle(&self, j: usize, t: u64) -> (i32, i32) {
        (self.obstacle_x(j, t), self.cfg.obstacle_rows[j])
    }

    fn free(&self, (x, y): (i32, i32)) -> bool {
        (0..self.cfg.width).contains(&x)
            && (0..self.cfg.height).contains(&y)
            && (0..self.cfg.obstacle_rows.len()).all(|j| self.obstacle(j, self.clock) != (x, y))
    }

    /// Moves the agent by `(dx, dy)` unless the target is off the grid or an obstacle.
    fn push(&mut self, (dx, dy): (i32, i32)) {
        let to = (self.agent.0 + dx, self.agent.1 + dy);
        if self.free(to) {
            self.agent = to;
        }
    }

    /// The wind's push: a wall stops only the component that would leave the grid (a diagonal
    /// push along a wall slides along it); an obstacle on the target cell stops the push.
    fn blow(&mut self, (dx, dy): (i32, i32)) {
        let to = (
            (self.agent.0 + dx).clamp(0, self.cfg.width - 1),
            (self.agent.1 + dy).clamp(0, self.cfg.height - 1),
        );
        if self.free(to) {
            self.agent = to;
        }
    }

    fn goal(&self) -> Option<usize> {
        self.cfg.goals.iter().position(|&g| g == self.agent)
    }

    /// Advances the clock; an obstacle that moves onto the agent pushes it along.
    fn tick(&mut self) {
        let t = self.clock;
        self.clock += 1;
        for j in 0..self.cfg.obstacle_rows.len() {
            if self.obstacle(j, self.clock) == self.agent {
                let dir = (self.obstacle_x(j, self.clock) - self.obstacle_x(j, t)).signum();
                self.agent.0 += dir;
            }
        }
    }

    fn reset(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            self.rng = Xoshiro256PlusPlus::seed_from_u64(s);
        }
        self.steps = 0;
        self.agent = match self.cfg.start {
            Some(s) if self.free(s) => s,
            // An obstacle sits on the start cell: start beside it (one side is always free).
            Some(s) => [(s.0 - 1, s.1), (s.0 + 1, s.1)]
                .into_iter()
                .find(|&c| self.free(c))
                .unwrap_or(s),
            None => loop {
                let c = (
                    self.rng.random_range(0..self.cfg.width),
                    self.rng.random_range(0..self.cfg.height),
                );
                if self.free(c) && !self.cfg.goals.contains(&c) {
                    break c;
                }
            },
        };
        self.write_obs();
    }

    /// The grid as text, the top row (the goals' row) first: `A` the agent, `#` an obstacle,
    /// `1` and `2` the goals, `.` a free cell.
    fn text(&self) -> String {
        let mut text = String::new();
        for y in (0..self.cfg.height).rev() {
            for x in 0..self.cfg.width {
                let c = if (x, y) == self.agent {
                    'A'
                } else if !self.free((x, y)) {
                    '#'
                } else if let Some(i) = self.cfg.goals.iter().position(|&g| g == (x, y)) {
                    if i == 0 { '1' } else { '2' }
                } else {
                    '.'
                };
                text.push(c);
            }
            text.push('\n');
        }
        text
    }

    fn write_obs(&mut self) {
        let scale = 1.0 / (self.cfg.width.max(self.cfg.height) - 1) as f32;
        self.obs[0] = self.agent.0 as f32 * scale;
        self.obs[1] = self.agent.1 as f32 * scale;
        for j in 0..self.cfg.obstacle_rows.len() {
            let (x, y) = self.obstacle(j, self.clock);
            self.obs[2 + 2 * j] = x as f32 * scale;
            self.obs[3 + 2 * j] = y as f32 * scale;
        }
    }

    /// The rest of a step after the agent's own move (and any wind): goal check, clock, limit.
    fn finish(&mut self, goal_reward: impl Fn(usize) -> f32) -> Step {
        let goal = self.goal();
        self.tick();
        self.steps += 1;
        self.write_obs();
        match goal {
            Some(i) => Step {
                reward: goal_reward(i),
                terminated: true,
                truncated: false,
            },
            None => Step {
                reward: self.cfg.step_reward,
                terminated: false,
                truncated: self.steps >= self.cfg.max_steps,
            },
        }
    }
}

fn discrete(action: Action<'_>) -> Move {
    match action {
        Action::Discrete(i) => Move::ALL.get(i).copied().unwrap_or(Move::Stay),
        Action::Continuous(_) => Move::Stay,
    }
}

/// A Freeway reward setting `R_{omega1:omega2, phi1:phi2}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FreewaySetting {
    /// `omega` of goal 1 and goal 2 (`omega / 4` oscillations per cycle).
    pub omega: [f32; 2],
    /// Phase offsets `phi` of goal 1 and goal 2.
    pub phi: [f32; 2],
}

fn parse_angle(s: &str) -> Option<f32> {
    let s = s.trim();
    let pi = std::f32::consts::PI;
    match s.strip_suffix("pi") {
        Some("") => Some(pi),
        Some("-") => Some(-pi),
        Some(k) => k.parse::<f32>().ok().map(|k| k * pi),
        None => s.parse().ok(),
    }
}

impl FreewaySetting {
    /// The paper's four settings, in Table 1's order.
    pub const PAPER: [&'static str; 4] = ["8:8,pi:0", "4:8,0:0", "4:8,pi:0", "8:8,0:0"];

    /// Parses `omega1:omega2,phi1:phi2`, e.g. `8:8,pi:0` (angles: a number, `pi`, `0.5pi`).
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            Error::Usage(format!(
                "setting {s:?}: expected omega1:omega2,phi1:phi2 such as 8:8,pi:0"
            ))
        };
        let (w, p) = s.split_once(',').ok_or_else(bad)?;
        // NaN or an infinity would train and then fail at export, or evaluate to a null return.
        let finite = |v: Option<f32>| v.filter(|v| v.is_finite());
        let pair = |t: &str, f: &dyn Fn(&str) -> Option<f32>| -> Result<[f32; 2]> {
            let (a, b) = t.split_once(':').ok_or_else(bad)?;
            Ok([finite(f(a)).ok_or_else(bad)?, finite(f(b)).ok_or_else(bad)?])
        };
        Ok(FreewaySetting {
            omega: pair(w, &|x| x.trim().parse().ok())?,
            phi: pair(p, &parse_angle)?,
        })
    }
}

/// A Freeway setting as a run names it: the text it was written as (`8:8,pi:0`), which names
/// the run and is what `config.toml` and the plan lines write back, and the values parsed from
/// it, which build the environment. Made only by parsing, so it always holds a valid setting;
/// it serializes as its text.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct NamedSetting {
    text: String,
    setting: FreewaySetting,
}

impl NamedSetting {
    /// Parses `text` as [`FreewaySetting::parse`] does, keeping it.
    pub fn parse(text: &str) -> Result<Self> {
        Ok(NamedSetting {
            setting: FreewaySetting::parse(text)?,
            text: text.to_owned(),
        })
    }

    /// The setting's values.
    pub fn setting(&self) -> FreewaySetting {
        self.setting
    }

    /// The text it was parsed from.
    pub fn as_str(&self) -> &str {
        &self.text
    }
}

impl std::fmt::Display for NamedSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

impl TryFrom<String> for NamedSetting {
    type Error = Error;
    fn try_from(text: String) -> Result<Self> {
        NamedSetting::parse(&text)
    }
}

impl From<NamedSetting> for String {
    fn from(s: NamedSetting) -> String {
        s.text
    }
}

/// Freeway On-Ramp: goal `i` pays `A sin(omega_i / 4 * p + phi_i) + c` on arrival, where the
/// phase `p = 2pi (t mod P) / P` is the time of day.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FreewayOnRamp {
    grid: Grid,
    /// The reward setting.
    pub setting: FreewaySetting,
    /// Amplitude `A` (20).
    pub amplitude: f32,
    /// Offset `c` (5).
    pub offset: f32,
    /// Cycle length `P` in steps (64).
    pub period: u64,
}

impl FreewayOnRamp {
    /// A Freeway world with `docs/environments.md`'s constants.
    pub fn new(grid: GridConfig, setting: FreewaySetting) -> Result<Self> {
        Ok(FreewayOnRamp {
            grid: Grid::new(grid)?,
            setting,
            amplitude: 20.0,
            offset: 5.0,
            period: 64,
        })
    }

    /// Goal `i`'s reward at phase `p`.
    pub fn goal_reward(&self, i: usize, p: f32) -> f32 {
        self.amplitude * (self.setting.omega[i] / 4.0 * p + self.setting.phi[i]).sin() + self.offset
    }

    /// The agent's cell.
    pub fn agent(&self) -> (i32, i32) {
        self.grid.agent
    }

    /// The global clock.
    pub fn clock(&self) -> u64 {
        self.grid.clock
    }
}

impl Environment for FreewayOnRamp {
    fn text_frame(&self) -> Option<String> {
        Some(self.grid.text())
    }
    fn observation_dim(&self) -> usize {
        self.grid.obs.len()
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(Move::ALL.len())
    }
    fn reset(&mut self, seed: Option<u64>) {
        self.grid.reset(seed);
    }
    fn observation(&self) -> &[f32] {
        &self.grid.obs
    }
    fn phase(&self) -> f32 {
        TAU * (self.grid.clock % self.period) as f32 / self.period as f32
    }
    fn step(&mut self, action: Action<'_>) -> Step {
        let p = self.phase();
        self.grid.push(discrete(action).delta());
        let rewards = [self.goal_reward(0, p), self.goal_reward(1, p)];
        self.grid.finish(|i| rewards[i])
    }
    fn save_state(&self) -> Result<Vec<u8>> {
        super::save_serde(self)
    }
    fn load_state(&mut self, state: &[u8]) -> Result<()> {
        *self = super::load_serde(state)?;
        Ok(())
    }
}

/// Flying with Wind's wind and goals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindConfig {
    /// Probability that the wind pushes the agent in a step.
    pub p_wind: f32,
    /// Number of wind directions `k`, evenly spaced (8 by default, also 4).
    pub directions: u32,
    /// Steps a drawn direction holds.
    pub hold: u32,
    /// Rewards of goal 1 `(0, 11)` and goal 2 `(11, 11)`.
    pub goal_rewards: [f32; 2],
}

impl Default for WindConfig {
    fn default() -> Self {
        WindConfig {
            p_wind: 0.6,
            directions: 8,
            hold: 4,
            goal_rewards: [-20.0, 20.0],
        }
    }
}

/// Flying with Wind: the wind blows toward one of `k` directions, redrawn every `hold` steps,
/// and pushes the drone one cell with probability `p_wind`. The phase is the wind's angle.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FlyingWithWind {
    grid: Grid,
    /// The wind and goals.
    pub wind: WindConfig,
    direction: u32,
    held: u32,
}

impl FlyingWithWind {
    /// A Wind world.
    pub fn new(grid: GridConfig, wind: WindConfig) -> Result<Self> {
        if !(0.0..=1.0).contains(&wind.p_wind) || wind.directions == 0 || wind.hold == 0 {
            return Err(Error::Usage(
                "wind: need 0 <= p_wind <= 1, directions >= 1, hold >= 1".into(),
            ));
        }
        let mut w = FlyingWithWind {
            grid: Grid::new(grid)?,
            wind,
            direction: 0,
            held: 0,
        };
        w.direction = w.grid.rng.random_range(0..wind.directions);
        Ok(w)
    }

    /// The cell the wind pushes toward from the origin: `(round cos, round sin)` of its angle.
    pub fn wind_delta(&self) -> (i32, i32) {
        let a = self.phase();
        (a.cos().round() as i32, a.sin().round() as i32)
    }

    /// The agent's cell.
    pub fn agent(&self) -> (i32, i32) {
        self.grid.agent
    }
}

impl Environment for FlyingWithWind {
    fn text_frame(&self) -> Option<String> {
        Some(self.grid.text())
    }
    fn observation_dim(&self) -> usize {
        self.grid.obs.len()
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(Move::ALL.len())
    }
    fn reset(&mut self, seed: Option<u64>) {
        self.grid.reset(seed);
    }
    fn observation(&self) -> &[f32] {
        &self.grid.obs
    }
    fn phase(&self) -> f32 {
        TAU * self.direction as f32 / self.wind.directions as f32
    }
    fn step(&mut self, action: Action<'_>) -> Step {
        self.grid.push(discrete(action).delta());
        if self.grid.goal().is_none() && self.grid.rng.random::<f32>() < self.wind.p_wind {
            self.grid.blow(self.wind_delta());
        }
        let rewards = self.wind.goal_rewards;
        let step = self.grid.finish(|i| rewards[i]);
        self.held += 1;
        if self.held >= self.wind.hold {
            self.held = 0;
            self.direction = self.grid.rng.random_range(0..self.wind.directions);
        }
        step
    }
    fn save_state(&self) -> Result<Vec<u8>> {
        super::save_serde(self)
    }
    fn load_state(&mut self, state: &[u8]) -> Result<()> {
        *self = super::load_serde(state)?;
        Ok(())
    }
}
