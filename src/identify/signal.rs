//! Offline signal conditioning for identification (models.md §5): a zero-phase
//! (forward–backward) 2nd-order Butterworth low-pass on the calibrated raw angle, and central
//! differences for velocity.

/// Cut-off of the offline low-pass [Hz] (models.md §5).
pub const OFFLINE_FILTER_HZ: f64 = 10.0;

/// Coefficients (b0, b1, b2, a1, a2) of a 2nd-order Butterworth low-pass by the bilinear
/// transform (prewarped), `cutoff_hz` below Nyquist.
fn butterworth2(cutoff_hz: f64, rate_hz: f64) -> [f64; 5] {
    let k = (std::f64::consts::PI * cutoff_hz.min(0.45 * rate_hz) / rate_hz).tan();
    let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k * k);
    let b0 = k * k * norm;
    [
        b0,
        2.0 * b0,
        b0,
        2.0 * (k * k - 1.0) * norm,
        (1.0 - std::f64::consts::SQRT_2 * k + k * k) * norm,
    ]
}

/// One causal pass, started in the steady state of the first sample (no start-up step).
fn pass(c: &[f64; 5], x: &mut [f64]) {
    let Some(&x0) = x.first() else { return };
    let (mut x1, mut x2, mut y1, mut y2) = (x0, x0, x0, x0);
    for v in x.iter_mut() {
        let y = c[0] * *v + c[1] * x1 + c[2] * x2 - c[3] * y1 - c[4] * y2;
        (x2, x1) = (x1, *v);
        (y2, y1) = (y1, y);
        *v = y;
    }
}

/// Zero-phase low-pass of `x` sampled at `rate_hz`.
#[must_use]
pub fn zero_phase_lowpass(x: &[f64], cutoff_hz: f64, rate_hz: f64) -> Vec<f64> {
    let c = butterworth2(cutoff_hz, rate_hz);
    let mut y = x.to_vec();
    pass(&c, &mut y);
    y.reverse();
    pass(&c, &mut y);
    y.reverse();
    y
}

/// Central-difference derivative of `x` at spacing `dt_s` (one-sided at the ends).
#[must_use]
pub fn derivative(x: &[f64], dt_s: f64) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| match (i.checked_sub(1), (i + 1 < n).then_some(i + 1)) {
            (Some(a), Some(b)) => (x[b] - x[a]) / (2.0 * dt_s),
            (None, Some(b)) => (x[b] - x[i]) / dt_s,
            (Some(a), None) => (x[i] - x[a]) / dt_s,
            (None, None) => 0.0,
        })
        .collect()
}
