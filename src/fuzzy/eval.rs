//! Evaluation of a built [`Fis`]: clamp, fuzzify, fire the active rules, then per output either
//! implicate/aggregate/defuzzify on the fixed grid (Mamdani) or take the weighted
//! average/sum of the consequents (Sugeno).
//!
//! Owns: [`Fis::eval`], its caller-owned [`FisScratch`] and the [`EvalStatus`] it returns.
//! Must not allocate, lock, log or panic: it runs every tick at up to 2 kHz. All buffers are
//! sized by `FisScratch::new`; `eval` only checks that they fit.
//!
//! Where this differs from the reference tools (all documented conventions of models.md §4):
//! * inputs are clamped to their universe (MATLAB evaluates outside it; fuzzylite only with
//!   `lock-range: true`); linear Sugeno terms see the clamped value;
//! * a NaN input makes every output its fallback (flagged), instead of NaN propagating;
//! * when no rule fires, or a Mamdani aggregate has zero area, the output is its configured
//!   fallback and the flag is raised (MATLAB: the middle of the range with a warning;
//!   fuzzylite: the `default:` value);
//! * rules with weight < 0.05 are pruned (MATLAB and fuzzylite would still fire them).

use super::defuzz;
use super::error::FisEvalError;
use super::ops::{Aggregation, AndMethod, Implication, OrMethod, WeightedDefuzz};
use super::system::{Connective, Fis, OutputMethod, OutputShape};

/// Working memory of one evaluation, owned by the caller and reused every tick.
#[derive(Debug, Clone)]
pub struct FisScratch {
    x: Vec<f64>,
    mu_in: Vec<f64>,
    firing: Vec<f64>,
    z: Vec<f64>,
    agg: Vec<f64>,
}

impl FisScratch {
    /// Scratch sized for `fis` (allocates; call at start-up).
    #[must_use]
    pub fn new(fis: &Fis) -> Self {
        let t = &fis.tables;
        Self {
            x: vec![0.0; fis.inputs.len()],
            mu_in: vec![0.0; t.in_mfs.len()],
            firing: vec![0.0; fis.rules.len()],
            z: vec![0.0; t.out_off.last().copied().unwrap_or(0)],
            agg: vec![0.0; t.max_grid],
        }
    }

    /// Firing strength `w_r * T(...)` of every rule in the last evaluation (0 for pruned
    /// rules).
    #[must_use]
    pub fn firing(&self) -> &[f64] {
        &self.firing
    }

    /// The inputs of the last evaluation after clamping.
    #[must_use]
    pub fn clamped_inputs(&self) -> &[f64] {
        &self.x
    }

    fn fits(&self, fis: &Fis) -> bool {
        let t = &fis.tables;
        self.x.len() == fis.inputs.len()
            && self.mu_in.len() == t.in_mfs.len()
            && self.firing.len() == fis.rules.len()
            && self.z.len() == t.out_off.last().copied().unwrap_or(0)
            && self.agg.len() >= t.max_grid
    }
}

/// What happened in one evaluation: per-output fallback flags and per-input clamp/NaN flags
/// (bit `i` = input or output `i`).
#[must_use]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EvalStatus {
    fallback: u64,
    clamped: u64,
    nan: u64,
}

impl EvalStatus {
    /// True when output `o` took its fallback (no rule fired, or a NaN input).
    #[must_use]
    pub fn fallback_used(&self, o: usize) -> bool {
        o < 64 && self.fallback & (1 << o) != 0
    }

    /// True when any output took its fallback.
    #[must_use]
    pub fn any_fallback(&self) -> bool {
        self.fallback != 0
    }

    /// Bit mask of the outputs that took their fallback.
    #[must_use]
    pub fn fallback_mask(&self) -> u64 {
        self.fallback
    }

    /// True when input `i` was outside its universe and clamped.
    #[must_use]
    pub fn input_clamped(&self, i: usize) -> bool {
        i < 64 && self.clamped & (1 << i) != 0
    }

    /// Bit mask of the clamped inputs.
    #[must_use]
    pub fn clamped_mask(&self) -> u64 {
        self.clamped
    }

    /// Bit mask of the inputs that were NaN.
    #[must_use]
    pub fn nan_mask(&self) -> u64 {
        self.nan
    }
}

#[inline(always)]
fn accumulate(
    agg: &mut [f64],
    tm: &[f64],
    f: f64,
    negated: bool,
    imp: impl Fn(f64, f64) -> f64,
    ag: impl Fn(f64, f64) -> f64,
) {
    if negated {
        for (a, &m) in agg.iter_mut().zip(tm) {
            *a = ag(*a, imp(f, 1.0 - m));
        }
    } else {
        for (a, &m) in agg.iter_mut().zip(tm) {
            *a = ag(*a, imp(f, m));
        }
    }
}

fn accumulate_rule(
    agg: &mut [f64],
    tm: &[f64],
    f: f64,
    negated: bool,
    imp: Implication,
    ag: Aggregation,
) {
    // One monomorphised loop per operator pair keeps the per-sample work branch-free.
    match (imp, ag) {
        (Implication::Min, Aggregation::Max) => {
            accumulate(agg, tm, f, negated, f64::min, f64::max);
        }
        (Implication::Min, Aggregation::Sum) => {
            accumulate(agg, tm, f, negated, f64::min, |a, v| a + v);
        }
        (Implication::Min, Aggregation::ProbOr) => {
            accumulate(agg, tm, f, negated, f64::min, |a, v| a + v - a * v);
        }
        (Implication::Prod, Aggregation::Max) => {
            accumulate(agg, tm, f, negated, |w, m| w * m, f64::max);
        }
        (Implication::Prod, Aggregation::Sum) => {
            accumulate(agg, tm, f, negated, |w, m| w * m, |a, v| a + v);
        }
        (Implication::Prod, Aggregation::ProbOr) => {
            accumulate(agg, tm, f, negated, |w, m| w * m, |a, v| a + v - a * v);
        }
    }
}

impl Fis {
    /// Evaluate the system: `inputs` in input order, results written to `outputs` in output
    /// order. Allocates nothing.
    ///
    /// ```
    /// use fesd::fuzzy::{FisScratch, parse_fis};
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let fis = parse_fis(
    ///     "[System]\nName='dimmer'\nType='sugeno'\nNumInputs=1\nNumOutputs=1\nNumRules=2\n\
    ///      AndMethod='min'\nOrMethod='max'\nImpMethod='prod'\nAggMethod='sum'\n\
    ///      DefuzzMethod='wtaver'\n\
    ///      [Input1]\nName='ambient'\nRange=[0 1]\nNumMFs=2\n\
    ///      MF1='dark':'trimf',[0 0 1]\nMF2='bright':'trimf',[0 1 1]\n\
    ///      [Output1]\nName='power'\nRange=[0 1]\nNumMFs=2\n\
    ///      MF1='low':'constant',[0.2]\nMF2='high':'constant',[1]\n\
    ///      [Rules]\n1, 2 (1) : 1\n2, 1 (1) : 1\n",
    ///     "dimmer.fis",
    /// )?;
    /// let mut scratch = FisScratch::new(&fis);
    /// let mut power = [0.0];
    /// let status = fis.eval(&[0.25], &mut power, &mut scratch)?;
    /// assert!((power[0] - 0.8).abs() < 1e-12); // 0.75 * 1 + 0.25 * 0.2
    /// assert!(!status.any_fallback());
    /// // Outside the universe the input is clamped, and the status says so.
    /// let status = fis.eval(&[7.0], &mut power, &mut scratch)?;
    /// assert_eq!(power[0], 0.2);
    /// assert!(status.input_clamped(0));
    /// # Ok(()) }
    /// ```
    ///
    /// # Errors
    /// The slices or the scratch do not fit this system (a caller bug; nothing is written).
    pub fn eval(
        &self,
        inputs: &[f64],
        outputs: &mut [f64],
        scratch: &mut FisScratch,
    ) -> Result<EvalStatus, FisEvalError> {
        let n_in = self.inputs.len();
        let n_out = self.outputs.len();
        if inputs.len() != n_in {
            return Err(FisEvalError::InputCount {
                expected: n_in,
                found: inputs.len(),
            });
        }
        if outputs.len() != n_out {
            return Err(FisEvalError::OutputCount {
                expected: n_out,
                found: outputs.len(),
            });
        }
        if !scratch.fits(self) {
            return Err(FisEvalError::Scratch);
        }
        let mut status = EvalStatus::default();
        let t = &self.tables;

        // Clamp and fuzzify.
        for (i, (v, &x)) in self.inputs.iter().zip(inputs).enumerate() {
            let xc = if x.is_nan() {
                status.nan |= 1 << i;
                v.lo
            } else if x < v.lo {
                status.clamped |= 1 << i;
                v.lo
            } else if x > v.hi {
                status.clamped |= 1 << i;
                v.hi
            } else {
                x
            };
            scratch.x[i] = xc;
            let (a, b) = (t.in_off[i], t.in_off[i + 1]);
            for (mu, mf) in scratch.mu_in[a..b].iter_mut().zip(&t.in_mfs[a..b]) {
                *mu = mf.eval(xc);
            }
        }
        if status.nan != 0 {
            for (out, v) in outputs.iter_mut().zip(&self.outputs) {
                *out = v.fallback;
            }
            scratch.firing.fill(0.0);
            status.fallback = mask(n_out);
            return Ok(status);
        }

        // Fire the active rules (pruned ones stay at 0).
        scratch.firing.fill(0.0);
        for &r in &t.active {
            let ante = &t.ante[r * n_in..(r + 1) * n_in];
            let mut acc: f64 = match t.conn[r] {
                Connective::And => 1.0,
                Connective::Or => 0.0,
            };
            for (i, &code) in ante.iter().enumerate() {
                if code == 0 {
                    continue;
                }
                let k = usize::from(code.unsigned_abs()) - 1;
                let mut mu = scratch.mu_in[t.in_off[i] + k];
                if code < 0 {
                    mu = 1.0 - mu;
                }
                acc = match t.conn[r] {
                    Connective::And => match self.and {
                        AndMethod::Min => acc.min(mu),
                        AndMethod::Prod => acc * mu,
                    },
                    Connective::Or => match self.or {
                        OrMethod::Max => acc.max(mu),
                        OrMethod::ProbOr => acc + mu - acc * mu,
                    },
                };
            }
            scratch.firing[r] = t.weights[r] * acc;
        }

        for (o, v) in self.outputs.iter().enumerate() {
            let value = match v.method {
                OutputMethod::Sugeno { defuzz } => self.sugeno(o, defuzz, scratch),
                OutputMethod::Mamdani {
                    aggregation,
                    defuzz: method,
                    grid,
                } => {
                    let agg = &mut scratch.agg[..grid.points];
                    agg.fill(0.0);
                    let (t0, n_terms) = (t.out_off[o], t.out_off[o + 1] - t.out_off[o]);
                    let mut fired = false;
                    for &r in &t.active {
                        let f = scratch.firing[r];
                        let code = t.cons[r * n_out + o];
                        // A rule that does not fire adds nothing: imp(0, m) = 0 is the
                        // identity of every aggregation.
                        if f <= 0.0 || code == 0 {
                            continue;
                        }
                        let k = usize::from(code.unsigned_abs()) - 1;
                        if k >= n_terms {
                            continue;
                        }
                        let off = t.term_mu_off[t0 + k];
                        let tm = &t.term_mu[off..off + grid.points];
                        accumulate_rule(agg, tm, f, code < 0, self.imp, aggregation);
                        fired = true;
                    }
                    let total = defuzz::area(agg);
                    if fired && total > 0.0 {
                        let xs = &t.grid_x[t.grid_off[o]..t.grid_off[o + 1]];
                        Some(defuzz::defuzzify(method, xs, agg, total))
                    } else {
                        None
                    }
                }
            };
            outputs[o] = match value {
                Some(y) if v.clamp => y.clamp(v.lo, v.hi),
                Some(y) => y,
                None => {
                    status.fallback |= 1 << o;
                    v.fallback
                }
            };
        }
        Ok(status)
    }

    fn sugeno(&self, o: usize, defuzz: WeightedDefuzz, scratch: &mut FisScratch) -> Option<f64> {
        let t = &self.tables;
        let n_out = self.outputs.len();
        let t0 = t.out_off[o];
        for (k, term) in self.outputs[o].terms.iter().enumerate() {
            scratch.z[t0 + k] = match &term.shape {
                OutputShape::Constant(c) => *c,
                OutputShape::Linear(coef) => {
                    let (c, a) = coef.split_last().unwrap_or((&0.0, &[]));
                    a.iter().zip(&scratch.x).map(|(a, x)| a * x).sum::<f64>() + c
                }
                // Rejected by the builder for Sugeno outputs.
                OutputShape::Mf(_) => f64::NAN,
            };
        }
        let mut num = 0.0;
        let mut den = 0.0;
        for &r in &t.active {
            let f = scratch.firing[r];
            let code = t.cons[r * n_out + o];
            if f <= 0.0 || code <= 0 {
                continue;
            }
            let z = scratch.z[t0 + usize::from(code.unsigned_abs()) - 1];
            num += f * z;
            den += f;
        }
        if den > 0.0 {
            Some(match defuzz {
                WeightedDefuzz::WtAver => num / den,
                WeightedDefuzz::WtSum => num,
            })
        } else {
            None
        }
    }
}

fn mask(n: usize) -> u64 {
    if n >= 64 { u64::MAX } else { (1u64 << n) - 1 }
}

#[cfg(test)]
mod tests {
    use super::super::builder::FisBuilder;
    use super::super::mf::Mf;
    use super::super::ops::{Grid, IntegralDefuzz};
    use super::super::system::{Clause, Rule, Term};
    use super::*;

    fn rule(when: Vec<Clause>, then: Vec<Clause>, weight: f64, connective: Connective) -> Rule {
        Rule {
            when,
            then,
            weight,
            connective,
        }
    }

    fn two_input_sugeno() -> Fis {
        let mut b = FisBuilder::new("s");
        let x = b.input_partition("x", (0.0, 1.0), &["lo", "hi"], &[0.0, 1.0]);
        let y = b.input_partition("y", (0.0, 1.0), &["lo", "hi"], &[0.0, 1.0]);
        let z = b.sugeno_output(
            "z",
            (0.0, 10.0),
            vec![
                Term::new("c", OutputShape::Constant(2.0)),
                Term::new("l", OutputShape::Linear(vec![1.0, 2.0, 3.0])),
            ],
            WeightedDefuzz::WtAver,
        );
        b.fallback(z, -1.0);
        b.grid_rules(x, y, z, &[0, 0, 0, 1], Some(&[1.0, 0.5, 0.5, 1.0]));
        b.build().expect("valid")
    }

    #[test]
    fn sugeno_weighted_average_matches_hand_computation() {
        let fis = two_input_sugeno();
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        let st = fis.eval(&[0.25, 0.5], &mut out, &mut s).expect("fits");
        // min AND: w = [min(.75,.5), .5*min(.75,.5), .5*min(.25,.5), min(.25,.5)]
        let w = [0.5, 0.25, 0.125, 0.25];
        let z_lin = 0.25 + 2.0 * 0.5 + 3.0;
        let expect = (2.0 * (w[0] + w[1] + w[2]) + z_lin * w[3]) / w.iter().sum::<f64>();
        assert!((out[0] - expect).abs() < 1e-14);
        assert_eq!(st, EvalStatus::default());
        assert_eq!(s.firing(), &w);
    }

    #[test]
    fn nan_input_gives_fallback_and_flags_it() {
        let fis = two_input_sugeno();
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        let st = fis.eval(&[f64::NAN, 0.5], &mut out, &mut s).expect("fits");
        assert_eq!(out[0], -1.0);
        assert!(st.fallback_used(0));
        assert_eq!(st.nan_mask(), 1);
    }

    #[test]
    fn out_of_universe_inputs_are_clamped_and_flagged() {
        let fis = two_input_sugeno();
        let mut s = FisScratch::new(&fis);
        let (mut a, mut b) = ([0.0], [0.0]);
        let st = fis
            .eval(&[-3.0, f64::INFINITY], &mut a, &mut s)
            .expect("fits");
        let _ = fis.eval(&[0.0, 1.0], &mut b, &mut s).expect("fits");
        assert_eq!(a, b);
        assert_eq!(st.clamped_mask(), 0b11);
        assert_eq!(s.clamped_inputs(), &[0.0, 1.0]);
    }

    #[test]
    fn wrong_buffers_are_reported_not_panicked() {
        let fis = two_input_sugeno();
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        assert_eq!(
            fis.eval(&[0.0], &mut out, &mut s),
            Err(FisEvalError::InputCount {
                expected: 2,
                found: 1
            })
        );
        assert!(fis.eval(&[0.0, 0.0], &mut [], &mut s).is_err());
        let other = mamdani(IntegralDefuzz::Centroid);
        let mut wrong = FisScratch::new(&other);
        assert_eq!(
            fis.eval(&[0.0, 0.0], &mut out, &mut wrong),
            Err(FisEvalError::Scratch)
        );
    }

    fn mamdani(defuzz: IntegralDefuzz) -> Fis {
        let mut b = FisBuilder::new("m");
        b.input_partition("x", (0.0, 1.0), &["lo", "hi"], &[0.0, 1.0]);
        let y = b.mamdani_output(
            "y",
            (0.0, 1.0),
            vec![
                Term::new(
                    "s",
                    Mf::Tri {
                        a: 0.0,
                        b: 0.0,
                        c: 0.5,
                    },
                ),
                Term::new(
                    "l",
                    Mf::Tri {
                        a: 0.5,
                        b: 1.0,
                        c: 1.0,
                    },
                ),
            ],
            Aggregation::Max,
            defuzz,
            Grid::default(),
        );
        b.fallback(y, 0.25);
        b.rule(rule(
            vec![Clause::Is(0)],
            vec![Clause::Is(0)],
            1.0,
            Connective::And,
        ));
        b.rule(rule(
            vec![Clause::Is(1)],
            vec![Clause::Is(1)],
            1.0,
            Connective::And,
        ));
        b.build().expect("valid")
    }

    #[test]
    fn mamdani_centroid_is_symmetric_and_mom_finds_the_plateau() {
        let fis = mamdani(IntegralDefuzz::Centroid);
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        let _ = fis.eval(&[0.5], &mut out, &mut s).expect("fits");
        assert!((out[0] - 0.5).abs() < 1e-12, "{}", out[0]);
        let fis = mamdani(IntegralDefuzz::Lom);
        let mut s = FisScratch::new(&fis);
        let _ = fis.eval(&[1.0], &mut out, &mut s).expect("fits");
        assert_eq!(out[0], 1.0);
        let fis = mamdani(IntegralDefuzz::Som);
        let _ = fis.eval(&[0.0], &mut out, &mut s).expect("fits");
        assert_eq!(out[0], 0.0);
    }

    #[test]
    fn negated_consequent_uses_the_complement() {
        let mut b = FisBuilder::new("n");
        b.input_partition("x", (0.0, 1.0), &["lo", "hi"], &[0.0, 1.0]);
        b.mamdani_output(
            "y",
            (0.0, 1.0),
            vec![Term::new(
                "s",
                Mf::Tri {
                    a: 0.0,
                    b: 0.0,
                    c: 1.0,
                },
            )],
            Aggregation::Max,
            IntegralDefuzz::Centroid,
            Grid::default(),
        );
        b.rule(rule(
            vec![Clause::Any],
            vec![Clause::IsNot(0)],
            1.0,
            Connective::And,
        ));
        let fis = b.build().expect("valid");
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        let _ = fis.eval(&[0.3], &mut out, &mut s).expect("fits");
        // 1 - trimf[0 0 1] = x on [0, 1]: centroid of x over the grid = sum x^2 / sum x.
        let xs: Vec<f64> = (0..201).map(|i| f64::from(i) / 200.0).collect();
        let expect = xs.iter().map(|x| x * x).sum::<f64>() / xs.iter().sum::<f64>();
        assert!((out[0] - expect).abs() < 1e-12);
    }

    #[test]
    fn or_rule_with_only_dont_care_never_fires_and_and_rule_always_does() {
        let mut b = FisBuilder::new("d");
        b.input_partition("x", (0.0, 1.0), &["lo", "hi"], &[0.0, 1.0]);
        let y = b.singleton_output(
            "y",
            (0.0, 1.0),
            &["a", "b"],
            &[0.2, 0.9],
            WeightedDefuzz::WtSum,
        );
        b.fallback(y, 0.0);
        b.rule(rule(
            vec![Clause::Any],
            vec![Clause::Is(0)],
            1.0,
            Connective::Or,
        ));
        let fis = b.clone().build().expect("valid");
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        assert!(
            fis.eval(&[0.3], &mut out, &mut s)
                .expect("fits")
                .fallback_used(0)
        );
        b.rule(rule(
            vec![Clause::Any],
            vec![Clause::Is(1)],
            0.5,
            Connective::And,
        ));
        let fis = b.build().expect("valid");
        let mut s = FisScratch::new(&fis);
        let st = fis.eval(&[0.3], &mut out, &mut s).expect("fits");
        assert!(!st.any_fallback());
        assert!((out[0] - 0.45).abs() < 1e-15);
    }
}
