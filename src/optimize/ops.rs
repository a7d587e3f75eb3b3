//! Variation operators on real-coded chromosomes (Deb & Agrawal 1995; Deb & Goyal 1996;
//! Eshelman & Schaffer 1993). Each takes its random numbers from the caller's stream and
//! keeps every gene inside its bounds; rounding and repair are the caller's.

use super::Gene;
use super::rng::Stream;

/// Genes closer than this are treated as equal by SBX (no spread to create).
const SBX_MIN_GAP: f64 = 1e-14;
/// Probability that SBX touches each variable of a crossing pair (Deb's NSGA-II code, pymoo).
const SBX_PER_VARIABLE: f64 = 0.5;

/// Simulated binary crossover with distribution index `eta`, in place on two parents.
pub fn sbx(a: &mut [f64], b: &mut [f64], genes: &[Gene], eta: f64, rng: &mut Stream) {
    for ((x1, x2), g) in a.iter_mut().zip(b.iter_mut()).zip(genes) {
        if rng.uniform() > SBX_PER_VARIABLE || (*x1 - *x2).abs() <= SBX_MIN_GAP || g.hi <= g.lo {
            continue;
        }
        let (y1, y2) = if *x1 < *x2 { (*x1, *x2) } else { (*x2, *x1) };
        let r = rng.uniform();
        let spread = |beta: f64| {
            let alpha = 2.0 - beta.powf(-(eta + 1.0));
            if r <= 1.0 / alpha {
                (r * alpha).powf(1.0 / (eta + 1.0))
            } else {
                (1.0 / (2.0 - r * alpha)).powf(1.0 / (eta + 1.0))
            }
        };
        let bq1 = spread(1.0 + 2.0 * (y1 - g.lo) / (y2 - y1));
        let bq2 = spread(1.0 + 2.0 * (g.hi - y2) / (y2 - y1));
        let c1 = (0.5 * ((y1 + y2) - bq1 * (y2 - y1))).clamp(g.lo, g.hi);
        let c2 = (0.5 * ((y1 + y2) + bq2 * (y2 - y1))).clamp(g.lo, g.hi);
        if rng.uniform() <= 0.5 {
            (*x1, *x2) = (c2, c1);
        } else {
            (*x1, *x2) = (c1, c2);
        }
    }
}

/// Polynomial mutation with distribution index `eta`, each gene with probability `p`.
pub fn polynomial_mutation(x: &mut [f64], genes: &[Gene], eta: f64, p: f64, rng: &mut Stream) {
    for (v, g) in x.iter_mut().zip(genes) {
        if rng.uniform() >= p || g.hi <= g.lo {
            continue;
        }
        let range = g.hi - g.lo;
        let d1 = (*v - g.lo) / range;
        let d2 = (g.hi - *v) / range;
        let r = rng.uniform();
        let pow = 1.0 / (eta + 1.0);
        let dq = if r < 0.5 {
            let val = 2.0 * r + (1.0 - 2.0 * r) * (1.0 - d1).powf(eta + 1.0);
            val.powf(pow) - 1.0
        } else {
            let val = 2.0 * (1.0 - r) + 2.0 * (r - 0.5) * (1.0 - d2).powf(eta + 1.0);
            1.0 - val.powf(pow)
        };
        *v = (*v + dq * range).clamp(g.lo, g.hi);
    }
}

/// BLX-α crossover: each child gene uniform on the parents' interval widened by α each side.
pub fn blx(a: &mut [f64], b: &mut [f64], genes: &[Gene], alpha: f64, rng: &mut Stream) {
    for ((x1, x2), g) in a.iter_mut().zip(b.iter_mut()).zip(genes) {
        let (lo, hi) = if *x1 < *x2 { (*x1, *x2) } else { (*x2, *x1) };
        let w = hi - lo;
        let (l, h) = ((lo - alpha * w).max(g.lo), (hi + alpha * w).min(g.hi));
        *x1 = l + rng.uniform() * (h - l);
        *x2 = l + rng.uniform() * (h - l);
    }
}

/// Gaussian mutation: each gene with probability `p` moves by N(0, (σ_frac·range)²).
pub fn gaussian_mutation(x: &mut [f64], genes: &[Gene], sigma_frac: f64, p: f64, rng: &mut Stream) {
    for (v, g) in x.iter_mut().zip(genes) {
        if rng.uniform() < p {
            *v = (*v + rng.normal() * sigma_frac * (g.hi - g.lo)).clamp(g.lo, g.hi);
        }
    }
}
