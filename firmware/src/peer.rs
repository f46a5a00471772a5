//! CMSIS-NN beside the runtime (`cfg(peer)`, set by `build.rs` when `PHASERL_FIRMWARE_PEER`
//! names a CMSIS-NN checkout): the embedded plain integer policy's three dense layers run
//! through `arm_fully_connected_per_channel_s8` with the file's own int8 weights, int32 biases,
//! multipliers and shifts, and the instructions of the three calls are counted as the runtime's
//! are. The int8 activations between layers are compared with the runtime's, value by value,
//! through `Policy::decide_probed`. The last layer differs by design: the runtime dequantizes
//! its accumulators to f32, CMSIS-NN requantizes to int8, here with a scale of 8/255 (a
//! pre-tanh range of +-4); the actions are compared after the tanh.

use phaserl_export::integer::{i32_at, quantize_multiplier};
use phaserl_runtime::math::integer::quantize;
use phaserl_runtime::probe::LayerInput;
use phaserl_runtime::{Observation, Policy, Workspace};

use cortex_m_semihosting::hprintln;

use crate::{Case, WIDTH, ticks};

unsafe extern "C" {
    fn phaserl_peer_fc(
        input: *const i8,
        inputs: i32,
        weights: *const i8,
        bias: *const i32,
        multiplier: *const i32,
        shift: *const i32,
        outputs: i32,
        input_offset: i32,
        output_offset: i32,
        activation_min: i32,
        activation_max: i32,
        output: *mut i8,
    ) -> i32;
}

/// One layer's arguments, copied to aligned RAM (the file's i32 arrays may be unaligned, and
/// CMSIS-NN reads them in pairs).
struct Layer<'a> {
    weights: &'a [u8],
    inputs: usize,
    outputs: usize,
    input_offset: i32,
    output_offset: i32,
    min: i32,
    bias: [i32; WIDTH],
    multiplier: [i32; WIDTH],
    shift: [i32; WIDTH],
}

/// The pre-tanh int8 scale given to CMSIS-NN's last layer.
const LAST_SCALE: f32 = 8.0 / 255.0;

pub fn compare(case: &Case, per_tick: u32, ws: &mut Workspace<WIDTH>) -> bool {
    let Ok(policy) = Policy::load(case.policy, ws) else {
        hprintln!("peer: the policy does not load");
        return false;
    };
    let file = policy.file();
    let n = file.header().layers.len();
    if n != 3 || file.header().variant.control_points() != 1 {
        hprintln!("peer: needs a plain (np) three-layer integer policy");
        return false;
    }
    let mut layers: [Option<Layer<'_>>; 3] = [None, None, None];
    for (l, slot) in layers.iter_mut().enumerate() {
        let (Some(d), Some(spec)) = (file.integer_dense(l), file.header().layers.get(l)) else {
            hprintln!("peer: layer {} is not an integer dense layer", l);
            return false;
        };
        let (inputs, outputs) = (spec.inputs(), spec.outputs());
        let mut layer = Layer {
            weights: d.weights,
            inputs,
            outputs,
            input_offset: -i32::from(d.input.zero_point),
            output_offset: 0,
            min: -128,
            bias: [0; WIDTH],
            multiplier: [0; WIDTH],
            shift: [0; WIDTH],
        };
        for o in 0..outputs {
            layer.bias[o] = i32_at(d.bias, o);
            match d.output {
                Some(q) => {
                    layer.multiplier[o] = i32_at(d.multipliers, o);
                    layer.shift[o] = i32_at(d.shifts, o);
                    layer.output_offset = i32::from(q.zero_point);
                    // A ReLU is the clamp at the real 0.
                    layer.min = i32::from(q.zero_point);
                }
                None => {
                    let unit = f64::from(d.input.scale) * f64::from(d.scales.get(o).unwrap_or(0.0));
                    let (m, s) =
                        quantize_multiplier(unit / f64::from(LAST_SCALE)).unwrap_or((0, 0));
                    layer.multiplier[o] = m;
                    layer.shift[o] = s;
                }
            }
        }
        *slot = Some(layer);
    }
    let [Some(l0), Some(l1), Some(l2)] = &layers else {
        return false;
    };
    let spread: [f32; WIDTH] = core::array::from_fn(|i| (i % 7) as f32 * 0.3 - 0.9);
    let obs = &spread[..policy.observation_dim()];
    // The runtime, with the int8 activations it hands each layer.
    let mut input = [0i8; WIDTH];
    let mut ours = [[0i32; WIDTH]; 2];
    let q0 = file.integer().and_then(|m| m.input(0));
    let actions = match policy.decide_probed(ws, &mut [], Observation::Values(obs), 0.0, |l, v| {
        match (l, v, q0) {
            (0, LayerInput::Values(x), Some(q)) => {
                for (dst, &x) in input.iter_mut().zip(x) {
                    *dst = quantize(x, q.scale, q.zero_point) as i8;
                }
            }
            (1 | 2, LayerInput::Quantized(q), _) => {
                for (j, dst) in ours[l - 1].iter_mut().enumerate().take(q.len()) {
                    *dst = q.get(j).unwrap_or(i32::MIN);
                }
            }
            _ => {}
        }
    }) {
        Ok(d) => {
            let mut a = [0.0f32; 8];
            for (dst, v) in a.iter_mut().zip(d.outputs) {
                *dst = *v;
            }
            a
        }
        Err(e) => {
            hprintln!("peer: act FAILED: {}", e);
            return false;
        }
    };
    let (_, ours_ticks) = ticks(|| policy.act(ws, obs, 0.0).map(|d| d.outputs[0]));
    // CMSIS-NN's three layers on the same int8 input.
    let (mut h0, mut h1, mut y) = ([0i8; WIDTH], [0i8; WIDTH], [0i8; WIDTH]);
    let run = |l: &Layer<'_>, x: &[i8], out: &mut [i8]| {
        // SAFETY: every pointer is to an array at least as long as the layer's inputs or
        // outputs (WIDTH is the widest layer), and the weights slice holds outputs x inputs
        // bytes (the checked file's integer layer).
        unsafe {
            phaserl_peer_fc(
                x.as_ptr(),
                l.inputs as i32,
                l.weights.as_ptr().cast(),
                l.bias.as_ptr(),
                l.multiplier.as_ptr(),
                l.shift.as_ptr(),
                l.outputs as i32,
                l.input_offset,
                l.output_offset,
                l.min,
                127,
                out.as_mut_ptr(),
            )
        }
    };
    let ((), peer_ticks) = ticks(|| {
        run(l0, &input, &mut h0);
        run(l1, &h0, &mut h1);
        run(l2, &h1, &mut y);
    });
    let same = |ours: &[i32; WIDTH], peer: &[i8; WIDTH], n: usize| {
        (0..n).filter(|&j| ours[j] == i32::from(peer[j])).count()
    };
    let worst = (0..l2.outputs)
        .map(|o| {
            let peer = libm::tanhf(LAST_SCALE * f32::from(y[o]));
            libm::fabsf(peer - actions[o])
        })
        .fold(0.0f32, f32::max);
    let (e0, e1) = (
        same(&ours[0], &h0, l0.outputs),
        same(&ours[1], &h1, l1.outputs),
    );
    hprintln!(
        "peer: CMSIS-NN three layers {} instructions, runtime one action {} instructions ({}.{:02}x); int8 outputs equal: layer 0 {}/{}, layer 1 {}/{}; last layer after tanh within {}",
        peer_ticks * per_tick,
        ours_ticks * per_tick,
        ours_ticks * 100 / peer_ticks.max(1) / 100,
        ours_ticks * 100 / peer_ticks.max(1) % 100,
        e0,
        l0.outputs,
        e1,
        l1.outputs,
        worst
    );
    e0 == l0.outputs && e1 == l1.outputs
}
