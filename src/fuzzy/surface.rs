//! The control surface of a system: one output sampled over one or two inputs (the others
//! held fixed), and its rendering as CSV or as an SVG heat map (line plot for one input).
//!
//! Owns: sampling and the two text renderings. Pure: no I/O (the CLI writes the file). Runs
//! offline, so it allocates freely. Units are those of the system's variables.

use std::fmt::Write as _;

use super::eval::FisScratch;
use super::system::Fis;

/// Plot geometry of the SVG, in px.
const WIDTH: f64 = 680.0;
const HEIGHT: f64 = 520.0;
const PLOT_LEFT: f64 = 80.0;
const PLOT_TOP: f64 = 50.0;
const PLOT_W: f64 = 440.0;
const PLOT_H: f64 = 400.0;
const BAR_LEFT: f64 = 560.0;
const BAR_W: f64 = 22.0;
/// Approximate number of axis ticks.
const TICKS: f64 = 5.0;

/// Viridis colour map anchors (matplotlib's, at 0, 1/8, ..., 1), for a perceptually even scale.
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

/// What to sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceRequest {
    /// Input along the horizontal axis.
    pub x: usize,
    /// Input along the vertical axis (`None`: a curve over `x`).
    pub y: Option<usize>,
    /// The output to sample.
    pub output: usize,
    /// Samples per axis (at least 2), from the lower to the upper end of each universe.
    pub points: usize,
    /// Value of every input (those on an axis are overwritten), in input order.
    pub hold: Vec<f64>,
}

impl SurfaceRequest {
    /// Sample output `output` over inputs `x` (and `y`), every other input at the middle of
    /// its range.
    #[must_use]
    pub fn centred(fis: &Fis, x: usize, y: Option<usize>, output: usize, points: usize) -> Self {
        Self {
            x,
            y,
            output,
            points,
            hold: fis.inputs().iter().map(|v| 0.5 * (v.lo + v.hi)).collect(),
        }
    }
}

/// Why a surface cannot be sampled.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SurfaceError {
    /// No such input.
    #[error("the system has no input {0} (it has {1})")]
    Input(usize, usize),
    /// No such output.
    #[error("the system has no output {0} (it has {1})")]
    Output(usize, usize),
    /// Both axes on the same input.
    #[error("the two axes must be different inputs")]
    SameInput,
    /// Too few or too many points.
    #[error("invalid number of points (expected 2..=1001, found {0})")]
    Points(usize),
    /// `hold` does not have one value per input.
    #[error("wrong number of held input values (expected {expected}, found {found})")]
    Hold {
        /// Inputs of the system.
        expected: usize,
        /// Values given.
        found: usize,
    },
}

/// Most samples per axis.
pub const MAX_SURFACE_POINTS: usize = 1001;

/// A sampled surface (or curve).
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Name of the system.
    pub system: String,
    /// Name of the horizontal input.
    pub x_name: String,
    /// Name of the vertical input, if any.
    pub y_name: Option<String>,
    /// Name of the output.
    pub output_name: String,
    /// Samples of the horizontal input.
    pub xs: Vec<f64>,
    /// Samples of the vertical input (empty for a curve).
    pub ys: Vec<f64>,
    /// Output values, row-major: `values[j * xs.len() + i]` at `(xs[i], ys[j])`.
    pub values: Vec<f64>,
    /// Number of samples where no rule fired and the fallback was used.
    pub fallbacks: usize,
    /// The held value of every input.
    pub hold: Vec<f64>,
    /// The inputs not on an axis, with their held values.
    pub held: Vec<(String, f64)>,
}

fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            if i + 1 == n {
                hi
            } else {
                lo + (hi - lo) * i as f64 / (n - 1) as f64
            }
        })
        .collect()
}

impl Surface {
    /// Sample `fis` as `req` says.
    ///
    /// # Errors
    /// The request names inputs or outputs the system does not have, or a bad point count.
    pub fn compute(fis: &Fis, req: &SurfaceRequest) -> Result<Surface, SurfaceError> {
        let (n_in, n_out) = (fis.inputs().len(), fis.outputs().len());
        for i in std::iter::once(req.x).chain(req.y) {
            if i >= n_in {
                return Err(SurfaceError::Input(i + 1, n_in));
            }
        }
        if req.output >= n_out {
            return Err(SurfaceError::Output(req.output + 1, n_out));
        }
        if req.y == Some(req.x) {
            return Err(SurfaceError::SameInput);
        }
        if !(2..=MAX_SURFACE_POINTS).contains(&req.points) {
            return Err(SurfaceError::Points(req.points));
        }
        if req.hold.len() != n_in {
            return Err(SurfaceError::Hold {
                expected: n_in,
                found: req.hold.len(),
            });
        }
        let xv = &fis.inputs()[req.x];
        let xs = linspace(xv.lo, xv.hi, req.points);
        let ys = req.y.map_or_else(Vec::new, |y| {
            let v = &fis.inputs()[y];
            linspace(v.lo, v.hi, req.points)
        });
        let mut scratch = FisScratch::new(fis);
        let mut inputs = req.hold.clone();
        let mut outputs = vec![0.0; n_out];
        let mut values = Vec::with_capacity(xs.len() * ys.len().max(1));
        let mut fallbacks = 0;
        let rows: Vec<Option<f64>> = if ys.is_empty() {
            vec![None]
        } else {
            ys.iter().copied().map(Some).collect()
        };
        for y in rows {
            if let (Some(yi), Some(yv)) = (req.y, y) {
                inputs[yi] = yv;
            }
            for &x in &xs {
                inputs[req.x] = x;
                // Sizes match by construction; an error cannot occur here.
                match fis.eval(&inputs, &mut outputs, &mut scratch) {
                    Ok(st) => {
                        if st.fallback_used(req.output) {
                            fallbacks += 1;
                        }
                        values.push(outputs[req.output]);
                    }
                    Err(_) => values.push(f64::NAN),
                }
            }
        }
        Ok(Surface {
            system: fis.name().to_string(),
            x_name: xv.name.clone(),
            y_name: req.y.map(|y| fis.inputs()[y].name.clone()),
            output_name: fis.outputs()[req.output].name.clone(),
            xs,
            ys,
            values,
            fallbacks,
            hold: req.hold.clone(),
            held: fis
                .inputs()
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != req.x && Some(*i) != req.y)
                .map(|(i, v)| (v.name.clone(), req.hold[i]))
                .collect(),
        })
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The surface as CSV: a header with the variable names, one row per sample, values at full
/// precision.
#[must_use]
pub fn surface_csv(s: &Surface) -> String {
    let mut out = String::new();
    match &s.y_name {
        Some(y) => {
            let _ = writeln!(
                out,
                "{},{},{}",
                csv_field(&s.x_name),
                csv_field(y),
                csv_field(&s.output_name)
            );
            for (j, y) in s.ys.iter().enumerate() {
                for (i, x) in s.xs.iter().enumerate() {
                    let _ = writeln!(out, "{x},{y},{}", s.values[j * s.xs.len() + i]);
                }
            }
        }
        None => {
            let _ = writeln!(
                out,
                "{},{}",
                csv_field(&s.x_name),
                csv_field(&s.output_name)
            );
            for (x, v) in s.xs.iter().zip(&s.values) {
                let _ = writeln!(out, "{x},{v}");
            }
        }
    }
    out
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn viridis(t: f64) -> String {
    if !t.is_finite() {
        return "#bbbbbb".into();
    }
    let t = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let i = (t.floor() as usize).min(VIRIDIS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (f64::from(p) + (f64::from(q) - f64::from(p)) * f).round() as u8;
    format!(
        "#{:02x}{:02x}{:02x}",
        mix(a.0, b.0),
        mix(a.1, b.1),
        mix(a.2, b.2)
    )
}

/// "Nice" tick positions covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return vec![lo];
    }
    let raw = span / TICKS;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() * step;
    let mut v = Vec::new();
    let mut k = 0.0;
    while first + k * step <= hi + step * 1e-9 {
        let t = first + k * step;
        v.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        k += 1.0;
    }
    v
}

fn label(x: f64) -> String {
    let s = format!("{:.4}", x);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

fn finite_range(values: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.iter().filter(|v| v.is_finite()) {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * lo.abs().max(1.0) {
        return (lo - 0.5, hi + 0.5);
    }
    (lo, hi)
}

/// The surface as an SVG document: a heat map with axes and a colour scale for two inputs,
/// a line plot for one.
#[must_use]
pub fn surface_svg(s: &Surface) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(o, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let title = match &s.y_name {
        Some(y) => format!(
            "{}: {} over {} and {}",
            s.system, s.output_name, s.x_name, y
        ),
        None => format!("{}: {} over {}", s.system, s.output_name, s.x_name),
    };
    let _ = writeln!(
        o,
        r#"<text x="{}" y="24" text-anchor="middle" font-size="15">{}</text>"#,
        PLOT_LEFT + PLOT_W / 2.0,
        escape(&title)
    );
    if !s.held.is_empty() {
        let held: Vec<String> = s.held.iter().map(|(n, v)| format!("{n} = {v}")).collect();
        let _ = writeln!(
            o,
            r#"<text x="{}" y="40" text-anchor="middle" font-size="11">{}</text>"#,
            PLOT_LEFT + PLOT_W / 2.0,
            escape(&format!("held: {}", held.join(", ")))
        );
    }
    let (x_lo, x_hi) = (
        s.xs.first().copied().unwrap_or(0.0),
        s.xs.last().copied().unwrap_or(1.0),
    );
    // A heat map draws each sample as a cell centred on it, so its axes reach half a cell
    // beyond the first and last samples; a curve's axes end at them.
    let heat = s.y_name.is_some();
    let half = |lo: f64, hi: f64, n: usize| {
        if heat && n > 1 {
            0.5 * (hi - lo) / (n - 1) as f64
        } else {
            0.0
        }
    };
    let hx = half(x_lo, x_hi, s.xs.len());
    let (ax_lo, ax_hi) = (x_lo - hx, x_hi + hx);
    let px = |x: f64| PLOT_LEFT + (x - ax_lo) / (ax_hi - ax_lo) * PLOT_W;
    let (v_lo, v_hi) = finite_range(&s.values);
    let (y_lo, y_hi, y_name) = match &s.y_name {
        Some(name) => (
            s.ys.first().copied().unwrap_or(0.0),
            s.ys.last().copied().unwrap_or(1.0),
            name.clone(),
        ),
        None => (v_lo, v_hi, s.output_name.clone()),
    };
    let hy = half(y_lo, y_hi, s.ys.len());
    let (ay_lo, ay_hi) = (y_lo - hy, y_hi + hy);
    let py = |y: f64| PLOT_TOP + PLOT_H - (y - ay_lo) / (ay_hi - ay_lo) * PLOT_H;

    if s.y_name.is_some() {
        let (nx, ny) = (s.xs.len(), s.ys.len());
        let (cw, ch) = (PLOT_W / nx as f64, PLOT_H / ny as f64);
        let _ = writeln!(o, r#"<g shape-rendering="crispEdges">"#);
        for (j, y) in s.ys.iter().enumerate() {
            for (i, x) in s.xs.iter().enumerate() {
                let v = s.values[j * nx + i];
                // The +0.5 px overlap hides hairline seams between cells in some viewers.
                let _ = writeln!(
                    o,
                    r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{}"/>"#,
                    px(*x) - 0.5 * cw,
                    py(*y) - 0.5 * ch,
                    cw + 0.5,
                    ch + 0.5,
                    viridis((v - v_lo) / (v_hi - v_lo))
                );
            }
        }
        // Colour scale.
        let steps = 64;
        for k in 0..steps {
            let t0 = k as f64 / steps as f64;
            let _ = writeln!(
                o,
                r#"<rect x="{BAR_LEFT}" y="{:.2}" width="{BAR_W}" height="{:.2}" fill="{}"/>"#,
                PLOT_TOP + PLOT_H * (1.0 - t0 - 1.0 / steps as f64),
                PLOT_H / steps as f64 + 0.5,
                viridis(t0 + 0.5 / steps as f64)
            );
        }
        let _ = writeln!(o, "</g>");
        let _ = writeln!(
            o,
            r#"<rect x="{BAR_LEFT}" y="{PLOT_TOP}" width="{BAR_W}" height="{PLOT_H}" fill="none" stroke="black"/>"#
        );
        for t in ticks(v_lo, v_hi) {
            let y = PLOT_TOP + PLOT_H - (t - v_lo) / (v_hi - v_lo) * PLOT_H;
            let _ = writeln!(
                o,
                r#"<line x1="{}" y1="{y:.2}" x2="{}" y2="{y:.2}" stroke="black"/><text x="{}" y="{:.2}">{}</text>"#,
                BAR_LEFT + BAR_W,
                BAR_LEFT + BAR_W + 5.0,
                BAR_LEFT + BAR_W + 8.0,
                y + 4.0,
                label(t)
            );
        }
        let _ = writeln!(
            o,
            r#"<text transform="translate({},{}) rotate(90)" text-anchor="middle">{}</text>"#,
            BAR_LEFT + BAR_W + 58.0,
            PLOT_TOP + PLOT_H / 2.0,
            escape(&s.output_name)
        );
    } else {
        let pts: Vec<String> =
            s.xs.iter()
                .zip(&s.values)
                .filter(|(_, v)| v.is_finite())
                .map(|(x, v)| format!("{:.2},{:.2}", px(*x), py(*v)))
                .collect();
        let _ = writeln!(
            o,
            r#"<polyline fill="none" stroke="{}" stroke-width="2" points="{}"/>"#,
            viridis(0.3),
            pts.join(" ")
        );
    }

    // Axes, ticks and labels.
    let _ = writeln!(
        o,
        r#"<rect x="{PLOT_LEFT}" y="{PLOT_TOP}" width="{PLOT_W}" height="{PLOT_H}" fill="none" stroke="black"/>"#
    );
    for t in ticks(x_lo, x_hi) {
        let x = px(t);
        let _ = writeln!(
            o,
            r#"<line x1="{x:.2}" y1="{}" x2="{x:.2}" y2="{}" stroke="black"/><text x="{x:.2}" y="{}" text-anchor="middle">{}</text>"#,
            PLOT_TOP + PLOT_H,
            PLOT_TOP + PLOT_H + 5.0,
            PLOT_TOP + PLOT_H + 19.0,
            label(t)
        );
    }
    for t in ticks(y_lo, y_hi) {
        let y = py(t);
        let _ = writeln!(
            o,
            r#"<line x1="{}" y1="{y:.2}" x2="{PLOT_LEFT}" y2="{y:.2}" stroke="black"/><text x="{}" y="{:.2}" text-anchor="end">{}</text>"#,
            PLOT_LEFT - 5.0,
            PLOT_LEFT - 8.0,
            y + 4.0,
            label(t)
        );
    }
    let _ = writeln!(
        o,
        r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
        PLOT_LEFT + PLOT_W / 2.0,
        PLOT_TOP + PLOT_H + 40.0,
        escape(&s.x_name)
    );
    let _ = writeln!(
        o,
        r#"<text transform="translate({},{}) rotate(-90)" text-anchor="middle">{}</text>"#,
        PLOT_LEFT - 55.0,
        PLOT_TOP + PLOT_H / 2.0,
        escape(&y_name)
    );
    if s.fallbacks > 0 {
        let _ = writeln!(
            o,
            r#"<text x="{PLOT_LEFT}" y="{}" font-size="11">no rule fired at {} of {} samples (fallback used)</text>"#,
            HEIGHT - 8.0,
            s.fallbacks,
            s.values.len()
        );
    }
    let _ = writeln!(o, "</svg>");
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(ticks(-1.0, 1.0), vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
        assert_eq!(ticks(2.0, 2.0), vec![2.0]);
    }

    #[test]
    fn colour_map_runs_from_purple_to_yellow() {
        assert_eq!(viridis(0.0), "#440154");
        assert_eq!(viridis(1.0), "#fde725");
        assert_eq!(viridis(f64::NAN), "#bbbbbb");
    }

    #[test]
    fn labels_drop_trailing_zeros() {
        assert_eq!(label(0.5), "0.5");
        assert_eq!(label(10.0), "10");
        assert_eq!(label(-0.0), "0");
    }
}
