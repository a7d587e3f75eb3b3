//! Defuzzification of a sampled Mamdani aggregate: centroid, bisector, mean/smallest/largest of
//! maximum, over the fixed grid of the output (models.md §4).
//!
//! Owns: the discrete formulas. Must not allocate (runs every tick). `xs` are the grid samples
//! in ascending order, `mu` the aggregated degrees at those samples, of equal length.
//!
//! The formulas are MATLAB's `defuzz` on a sampled universe, except `som`/`lom`: here they are the
//! smallest/largest *x* of the maximum (as in fuzzylite and scikit-fuzzy), whereas MATLAB picks
//! the one of smallest/largest magnitude; the two differ only when the plateau spans 0.

use super::ops::IntegralDefuzz;

/// Sum of the degrees; the caller treats 0 as "nothing fired".
#[inline]
#[must_use]
pub fn area(mu: &[f64]) -> f64 {
    mu.iter().sum()
}

/// Defuzzify `mu` sampled at `xs` with total `total = area(mu) > 0`.
#[inline]
#[must_use]
pub fn defuzzify(method: IntegralDefuzz, xs: &[f64], mu: &[f64], total: f64) -> f64 {
    match method {
        IntegralDefuzz::Centroid => {
            let moment: f64 = xs.iter().zip(mu).map(|(x, m)| x * m).sum();
            // A weighted mean of the samples lies within them; rounding of the two sums can
            // put it an ulp outside, which an output range check must never see.
            let (lo, hi) = (
                xs.first().copied().unwrap_or(f64::NAN),
                xs.last().copied().unwrap_or(f64::NAN),
            );
            (moment / total).clamp(lo.min(hi), hi.max(lo))
        }

        IntegralDefuzz::Bisector => {
            let half = 0.5 * total;
            let mut acc = 0.0;
            for (x, m) in xs.iter().zip(mu) {
                acc += m;
                if acc >= half {
                    return *x;
                }
            }
            // Unreachable with total = sum(mu) > 0; rounding could only leave the last sample.
            xs.last().copied().unwrap_or(f64::NAN)
        }
        IntegralDefuzz::Mom | IntegralDefuzz::Som | IntegralDefuzz::Lom => {
            let peak = mu.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let mut first = f64::NAN;
            let mut last = f64::NAN;
            let mut sum = 0.0;
            let mut count = 0usize;
            for (x, m) in xs.iter().zip(mu) {
                if *m == peak {
                    if count == 0 {
                        first = *x;
                    }
                    last = *x;
                    sum += x;
                    count += 1;
                }
            }
            match method {
                IntegralDefuzz::Som => first,
                IntegralDefuzz::Lom => last,
                // The mean of maximum samples, kept within them against rounding.
                _ => (sum / count as f64).clamp(first.min(last), last.max(first)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XS: [f64; 5] = [0.0, 1.0, 2.0, 3.0, 4.0];

    fn run(m: IntegralDefuzz, mu: &[f64]) -> f64 {
        defuzzify(m, &XS, mu, area(mu))
    }

    #[test]
    fn centroid_never_leaves_the_sampled_range_by_rounding() {
        // The case proptest found: a weighted mean one ulp above the last sample.
        let xs = [-3.3471499981357566, 0.2, 3.7413445512600796];
        let mu = [1e-300, 1e-300, 0.7];
        let c = defuzzify(IntegralDefuzz::Centroid, &xs, &mu, area(&mu));
        assert!(c <= xs[2] && c >= xs[0], "{c}");
    }

    #[test]
    fn centroid_is_the_discrete_centre_of_gravity() {
        assert_eq!(
            run(IntegralDefuzz::Centroid, &[0.0, 1.0, 1.0, 0.0, 0.0]),
            1.5
        );
        assert_eq!(
            run(IntegralDefuzz::Centroid, &[1.0, 0.0, 0.0, 0.0, 1.0]),
            2.0
        );
    }

    #[test]
    fn bisector_is_the_first_sample_reaching_half_the_area() {
        assert_eq!(
            run(IntegralDefuzz::Bisector, &[1.0, 1.0, 1.0, 1.0, 0.0]),
            1.0
        );
        assert_eq!(
            run(IntegralDefuzz::Bisector, &[0.0, 0.0, 0.0, 0.0, 0.5]),
            4.0
        );
    }

    #[test]
    fn maxima_methods_pick_mean_first_and_last_of_the_peak() {
        let mu = [0.2, 0.7, 0.7, 0.1, 0.7];
        assert!((run(IntegralDefuzz::Mom, &mu) - 7.0 / 3.0).abs() < 1e-15);
        assert_eq!(run(IntegralDefuzz::Som, &mu), 1.0);
        assert_eq!(run(IntegralDefuzz::Lom, &mu), 4.0);
    }
}
