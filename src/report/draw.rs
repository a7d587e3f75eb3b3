//! The page: one drawing code for SVG and PNG (plotters), laid out for A4 portrait at 150 dpi.
//!
//! Top to bottom: the summary of each session; the knee angle with the reference, the
//! per-cycle extension peaks and the event marks; the pulse width; per cycle, the error and the
//! burst duration (the fatigue trend: a rising burst at a steady error means a tiring muscle).
//! A second recording (`--compare`) is drawn over the first in its own colour.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::data::Trace;

/// Page size [px]: A4 portrait at 150 dpi.
pub const PAGE_PX: (u32, u32) = (1240, 1754);
/// The embedded font's family name, as registered in [`super::register_font`].
pub const FONT: &str = "sans-serif";

const TEXT_PX: u32 = 19;
const LABEL_PX: u32 = 20;
const TITLE_PX: u32 = 30;
/// One colour per trace: the session, then the one compared with it.
const TRACE_COLOURS: [RGBColor; 2] = [RGBColor(31, 94, 168), RGBColor(214, 96, 23)];
const REFERENCE_COLOUR: RGBColor = RGBColor(90, 90, 90);
const PEAK_COLOUR: RGBColor = RGBColor(200, 30, 40);
const MARK_COLOUR: RGBColor = RGBColor(170, 0, 0);

type DrawResult = Result<(), String>;

/// Draw `traces` (one, or two to compare) on `root`.
pub fn page<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, traces: &[Trace]) -> DrawResult {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let summary_px = 70 + 30 * (traces.len() as u32) * 5;
    let (head, body) = root.split_vertically(summary_px);
    header(&head, traces)?;
    let rest = PAGE_PX.1 - summary_px;
    let (angle, lower) = body.split_vertically(rest * 45 / 100);
    let (pw, cycles) = lower.split_vertically(rest * 25 / 100);
    let (errors, bursts) = cycles.split_horizontally(PAGE_PX.0 / 2);
    let t_max = traces.iter().map(|t| t.duration_s).fold(1.0f64, f64::max);
    angle_panel(&angle, traces, t_max)?;
    pw_panel(&pw, traces, t_max)?;
    cycle_panel(&errors, traces, "cycle error [deg]", |c| c.error_deg)?;
    cycle_panel(&bursts, traces, "burst duration [s]", |c| c.burst_s)?;
    root.present().map_err(|e| e.to_string())
}

fn style(px: u32) -> TextStyle<'static> {
    (FONT, px).into_font().into()
}

/// The chart of one panel on `area`: caption, axes over `x` and `y` with their descriptions,
/// tick labels with no decimals on x and `y_decimals` on y, no minor grid.
fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    (x, x_desc): (std::ops::Range<f64>, &str),
    (y, y_desc): (std::ops::Range<f64>, &str),
    y_decimals: usize,
) -> Result<Chart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(area)
        .margin(20)
        .caption(caption, style(LABEL_PX + 2))
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.y_decimals$}"))
        .label_style(style(TEXT_PX))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

/// A panel's chart: linear axes in f64.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn header<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, traces: &[Trace]) -> DrawResult {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let title = if traces.len() > 1 {
        "FES knee swing: session report (compared)"
    } else {
        "FES knee swing: session report"
    };
    area.draw_text(title, &style(TITLE_PX), (30, 20))
        .map_err(e)?;
    let mut y = 70;
    for (i, t) in traces.iter().enumerate() {
        let colour = TRACE_COLOURS[i % TRACE_COLOURS.len()];
        area.draw_text(&t.label, &style(LABEL_PX).color(&colour), (30, y))
            .map_err(e)?;
        y += 30;
        for line in &t.summary {
            area.draw_text(line, &style(TEXT_PX), (50, y)).map_err(e)?;
            y += 28;
        }
        y += 10;
    }
    Ok(())
}

fn angle_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    traces: &[Trace],
    t_max: f64,
) -> DrawResult {
    let (lo, hi) = angle_range(traces);
    let mut chart = panel(
        area,
        "Knee angle (0° = full extension)",
        (0.0..t_max, "time [s]"),
        (lo..hi, "knee flexion [deg]"),
        0,
    )?;
    for (i, t) in traces.iter().enumerate() {
        let colour = TRACE_COLOURS[i % TRACE_COLOURS.len()];
        chart
            .draw_series(LineSeries::new(envelope(t), colour.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label(format!("{}: knee angle", t.label))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3)));
        let reference = t
            .buckets
            .iter()
            .filter(|b| b.reference_deg.is_finite())
            .map(|b| (b.t_s, b.reference_deg));
        let reference = chart
            .draw_series(LineSeries::new(reference, REFERENCE_COLOUR.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        if i == 0 {
            reference.label("target / reference").legend(|(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], REFERENCE_COLOUR.stroke_width(3))
            });
        }
        let peaks = t
            .cycles
            .iter()
            .map(|c| (c.t_ns as f64 * 1e-9, c.max_extension_deg));
        let peaks = chart
            .draw_series(peaks.map(|p| Circle::new(p, 4, PEAK_COLOUR.filled())))
            .map_err(|e| e.to_string())?;
        if i == 0 {
            peaks
                .label("max extension per cycle")
                .legend(|(x, y)| Circle::new((x + 10, y), 4, PEAK_COLOUR.filled()));
        }
        for (k, m) in t.marks.iter().enumerate() {
            let x = m.t_ns as f64 * 1e-9;
            // Three label rows, so marks close in time stay readable.
            let label_y = hi - (k % 3) as f64 * (hi - lo) * 0.045;
            chart
                .draw_series(LineSeries::new(
                    [(x, lo), (x, hi)],
                    MARK_COLOUR.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
            // Labels hang left of their line, so one at the session's end stays on the page.
            let label = style(TEXT_PX - 3)
                .color(&MARK_COLOUR)
                .pos(Pos::new(HPos::Right, VPos::Top));
            chart
                .draw_series(std::iter::once(Text::new(
                    m.kind.clone(),
                    (x, label_y),
                    label,
                )))
                .map_err(|e| e.to_string())?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font(style(TEXT_PX))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

/// The angle trace: every tick, or per bucket its lowest then highest angle, so the line
/// sweeps the whole range the knee covered in the bucket.
fn envelope(t: &Trace) -> Vec<(f64, f64)> {
    if t.one_tick_per_bucket {
        return t.buckets.iter().map(|b| (b.t_s, b.angle_min_deg)).collect();
    }
    t.buckets
        .iter()
        .flat_map(|b| [(b.t_s, b.angle_min_deg), (b.t_s, b.angle_max_deg)])
        .collect()
}

fn angle_range(traces: &[Trace]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for b in traces.iter().flat_map(|t| &t.buckets) {
        for v in [b.angle_min_deg, b.angle_max_deg, b.reference_deg] {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !lo.is_finite() {
        return (0.0, 90.0);
    }
    ((lo - 5.0).floor(), (hi + 10.0).ceil())
}

fn pw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    traces: &[Trace],
    t_max: f64,
) -> DrawResult {
    let pw_max = traces
        .iter()
        .flat_map(|t| &t.buckets)
        .map(|b| b.pw_max_us)
        .fold(10.0f64, f64::max);
    let mut chart = panel(
        area,
        "Stimulation",
        (0.0..t_max, "time [s]"),
        (0.0..pw_max * 1.1, "pulse width [µs]"),
        0,
    )?;
    for (i, t) in traces.iter().enumerate() {
        let colour = TRACE_COLOURS[i % TRACE_COLOURS.len()];
        let steps = t
            .buckets
            .windows(2)
            .flat_map(|w| [(w[0].t_s, w[0].pw_max_us), (w[1].t_s, w[0].pw_max_us)]);
        chart
            .draw_series(LineSeries::new(steps, colour.stroke_width(1)))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn cycle_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    traces: &[Trace],
    what: &str,
    value: impl Fn(&crate::telemetry::CycleMsg) -> f64,
) -> DrawResult {
    let points: Vec<Vec<(f64, f64)>> = traces
        .iter()
        .map(|t| {
            t.cycles
                .iter()
                .filter(|c| value(c).is_finite())
                .map(|c| (f64::from(c.cycle), value(c)))
                .collect()
        })
        .collect();
    let all = points.iter().flatten();
    let n_max = all.clone().map(|p| p.0).fold(1.0f64, f64::max);
    let (lo, hi) = all.fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    let pad = ((hi - lo) * 0.1).max(0.05);
    // Durations and other non-negative figures start at zero.
    let bottom = if lo >= 0.0 { 0.0 } else { lo - pad };
    // Two decimals: burst durations are tenths of a second.
    let mut chart = panel(
        area,
        &format!("Per cycle: {what}"),
        (0.0..n_max + 1.0, "cycle"),
        (bottom..hi + pad, what),
        2,
    )?;
    for (i, pts) in points.into_iter().enumerate() {
        let colour = TRACE_COLOURS[i % TRACE_COLOURS.len()];
        chart
            .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, colour.filled())))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}
