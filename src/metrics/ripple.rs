//! Ripple: what a person sees as chattering in a plotted signal.
//!
//! A signal (a joint torque, a grasp force) sampled every physics step is
//! high-passed at `cutoff_hz` by a 4th-order Butterworth filter (two
//! biquads of the bilinear transform with pre-warping, the audio-EQ
//! cookbook's form). From `start_s` on, its content above the cutoff is cut
//! into consecutive windows of `window_s`:
//!
//! - *ripple peak-to-peak*: the median over the full windows of (max - min)
//!   of the high-passed signal, so an isolated contact transient, which
//!   lives in one window, does not count;
//! - *ripple RMS*: the median over the same windows of the RMS of the
//!   high-passed signal;
//! - *ripple ratio*: ripple peak-to-peak over the RMS of the signal itself
//!   (the unfiltered torque), the relative size of the ripple;
//! - *dominant frequency*: the peak above the cutoff of Welch's averaged
//!   periodogram (Hann windows of `window_s`, no overlap), refined by a
//!   parabola through the peak bin and its neighbours; none when the peak
//!   is the first bin above the cutoff (the slow content's leakage: no tone
//!   stands out).
//!
//! The filter is causal (it runs from t = 0, so it has settled by
//! `start_s`); a zero-phase filter (filtfilt) of the same order gives the
//! same amplitudes for a steady ripple.
//!
//! The meter keeps one window of samples and one spectrum, whatever the
//! run's length. Its buffers are sized when it is made, for a run that
//! ends at `end_s`, so feeding it samples allocates nothing.

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::Serialize;
use std::sync::{Arc, OnceLock};

/// A signal whose RMS is below this is zero (rounding residue): it has
/// no ripple ratio and no dominant frequency.
pub const ZERO_RMS: f64 = 1e-12;

/// Where and how ripple is measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RippleSpec {
    /// Sample period, s.
    pub dt_s: f64,
    /// High-pass cutoff, Hz.
    pub cutoff_hz: f64,
    /// Window of the peak-to-peak median and of the spectrum, s.
    pub window_s: f64,
    /// Samples before this time are filtered but not measured, s.
    pub start_s: f64,
    /// Time of the last sample the run feeds, s: the buffers are sized
    /// for it (later samples are still measured, at the cost of growing
    /// them).
    pub end_s: f64,
}

/// The cutoff when a scene gives none, Hz.
pub const DEFAULT_CUTOFF_HZ: f64 = 5.0;
/// The window when a scene gives none, s.
pub const DEFAULT_WINDOW_S: f64 = 1.0;

impl RippleSpec {
    /// Whether these settings can measure ripple; else the setting at
    /// fault (`"cutoff"` or `"window"`) and what it must be.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let nyquist = 0.5 / self.dt_s;
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err((
                "cutoff",
                format!("needs a sample period > 0 s, got {}", self.dt_s),
            ));
        }
        if !(self.cutoff_hz.is_finite() && self.cutoff_hz > 0.0 && self.cutoff_hz < nyquist) {
            return Err((
                "cutoff",
                format!(
                    "must be between 0 and the Nyquist frequency {nyquist} Hz (1 / (2 sim.dt_s)), got {}",
                    self.cutoff_hz
                ),
            ));
        }
        let shortest = (2.0 / self.cutoff_hz).max(8.0 * self.dt_s);
        if !(self.window_s.is_finite() && self.window_s >= shortest) {
            return Err((
                "window",
                format!(
                    "must hold two periods of the cutoff and 8 steps, >= {shortest} s, got {}",
                    self.window_s
                ),
            ));
        }
        Ok(())
    }
}

/// Ripple of one signal.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RippleStats {
    /// RMS of the signal after `start_s` (its unit).
    pub rms: f64,
    /// Median over windows of the peak-to-peak of the content above the
    /// cutoff (its unit).
    pub ripple_p2p: f64,
    /// Median over windows of the RMS of the content above the cutoff (its
    /// unit).
    pub ripple_rms: f64,
    /// `ripple_p2p / rms` (none for a signal that is zero, RMS below
    /// [`ZERO_RMS`]).
    pub ripple_ratio: Option<f64>,
    /// Frequency of the spectrum's peak above the cutoff, Hz (none for a
    /// zero signal or one without content there).
    pub dominant_hz: Option<f64>,
}

/// One biquad section, transposed direct form II, coefficients over a0.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    s: [f64; 2],
}

impl Biquad {
    /// High-pass at `cutoff_hz` with quality `q` for sample rate `fs_hz`.
    fn high_pass(cutoff_hz: f64, q: f64, fs_hz: f64) -> Self {
        let w0 = 2.0 * std::f64::consts::PI * cutoff_hz / fs_hz;
        let (sin, cos) = w0.sin_cos();
        let alpha = sin / (2.0 * q);
        let a0 = 1.0 + alpha;
        let b0 = (1.0 + cos) / 2.0 / a0;
        Self {
            b: [b0, -2.0 * b0, b0],
            a: [-2.0 * cos / a0, (1.0 - alpha) / a0],
            s: [0.0; 2],
        }
    }

    /// The state of a filter that has seen `x` forever.
    fn settle(&mut self, x: f64) {
        let y = (self.b[0] + self.b[1] + self.b[2]) * x / (1.0 + self.a[0] + self.a[1]);
        self.s[1] = self.b[2] * x - self.a[1] * y;
        self.s[0] = self.b[1] * x - self.a[0] * y + self.s[1];
        // y = b0 x + s0 then holds.
    }

    fn filter(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.s[0];
        self.s[0] = self.b[1] * x - self.a[0] * y + self.s[1];
        self.s[1] = self.b[2] * x - self.a[1] * y;
        y
    }
}

/// The FFT plan and the Hann window of one window length.
struct Spectrum {
    fft: Arc<dyn Fft<f64>>,
    hann: Vec<f64>,
}

/// What every meter of one spec shares: the spectrum's plan, made up front
/// when a window closes within the run (a window longer than the run costs
/// nothing), else the first time one closes.
#[derive(Clone)]
pub struct RippleMeters {
    spec: RippleSpec,
    window_len: usize,
    /// Samples measured (from `start_s` to `end_s`) and full windows among them.
    measured_in_run: usize,
    windows_in_run: usize,
    spectrum: Arc<OnceLock<Spectrum>>,
}

impl std::fmt::Debug for RippleMeters {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RippleMeters")
            .field("spec", &self.spec)
            .field("window_len", &self.window_len)
            .finish_non_exhaustive()
    }
}

impl RippleMeters {
    /// Meters for `spec`; refused as [`RippleSpec::check`] says.
    pub fn new(spec: RippleSpec) -> Result<Self, String> {
        spec.check().map_err(|(_, m)| m)?;
        let window_len = ((spec.window_s / spec.dt_s).round() as usize).max(4);
        // Samples at k dt for k = 0 ..= end/dt, measured from start - dt/2 on
        // (as `push` decides).
        let last = (spec.end_s / spec.dt_s).round().max(0.0);
        let first = ((spec.start_s - 0.5 * spec.dt_s) / spec.dt_s)
            .ceil()
            .max(0.0);
        let measured_in_run = if last >= first {
            (last - first + 1.0) as usize
        } else {
            0
        };
        let meters = Self {
            spec,
            window_len,
            measured_in_run,
            windows_in_run: measured_in_run / window_len,
            spectrum: Arc::new(OnceLock::new()),
        };
        if meters.windows_in_run > 0 {
            meters.spectrum();
        }
        Ok(meters)
    }

    fn spectrum(&self) -> &Spectrum {
        self.spectrum.get_or_init(|| {
            let n = self.window_len;
            Spectrum {
                fft: FftPlanner::new().plan_fft_forward(n),
                hann: (0..n)
                    .map(|i| (std::f64::consts::PI * i as f64 / n as f64).sin().powi(2))
                    .collect(),
            }
        })
    }

    /// A meter for one signal.
    pub fn meter(&self) -> RippleMeter {
        // Butterworth 4th order: two sections with Q = 1 / (2 cos(pi/8)),
        // 1 / (2 cos(3 pi/8)).
        let fs = 1.0 / self.spec.dt_s;
        let q = |k: f64| 1.0 / (2.0 * (k * std::f64::consts::PI / 8.0).cos());
        let windows = self.windows_in_run;
        let spectrum_len = |n: usize| if windows > 0 { n } else { 0 };
        let scratch_len = self
            .spectrum
            .get()
            .map_or(0, |s| s.fft.get_inplace_scratch_len());
        RippleMeter {
            shared: self.clone(),
            sections: [
                Biquad::high_pass(self.spec.cutoff_hz, q(1.0), fs),
                Biquad::high_pass(self.spec.cutoff_hz, q(3.0), fs),
            ],
            steps: 0,
            window: Vec::with_capacity(self.window_len.min(self.measured_in_run)),
            window_p2p: Vec::with_capacity(windows),
            window_rms: Vec::with_capacity(windows),
            sum_sq: 0.0,
            count: 0,
            power: vec![0.0; spectrum_len(self.window_len / 2 + 1)],
            buffer: vec![Complex::default(); spectrum_len(self.window_len)],
            scratch: vec![Complex::default(); scratch_len],
        }
    }
}

/// The ripple of one signal, fed a sample per step.
#[derive(Debug, Clone)]
pub struct RippleMeter {
    shared: RippleMeters,
    sections: [Biquad; 2],
    /// Samples fed so far.
    steps: u64,
    window: Vec<f64>,
    window_p2p: Vec<f64>,
    window_rms: Vec<f64>,
    sum_sq: f64,
    count: u64,
    /// Welch's accumulated power per bin, 0 ..= N/2 (empty while no window
    /// has closed in a run too short for one).
    power: Vec<f64>,
    buffer: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl RippleMeter {
    /// The sample at the next step (the first at t = 0).
    pub fn push(&mut self, x: f64) {
        let spec = self.shared.spec;
        if self.steps == 0 {
            // No start-up transient: as if the signal had always been x.
            self.sections[0].settle(x);
        }
        let first = self.sections[0].filter(x);
        let high = self.sections[1].filter(first);
        let time_s = self.steps as f64 * spec.dt_s;
        self.steps += 1;
        if time_s < spec.start_s - 0.5 * spec.dt_s {
            return;
        }
        self.sum_sq += x * x;
        self.count += 1;
        self.window.push(high);
        if self.window.len() == self.shared.window_len {
            self.close_window();
        }
    }

    fn close_window(&mut self) {
        let (lo, hi) = self
            .window
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        self.window_p2p.push(hi - lo);
        let sq = self.window.iter().map(|x| x * x).sum::<f64>();
        self.window_rms.push((sq / self.window.len() as f64).sqrt());
        let mean = self.window.iter().sum::<f64>() / self.window.len() as f64;
        let spectrum = self.shared.spectrum();
        let n = self.window.len();
        self.buffer.resize(n, Complex::default());
        self.scratch
            .resize(spectrum.fft.get_inplace_scratch_len(), Complex::default());
        self.power.resize(n / 2 + 1, 0.0);
        for ((c, &x), &w) in self.buffer.iter_mut().zip(&self.window).zip(&spectrum.hann) {
            *c = Complex::new((x - mean) * w, 0.0);
        }
        spectrum
            .fft
            .process_with_scratch(&mut self.buffer, &mut self.scratch);
        for (p, c) in self.power.iter_mut().zip(&self.buffer) {
            *p += c.norm_sqr();
        }
        self.window.clear();
    }

    /// The measures so far (none before one full window after `start_s`).
    pub fn stats(&self) -> Option<RippleStats> {
        if self.window_p2p.is_empty() {
            return None;
        }
        let p2p = median(&self.window_p2p);
        let n = self.count as f64;
        let rms = (self.sum_sq / n).sqrt();
        Some(RippleStats {
            rms,
            ripple_p2p: p2p,
            ripple_rms: median(&self.window_rms),
            ripple_ratio: (rms > ZERO_RMS).then(|| p2p / rms),
            dominant_hz: if rms > ZERO_RMS {
                self.dominant_hz()
            } else {
                None
            },
        })
    }

    fn dominant_hz(&self) -> Option<f64> {
        let spec = self.shared.spec;
        let bin_hz = 1.0 / (self.shared.window_len as f64 * spec.dt_s);
        let first = (spec.cutoff_hz / bin_hz).ceil().max(1.0) as usize;
        let last = self.power.len() - 1;
        let (k, &peak) = self
            .power
            .iter()
            .enumerate()
            .skip(first)
            .max_by(|a, b| a.1.total_cmp(b.1))?;
        // A peak in the first bin above the cutoff is the slow content's
        // leakage, not a tone.
        if peak <= 0.0 || k == first {
            return None;
        }
        // Parabola through the peak and its neighbours, where the peak is a
        // local maximum (at the cutoff the bin below may be higher).
        let offset = if k < last {
            let (a, b, c) = (self.power[k - 1], peak, self.power[k + 1]);
            let d = a - 2.0 * b + c;
            if a <= b && c <= b && d < 0.0 {
                (0.5 * (a - c) / d).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        } else {
            0.0
        };
        Some((k as f64 + offset) * bin_hz)
    }
}

/// Median of a non-empty slice.
fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let mid = v.len() / 2;
    if v.len() % 2 == 1 {
        v[mid]
    } else {
        0.5 * (v[mid - 1] + v[mid])
    }
}
