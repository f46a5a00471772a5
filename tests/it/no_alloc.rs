//! The runtime acts without touching the heap: a counting global allocator sees zero
//! allocations over 10,000 actions of each policy kind.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use crate::support::*;
use phaserl::export::{Head, Variant};
use phaserl::runtime::{Policy, Workspace};

struct Counting;

thread_local! {
    // Only this thread's allocations count: tests run side by side on the harness's threads.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn note_allocation() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
    }
}

// SAFETY: every call goes straight to the system allocator with the caller's own arguments, so
// `GlobalAlloc`'s contract holds as it does for `System`; counting touches only a thread-local.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: the caller's `layout` satisfies `alloc`'s contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` (every allocation here does) with this `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        // SAFETY: as for `dealloc`, and the caller's `new_size` satisfies `realloc`'s contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = ALLOCATIONS.with(Cell::get);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCATIONS.with(Cell::get) - before)
}

#[test]
fn the_counter_sees_allocations() {
    let (v, n) = count(|| vec![1u8; 64]);
    assert_eq!(v.len(), 64);
    assert!(n >= 1, "the counting allocator must see a Vec allocation");
}

#[test]
fn ten_thousand_actions_allocate_nothing() {
    let cases = [
        (
            Variant::Functioned { control_points: 4 },
            vec![30, 8, 8, 5],
            Head::QValues,
        ),
        (Variant::InputSinCos, vec![30, 8, 8, 5], Head::QValues),
        (
            Variant::Functioned { control_points: 4 },
            vec![11, 64, 32, 3],
            Head::Actor,
        ),
    ];
    for (i, (variant, widths, head)) in cases.into_iter().enumerate() {
        let (_, bytes) = random_policy(variant, &widths, head, true, 500 + i as u64);
        let obs: Vec<Vec<f32>> = (0..100)
            .map(|s| {
                (0..widths[0])
                    .map(|j| ((s * 7 + j) as f32 * 0.13).sin())
                    .collect()
            })
            .collect();
        let (checksum, allocations) = count(|| {
            let mut ws = Workspace::<128>::new();
            let policy = Policy::load(&bytes, &ws).unwrap();
            let mut checksum = 0.0f32;
            for step in 0..10_000 {
                let d = policy
                    .act(&mut ws, &obs[step % obs.len()], step as f32 * 0.01)
                    .unwrap();
                checksum += d.outputs[0];
            }
            checksum
        });
        assert!(checksum.is_finite());
        assert_eq!(
            allocations, 0,
            "{variant:?} {head:?}: the runtime allocated"
        );
    }
}

#[test]
fn a_batch_allocates_nothing() {
    let (_, bytes) = random_policy(
        Variant::Functioned { control_points: 4 },
        &[11, 64, 32, 3],
        Head::Actor,
        true,
        77,
    );
    let policy = Policy::from_bytes(&bytes).unwrap();
    let rows = 100;
    let obs: Vec<f32> = (0..rows * 11).map(|j| (j as f32 * 0.13).sin()).collect();
    let phases: Vec<f32> = (0..rows).map(|r| r as f32 * 0.07).collect();
    let mut scratch = vec![0.0f32; policy.batch_scratch_len()];
    let ((seen, result), allocations) = count(|| {
        let mut seen = 0;
        let result = policy.act_many(&mut scratch, &obs, &phases, |_, _| seen += 1);
        (seen, result)
    });
    result.unwrap();
    assert_eq!(seen, rows);
    assert_eq!(allocations, 0, "act_many allocated");
}

#[test]
fn a_recurrent_episode_allocates_nothing() {
    use phaserl::export::Activation;
    use phaserl::runtime::RecurrentState;
    use phaserl::trainer::nn::RecurrentNet;
    let net = RecurrentNet::<f32>::new(
        Variant::Functioned { control_points: 4 },
        10,
        8,
        &[8, 5],
        &[Activation::Relu, Activation::Linear],
        &mut rng(3),
    )
    .unwrap();
    let bytes = recurrent_policy_bytes(&net);
    let obs: Vec<f32> = (0..10).map(|j| j as f32 * 0.1).collect();
    let (checksum, allocations) = count(|| {
        let mut ws = Workspace::<64>::new();
        let mut state = RecurrentState::<8>::new();
        let policy = Policy::load(&bytes, &ws).unwrap();
        let mut checksum = 0.0f32;
        for step in 0..1000 {
            checksum += policy
                .step(&mut ws, &mut state, &obs, step as f32 * 0.05)
                .unwrap()
                .outputs[0];
        }
        state.reset();
        checksum
    });
    assert!(checksum.is_finite());
    assert_eq!(allocations, 0, "a recurrent episode allocated");
}

#[test]
fn replaying_a_log_allocates_nothing() {
    // The committed logs, as a device would replay them from flash.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    for name in ["q_phase", "drqn_phase", "actor_phase"] {
        let policy = std::fs::read(dir.join(format!("{name}.phrl"))).unwrap();
        let log = std::fs::read(dir.join(format!("{name}.log"))).unwrap();
        let mut ws = Box::new(Workspace::<128>::new());
        let mut state = [0.0f32; 32];
        let (r, n) = count(|| {
            let p = Policy::load(&policy, &*ws).unwrap();
            let l = phaserl::export::log::Log::parse(&log).unwrap();
            phaserl::runtime::replay(&p, &l, &mut *ws, &mut state).unwrap()
        });
        assert!(r.is_exact() && r.matched > 0, "{name}");
        assert_eq!(n, 0, "{name}: {n} allocations");
    }
}
