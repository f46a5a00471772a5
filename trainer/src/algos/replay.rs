//! Experience replay: a fixed-capacity ring of transitions, sampled uniformly as single
//! transitions (DQN, DDPG) or as runs of consecutive steps of one episode (DRQN).

use rand::{Rng, RngExt};

/// One transition with its phases.
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    /// Observation the action was chosen on.
    pub obs: &'a [f32],
    /// Phase at that observation.
    pub phase: f32,
    /// The action (index for discrete, values for continuous).
    pub action: &'a [f32],
    /// Reward received.
    pub reward: f32,
    /// Observation after the step.
    pub next_obs: &'a [f32],
    /// Phase after the step.
    pub next_phase: f32,
    /// Whether the step ended in a terminal state (no bootstrapping).
    pub terminated: bool,
    /// Whether the episode was cut off after the step (it ends, but bootstraps).
    pub truncated: bool,
}

/// A uniformly sampled batch, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// `n x obs`.
    pub obs: Vec<f32>,
    /// `n`.
    pub phases: Vec<f32>,
    /// `n x action width`.
    pub actions: Vec<f32>,
    /// `n`.
    pub rewards: Vec<f32>,
    /// `n x obs`.
    pub next_obs: Vec<f32>,
    /// `n`.
    pub next_phases: Vec<f32>,
    /// `n`, 1 where terminated.
    pub done: Vec<f32>,
}

/// A ring buffer of the last `capacity` transitions. It serialises (for checkpoints) only the
/// transitions it holds, so a checkpoint early in a run with a million-transition capacity is
/// small.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    action_dim: usize,
    len: usize,
    head: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    phases: Vec<f32>,
    next_phases: Vec<f32>,
    rewards: Vec<f32>,
    done: Vec<f32>,
    /// Which episode each transition belongs to, counted from 0.
    episodes: Vec<u64>,
    episode: u64,
}

/// The serialised form of a [`ReplayBuffer`]: its sizes and the first `len` rows of each
/// column (a buffer that has not wrapped holds rows `0..len`; one that has, every row).
#[derive(serde::Serialize, serde::Deserialize)]
struct StoredReplay<C> {
    capacity: usize,
    obs_dim: usize,
    action_dim: usize,
    len: usize,
    head: usize,
    episode: u64,
    obs: C,
    next_obs: C,
    actions: C,
    phases: C,
    next_phases: C,
    rewards: C,
    done: C,
    episodes: Vec<u64>,
}

impl serde::Serialize for ReplayBuffer {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let (n, d, a) = (self.len, self.obs_dim, self.action_dim);
        StoredReplay::<&[f32]> {
            capacity: self.capacity,
            obs_dim: d,
            action_dim: a,
            len: n,
            head: self.head,
            episode: self.episode,
            obs: &self.obs[..n * d],
            next_obs: &self.next_obs[..n * d],
            actions: &self.actions[..n * a],
            phases: &self.phases[..n],
            next_phases: &self.next_phases[..n],
            rewards: &self.rewards[..n],
            done: &self.done[..n],
            episodes: self.episodes[..n].to_vec(),
        }
        .serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for ReplayBuffer {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = StoredReplay::<Vec<f32>>::deserialize(d)?;
        let (c, n, od, ad) = (s.capacity, s.len, s.obs_dim, s.action_dim);
        let wrapped = n == c;
        let consistent = c >= 1
            && n <= c
            && (s.head == n || (wrapped && s.head < c))
            && n.checked_mul(od.max(ad)).is_some()
            && s.obs.len() == n * od
            && s.next_obs.len() == n * od
            && s.actions.len() == n * ad
            && [&s.phases, &s.next_phases, &s.rewards, &s.done]
                .iter()
                .all(|v| v.len() == n)
            && s.episodes.len() == n;
        if !consistent {
            return Err(serde::de::Error::custom("inconsistent replay buffer"));
        }
        let grow = |mut v: Vec<f32>, width: usize| {
            v.resize(c * width, 0.0);
            v
        };
        let mut episodes = s.episodes;
        episodes.resize(c, 0);
        Ok(ReplayBuffer {
            capacity: c,
            obs_dim: od,
            action_dim: ad,
            len: n,
            head: s.head,
            obs: grow(s.obs, od),
            next_obs: grow(s.next_obs, od),
            actions: grow(s.actions, ad),
            phases: grow(s.phases, 1),
            next_phases: grow(s.next_phases, 1),
            rewards: grow(s.rewards, 1),
            done: grow(s.done, 1),
            episodes,
            episode: s.episode,
        })
    }
}

/// Sequences of consecutive steps, time-major: entry `t` of each field holds step `t` of every
/// sequence, row-major over sequences. A sequence that meets its episode's end early is padded
/// with zeros and masked out from there.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SequenceBatch {
    /// Steps per sequence.
    pub steps: usize,
    /// Sequences.
    pub sequences: usize,
    /// `steps + 1` entries of `sequences x obs`: entry `t + 1` is the observation after step `t`.
    pub obs: Vec<Vec<f32>>,
    /// `steps + 1` entries of `sequences`, the phases of `obs`.
    pub phases: Vec<Vec<f32>>,
    /// `steps` entries of `sequences x action width`.
    pub actions: Vec<Vec<f32>>,
    /// `steps` entries of `sequences`.
    pub rewards: Vec<Vec<f32>>,
    /// `steps` entries of `sequences`, 1 where the step terminated.
    pub done: Vec<Vec<f32>>,
    /// `steps` entries of `sequences`, 1 where the step is real, 0 where it is padding.
    pub mask: Vec<Vec<f32>>,
}

impl Batch {
    /// Transitions in the batch.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether it is empty.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

impl ReplayBuffer {
    /// An empty buffer for `capacity` transitions (at least 1).
    pub fn new(capacity: usize, obs_dim: usize, action_dim: usize) -> Self {
        let capacity = capacity.max(1);
        ReplayBuffer {
            capacity,
            obs_dim,
            action_dim,
            len: 0,
            head: 0,
            obs: vec![0.0; capacity * obs_dim],
            next_obs: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * action_dim],
            phases: vec![0.0; capacity],
            next_phases: vec![0.0; capacity],
            rewards: vec![0.0; capacity],
            done: vec![0.0; capacity],
            episodes: vec![0; capacity],
            episode: 0,
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds a transition, overwriting the oldest once full.
    pub fn push(&mut self, t: Transition<'_>) {
        let (i, d, a) = (self.head, self.obs_dim, self.action_dim);
        self.obs[i * d..(i + 1) * d].copy_from_slice(t.obs);
        self.next_obs[i * d..(i + 1) * d].copy_from_slice(t.next_obs);
        self.actions[i * a..(i + 1) * a].copy_from_slice(t.action);
        self.phases[i] = t.phase;
        self.next_phases[i] = t.next_phase;
        self.rewards[i] = t.reward;
        self.done[i] = if t.terminated { 1.0 } else { 0.0 };
        self.episodes[i] = self.episode;
        if t.terminated || t.truncated {
            self.episode += 1;
        }
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Recomputes every held transition's two phases from its observations (the fine-tuning
    /// switch, once a phase estimator exists for data gathered without one).
    pub fn relabel_phases(&mut self, mut phase_of: impl FnMut(&[f32]) -> f32) {
        let d = self.obs_dim;
        for i in 0..self.len {
            self.phases[i] = phase_of(&self.obs[i * d..(i + 1) * d]);
            self.next_phases[i] = phase_of(&self.next_obs[i * d..(i + 1) * d]);
        }
    }

    /// Fills `out` with `n` transitions drawn uniformly with replacement (nothing if empty).
    pub fn sample(&self, rng: &mut impl Rng, n: usize, out: &mut Batch) {
        let (d, a) = (self.obs_dim, self.action_dim);
        for v in [
            &mut out.obs,
            &mut out.phases,
            &mut out.actions,
            &mut out.rewards,
            &mut out.next_obs,
            &mut out.next_phases,
            &mut out.done,
        ] {
            v.clear();
        }
        if self.len == 0 {
            return;
        }
        for _ in 0..n {
            let i = rng.random_range(0..self.len);
            out.obs.extend_from_slice(&self.obs[i * d..(i + 1) * d]);
            out.next_obs
                .extend_from_slice(&self.next_obs[i * d..(i + 1) * d]);
            out.actions
                .extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            out.phases.push(self.phases[i]);
            out.next_phases.push(self.next_phases[i]);
            out.rewards.push(self.rewards[i]);
            out.done.push(self.done[i]);
        }
    }

    /// Where the `age`-th oldest transition held lives in the ring.
    fn slot(&self, age: usize) -> usize {
        let oldest = if self.len < self.capacity {
            0
        } else {
            self.head
        };
        (oldest + age) % self.capacity
    }

    /// Fills `out` with `n` sequences of up to `steps` consecutive steps of one episode each
    /// (Hausknecht and Stone's "bootstrapped random updates"): each starts at a held transition
    /// drawn uniformly with replacement and runs until `steps` steps, the episode's end or the
    /// newest transition. Nothing is sampled if the buffer is empty.
    pub fn sample_sequences(
        &self,
        rng: &mut impl Rng,
        n: usize,
        steps: usize,
        out: &mut SequenceBatch,
    ) {
        let (d, a) = (self.obs_dim, self.action_dim);
        let n = if self.len == 0 { 0 } else { n };
        out.steps = steps;
        out.sequences = n;
        let fill = |v: &mut Vec<Vec<f32>>, entries: usize, width: usize| {
            v.resize(entries, Vec::new());
            for e in v.iter_mut() {
                e.clear();
                e.resize(n * width, 0.0);
            }
        };
        fill(&mut out.obs, steps + 1, d);
        fill(&mut out.phases, steps + 1, 1);
        fill(&mut out.actions, steps, a);
        fill(&mut out.rewards, steps, 1);
        fill(&mut out.done, steps, 1);
        fill(&mut out.mask, steps, 1);
        for s in 0..n {
            let first = rng.random_range(0..self.len);
            let episode = self.episodes[self.slot(first)];
            for t in 0..steps {
                let age = first + t;
                if age >= self.len || self.episodes[self.slot(age)] != episode {
                    break;
                }
                let i = self.slot(age);
                out.obs[t][s * d..(s + 1) * d].copy_from_slice(&self.obs[i * d..(i + 1) * d]);
                out.obs[t + 1][s * d..(s + 1) * d]
                    .copy_from_slice(&self.next_obs[i * d..(i + 1) * d]);
                out.phases[t][s] = self.phases[i];
                out.phases[t + 1][s] = self.next_phases[i];
                out.actions[t][s * a..(s + 1) * a]
                    .copy_from_slice(&self.actions[i * a..(i + 1) * a]);
                out.rewards[t][s] = self.rewards[i];
                out.done[t][s] = self.done[i];
                out.mask[t][s] = 1.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    fn push(b: &mut ReplayBuffer, v: f32) {
        b.push(Transition {
            obs: &[v, v],
            phase: v,
            action: &[v],
            reward: v,
            next_obs: &[v + 1.0, v + 1.0],
            next_phase: v + 1.0,
            terminated: v as i32 % 2 == 0,
            truncated: false,
        });
    }

    #[test]
    fn keeps_the_last_capacity_transitions_and_samples_whole_rows() {
        let mut b = ReplayBuffer::new(5, 2, 1);
        for v in 0..12 {
            push(&mut b, v as f32);
        }
        assert_eq!(b.len(), 5);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut batch = Batch::default();
        b.sample(&mut rng, 2000, &mut batch);
        let mut seen = std::collections::BTreeSet::new();
        for i in 0..2000 {
            let v = batch.rewards[i];
            assert!((7.0..=11.0).contains(&v), "{v} was overwritten");
            assert_eq!(batch.obs[2 * i], v);
            assert_eq!(batch.next_obs[2 * i + 1], v + 1.0);
            assert_eq!(batch.actions[i], v);
            assert_eq!(batch.phases[i], v);
            assert_eq!(batch.next_phases[i], v + 1.0);
            assert_eq!(batch.done[i], if v as i32 % 2 == 0 { 1.0 } else { 0.0 });
            seen.insert(v as i32);
        }
        assert_eq!(
            seen.len(),
            5,
            "uniform sampling reaches every stored transition"
        );
    }

    /// A checkpoint holds only the stored rows, and reads back as the same buffer, before and
    /// after it wraps; a corrupted size is refused.
    #[test]
    fn serialises_only_what_it_holds() {
        for pushed in [0, 3, 5, 12] {
            let mut b = ReplayBuffer::new(5, 2, 1);
            for v in 0..pushed {
                push(&mut b, v as f32);
            }
            let bytes = postcard::to_allocvec(&b).unwrap();
            let back: ReplayBuffer = postcard::from_bytes(&bytes).unwrap();
            assert_eq!(back, b, "{pushed} pushed");
            let full = postcard::to_allocvec(&ReplayBuffer::new(1000, 2, 1)).unwrap();
            assert!(
                full.len() < 64,
                "an empty buffer stores no rows: {} bytes",
                full.len()
            );
        }
        let mut b = ReplayBuffer::new(5, 2, 1);
        push(&mut b, 1.0);
        let mut stored = postcard::to_allocvec(&b).unwrap();
        stored[3] = 4; // len 4 with one row stored
        assert!(postcard::from_bytes::<ReplayBuffer>(&stored).is_err());
    }
}
