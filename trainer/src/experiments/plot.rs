//! Learning-curve plots (the paper's Figure 3) and performance profiles. A curve is, at each
//! point, the interquartile mean across seeds with its 95% percentile-bootstrap band over seeds
//! (Agarwal et al. 2021): one seed that never reaches a goal neither drags the line down nor,
//! alone, stretches the band to -1000. Every bootstrap is seeded, so a figure made twice is
//! the same pixels.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::experiments::stats;
use crate::{Error, Result};

/// Episodes averaged into each point of a curve.
pub const WINDOW: usize = 500;

/// Fonts are looked up here (Debian's `fonts-dejavu-core`).
const FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

fn register_font() -> Result<()> {
    static DONE: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let bytes = std::fs::read(FONT)
            .map_err(|e| format!("{FONT}: {e} (install Debian's fonts-dejavu-core)"))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{FONT}: not a usable font"))
    })
    .clone()
    .map_err(|what| Error::Plot {
        path: FONT.into(),
        what,
    })
}

/// The trailing mean over up to `WINDOW` previous values at every index.
pub fn trailing_mean(values: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(values.len());
    let mut sum = 0.0;
    for (i, v) in values.iter().enumerate() {
        sum += v;
        if i >= WINDOW {
            sum -= values[i - WINDOW];
        }
        out.push(sum / (i + 1).min(WINDOW) as f64);
    }
    out
}

/// Bootstrap resamples behind every band a figure draws, a curve's or a profile's (rliable's
/// default for its profiles' bands).
pub const BAND_RESAMPLES: usize = 2_000;

/// Points drawn per learning curve at most (the figure is 900 pixels wide).
const CURVE_POINTS: usize = 300;

/// Draws `curves` (a label and the per-seed episode returns) into a PNG at `path`, atomically.
pub fn learning_curves(path: &Path, title: &str, curves: &[(String, Vec<Vec<f64>>)]) -> Result<()> {
    let data: Vec<(&str, Series)> = curves
        .iter()
        .map(|(l, seeds)| {
            let smoothed: Vec<Vec<f64>> = seeds.iter().map(|s| trailing_mean(s)).collect();
            // Over the episodes every seed reached, at most CURVE_POINTS of them, the last
            // always among them.
            let len = smoothed.iter().map(Vec::len).min().unwrap_or(0);
            let every = len.div_ceil(CURVE_POINTS).max(1);
            let mut series = Series::default();
            for i in (0..len).filter(|i| i % every == 0 || i + 1 == len) {
                let values: Vec<f64> = smoothed.iter().map(|s| s[i]).collect();
                series.push(i as f64, &values);
            }
            (l.as_str(), series)
        })
        .collect();
    let y = format!("IQM across seeds of the mean return, previous {WINDOW} episodes");
    draw(path, title, ("training episode", &y), &data)
}

/// One seed's training episodes as `(env_step at its end, return)`.
pub type StepCurve = Vec<(u64, f64)>;

/// Points of a curve over environment steps.
pub const STEP_BINS: usize = 50;

/// Draws `curves` (a label and, per seed, every training episode's `(env_step at its end,
/// return)`) over `total` environment steps: each seed's mean return of the episodes that ended
/// in each of [`STEP_BINS`] equal step ranges (a range without one repeats the previous value),
/// then the IQM across seeds and its bootstrap band. Variants with different episode lengths
/// compare at equal experience this way.
pub fn step_curves(
    path: &Path,
    title: &str,
    total: u64,
    curves: &[(String, Vec<StepCurve>)],
) -> Result<()> {
    let width = total.max(1) as f64 / STEP_BINS as f64;
    let binned = |episodes: &StepCurve| -> Vec<f64> {
        let mut sums = vec![(0.0, 0usize); STEP_BINS];
        for &(step, ret) in episodes {
            let b = ((step.saturating_sub(1)) as f64 / width) as usize;
            let slot = &mut sums[b.min(STEP_BINS - 1)];
            slot.0 += ret;
            slot.1 += 1;
        }
        let mut last = f64::NAN;
        sums.iter()
            .map(|&(s, n)| {
                if n > 0 {
                    last = s / n as f64;
                }
                last
            })
            .collect()
    };
    let data: Vec<(&str, Series)> = curves
        .iter()
        .map(|(label, seeds)| {
            let per_seed: Vec<Vec<f64>> = seeds.iter().map(binned).collect();
            let mut series = Series::default();
            for i in 0..STEP_BINS {
                let values: Vec<f64> = per_seed
                    .iter()
                    .map(|s| s[i])
                    .filter(|v| v.is_finite())
                    .collect();
                if values.is_empty() {
                    continue;
                }
                series.push((i + 1) as f64 * width, &values);
            }
            (label.as_str(), series)
        })
        .collect();
    let y = format!(
        "IQM across seeds of the mean return of the episodes ending in each {} steps",
        width.round()
    );
    draw(path, title, ("environment step", &y), &data)
}

/// Draws evaluation curves into a PNG at `path`: per label and per seed, `(env_step, mean
/// return)` of each evaluation during training; at every step that all of a label's seeds
/// reached, the IQM across seeds and its bootstrap band (at 3 seeds the IQM is their mean and
/// the band runs from the lowest seed to the highest: each of them alone makes up 1 in 27
/// resamples, more than the 2.5% cut off; a test checks it on the seeded draws).
pub fn evaluation_curves(
    path: &Path,
    title: &str,
    curves: &[(String, Vec<StepCurve>)],
) -> Result<()> {
    let data: Vec<(&str, Series)> = curves
        .iter()
        .map(|(label, seeds)| {
            let len = seeds.iter().map(Vec::len).min().unwrap_or(0);
            let mut series = Series::default();
            for i in 0..len {
                let values: Vec<f64> = seeds.iter().map(|s| s[i].1).collect();
                series.push(seeds[0][i].0 as f64, &values);
            }
            (label.as_str(), series)
        })
        .collect();
    draw(
        path,
        title,
        (
            "environment step",
            "evaluation return (greedy, through the runtime)",
        ),
        &data,
    )
}

/// Thresholds a performance profile is drawn at.
pub const PROFILE_POINTS: usize = 101;

/// Draws performance profiles into a PNG at `path`: per label, the share of its runs whose
/// score is above each threshold (rliable's score distribution), over thresholds from the
/// lowest to the highest score of all runs, the band its 95% bootstrap interval (seeded).
pub fn performance_profiles(
    path: &Path,
    title: &str,
    score: &str,
    runs: &[(String, Vec<f64>)],
) -> Result<()> {
    let all = runs.iter().flat_map(|(_, r)| r.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 1.0, lo + 1.0)
    };
    let thresholds: Vec<f64> = (0..PROFILE_POINTS)
        .map(|i| lo + (hi - lo) * i as f64 / (PROFILE_POINTS - 1) as f64)
        .collect();
    let data: Vec<(&str, Series)> = runs
        .iter()
        .filter(|(_, r)| !r.is_empty())
        .map(|(label, r)| {
            let band = thresholds
                .iter()
                .map(|&t| {
                    let e = stats::stratified(
                        &[r],
                        |v| stats::fraction_failed(v, |x| x > t),
                        BAND_RESAMPLES,
                        stats::BOOTSTRAP_SEED,
                    );
                    (e.low, e.high)
                })
                .collect();
            let series = Series {
                x: thresholds.clone(),
                line: stats::profile(r, &thresholds),
                band,
            };
            (label.as_str(), series)
        })
        .collect();
    draw_from(path, title, (score, "fraction of runs above"), lo, &data)
}

/// One drawn curve: x positions, the line and its band.
#[derive(Debug, Default)]
struct Series {
    x: Vec<f64>,
    line: Vec<f64>,
    band: Vec<(f64, f64)>,
}

impl Series {
    /// A point at `x`: the IQM of the seeds' `values` and its 95% bootstrap band over seeds.
    fn push(&mut self, x: f64, values: &[f64]) {
        let e = stats::stratified(&[values], stats::iqm, BAND_RESAMPLES, stats::BOOTSTRAP_SEED);
        self.x.push(x);
        self.line.push(e.point);
        self.band.push((e.low, e.high));
    }
}

fn draw(path: &Path, title: &str, axes: (&str, &str), data: &[(&str, Series)]) -> Result<()> {
    draw_from(path, title, axes, 0.0, data)
}

/// [`draw`] with the x axis starting at `x_min`.
fn draw_from(
    path: &Path,
    title: &str,
    axes: (&str, &str),
    x_min: f64,
    data: &[(&str, Series)],
) -> Result<()> {
    register_font()?;
    let x_max = data
        .iter()
        .flat_map(|d| d.1.x.last())
        .fold(1.0f64, |m, &x| m.max(x));
    let (lo, hi) = data
        .iter()
        .flat_map(|d| d.1.band.iter())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(l, h)| {
            (a.min(l), b.max(h))
        });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    // The encoder picks the format from the extension, so the temporary file ends in .png too.
    let name = path
        .file_name()
        .map_or("curves".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.tmp.png"));
    let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(&tmp, (900, 540)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x_min..x_max, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc(axes.0)
            .y_desc(axes.1)
            .draw()?;
        let palette = [
            RGBColor(31, 119, 180),
            RGBColor(44, 160, 44),
            RGBColor(148, 103, 189),
            RGBColor(214, 39, 40),
            RGBColor(255, 127, 14),
            RGBColor(140, 86, 75),
            RGBColor(227, 119, 194),
            RGBColor(127, 127, 127),
        ];
        for (i, (label, series)) in data.iter().enumerate() {
            let color = palette[i % palette.len()];
            let upper = series.x.iter().zip(&series.band).map(|(&x, b)| (x, b.1));
            let lower: Vec<(f64, f64)> = series
                .x
                .iter()
                .zip(&series.band)
                .map(|(&x, b)| (x, b.0))
                .rev()
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(
                upper.chain(lower).collect::<Vec<_>>(),
                color.mix(0.18),
            )))?;
            chart
                .draw_series(LineSeries::new(
                    series.x.iter().copied().zip(series.line.iter().copied()),
                    color.stroke_width(2),
                ))?
                .label(*label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| Error::Plot {
        path: path.display().to_string(),
        what: e.to_string(),
    })?;
    std::fs::rename(&tmp, path).map_err(Error::io(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_is_the_iqm_across_seeds_within_its_bootstrap_band() {
        let mut s = Series::default();
        let seeds = [-1000.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 22.0];
        s.push(5.0, &seeds);
        // Two cut from each end of eight: the mean of 12, 14, 16, 18.
        assert_eq!((s.x[0], s.line[0]), (5.0, 15.0));
        let (low, high) = s.band[0];
        assert!(low < 15.0 && 15.0 < high, "{low} {high}");
        // A resample's middle half can hold the -1000 run, but not in 95% of them.
        assert!(low > -1000.0 && low < 12.0 && high <= 22.0, "{low} {high}");
    }

    #[test]
    fn at_three_seeds_the_line_is_their_mean_and_the_band_their_range() {
        let mut s = Series::default();
        s.push(0.0, &[300.0, -50.0, 1200.0]);
        s.push(1.0, &[7.0, 7.0, 7.0]);
        assert_eq!(s.line, [(300.0 - 50.0 + 1200.0) / 3.0, 7.0]);
        assert_eq!(s.band, [(-50.0, 1200.0), (7.0, 7.0)]);
    }
}
