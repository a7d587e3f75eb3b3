//! The fixed-step integrator of both plants (models.md §1): classical 4th-order Runge–Kutta on
//! a fixed-size state array, and the rule that splits a loop tick into equal substeps.
//!
//! Owns only arithmetic: no state, no allocation (the state is a `[f64; N]` on the stack), no
//! knowledge of what the state means. Time is in seconds.

/// Relative slack when dividing a tick into substeps: `tick / h_max` computed in floating point
/// can land a hair above an integer (10 ms / 1 ms = 10.000000000000002), which must not add a
/// whole extra substep.
const SUBSTEP_SLACK: f64 = 1e-9;

/// Number of equal substeps for a tick of `dt_s` with steps no longer than `h_max_s`:
/// n = ceil(dt / h_max), at least 1 (models.md §1).
#[must_use]
pub fn substeps(dt_s: f64, h_max_s: f64) -> u64 {
    let ratio = dt_s / h_max_s;
    if !ratio.is_finite() || ratio <= 1.0 {
        return 1;
    }
    (ratio * (1.0 - SUBSTEP_SLACK)).ceil().max(1.0) as u64
}

/// One classical RK4 step of `x' = f(t, x)` from `t_s` over `h_s`, in place.
///
/// `f` must be a pure function of its arguments for the step to be reproducible.
#[inline]
pub fn rk4_step<const N: usize>(
    x: &mut [f64; N],
    t_s: f64,
    h_s: f64,
    mut f: impl FnMut(f64, &[f64; N]) -> [f64; N],
) {
    let half = 0.5 * h_s;
    let k1 = f(t_s, x);
    let k2 = f(t_s + half, &axpy(x, half, &k1));
    let k3 = f(t_s + half, &axpy(x, half, &k2));
    let k4 = f(t_s + h_s, &axpy(x, h_s, &k3));
    let sixth = h_s / 6.0;
    for i in 0..N {
        x[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// `x + s·k`.
#[inline]
fn axpy<const N: usize>(x: &[f64; N], s: f64, k: &[f64; N]) -> [f64; N] {
    let mut o = *x;
    for i in 0..N {
        o[i] += s * k[i];
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_divide_a_tick_into_steps_no_longer_than_the_limit() {
        assert_eq!(substeps(0.010, 0.001), 10);
        assert_eq!(substeps(0.001, 0.001), 1);
        assert_eq!(substeps(0.0005, 0.001), 1);
        assert_eq!(substeps(0.0011, 0.001), 2);
        assert_eq!(substeps(1.0 / 3.0, 0.001), 334);
        assert_eq!(substeps(0.0, 0.001), 1);
    }

    #[test]
    fn rk4_integrates_a_cubic_exactly_and_an_exponential_to_fourth_order() {
        // x' = 3 t^2 is integrated exactly by RK4 (Simpson's rule).
        let mut x = [0.0];
        let h = 0.1;
        for i in 0..10 {
            rk4_step(&mut x, f64::from(i) * h, h, |t, _| [3.0 * t * t]);
        }
        assert!((x[0] - 1.0).abs() < 1e-14, "{}", x[0]);

        // x' = -x: the global error shrinks 16-fold when h halves.
        let err = |h: f64| {
            let mut x = [1.0];
            let n = (1.0 / h).round() as i32;
            for i in 0..n {
                rk4_step(&mut x, f64::from(i) * h, h, |_, x| [-x[0]]);
            }
            (x[0] - (-1.0f64).exp()).abs()
        };
        let ratio = err(0.1) / err(0.05);
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
    }
}
