//! Working with a Pareto front: the two-objective hypervolume (the benchmark's measure), the
//! pick of one solution (models.md §8.7) and the front as CSV and as an SVG scatter plot.

use super::Individual;

/// Hypervolume dominated by `points` (two objectives, minimised) up to `reference`; points
/// not strictly better than the reference in both objectives add nothing.
#[must_use]
pub fn hypervolume_2d(points: &[[f64; 2]], reference: [f64; 2]) -> f64 {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0] < reference[0] && q[1] < reference[1])
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut hv = 0.0;
    let mut best_f2 = reference[1];
    for q in p {
        if q[1] < best_f2 {
            hv += (reference[0] - q[0]) * (best_f2 - q[1]);
            best_f2 = q[1];
        }
    }
    hv
}

/// The pick of models.md §8.7 among `front`: of the solutions with f1 ≤ 1.1·min f1, the
/// smallest objective `by` (1 for f2, 2 for f3), ties broken by the smallest f1. `None` on
/// an empty front or when no objective is finite.
#[must_use]
pub fn pick_index(front: &[Individual], by: usize) -> Option<usize> {
    let f1_min = front
        .iter()
        .map(|i| i.objectives[0])
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    if !f1_min.is_finite() {
        return None;
    }
    // 10 % slack on the first objective (models.md §8.7).
    let limit = 1.1 * f1_min;
    (0..front.len())
        .filter(|&i| front[i].objectives[0] <= limit)
        .min_by(|&a, &b| {
            let (oa, ob) = (&front[a].objectives, &front[b].objectives);
            let ka = oa.get(by).copied().unwrap_or(0.0);
            let kb = ob.get(by).copied().unwrap_or(0.0);
            ka.total_cmp(&kb).then(oa[0].total_cmp(&ob[0]))
        })
}

/// Write `front` as CSV: a header of `objective_names` then `gene_names`, one row each.
pub fn write_front_csv(
    w: &mut dyn std::io::Write,
    objective_names: &[&str],
    gene_names: &[String],
    front: &[Individual],
) -> std::io::Result<()> {
    let header: Vec<&str> = objective_names
        .iter()
        .copied()
        .chain(gene_names.iter().map(String::as_str))
        .collect();
    writeln!(w, "{}", header.join(","))?;
    for ind in front {
        let row: Vec<String> = ind
            .objectives
            .iter()
            .chain(&ind.genes)
            .map(|v| format!("{v}"))
            .collect();
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

/// Plot area of [`front_svg`] [px] and its margin.
const SVG_SIZE_PX: f64 = 400.0;
const SVG_MARGIN_PX: f64 = 50.0;

/// The first two objectives of `front` as an SVG scatter plot, `chosen` marked in red.
#[must_use]
pub fn front_svg(names: [&str; 2], front: &[Individual], chosen: Option<usize>) -> String {
    let pts: Vec<(usize, f64, f64)> = front
        .iter()
        .enumerate()
        .filter(|(_, i)| i.objectives.len() >= 2)
        .map(|(k, i)| (k, i.objectives[0], i.objectives[1]))
        .filter(|(_, x, y)| x.is_finite() && y.is_finite())
        .collect();
    let range = |f: fn(&(usize, f64, f64)) -> f64| {
        let lo = pts.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        if hi > lo {
            (lo, hi)
        } else {
            (lo - 0.5, lo + 0.5)
        }
    };
    let ((x0, x1), (y0, y1)) = (range(|p| p.1), range(|p| p.2));
    let (m, s) = (SVG_MARGIN_PX, SVG_SIZE_PX);
    let w = s + 2.0 * m;
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{w}\">\n\
         <rect x=\"{m}\" y=\"{m}\" width=\"{s}\" height=\"{s}\" fill=\"none\" stroke=\"black\"/>\n\
         <text x=\"{cx}\" y=\"{by}\" text-anchor=\"middle\">{n0} ({x0:.4} to {x1:.4})</text>\n\
         <text x=\"15\" y=\"{cx}\" transform=\"rotate(-90 15 {cx})\" text-anchor=\"middle\">{n1} ({y0:.4} to {y1:.4})</text>\n",
        cx = m + s / 2.0,
        by = w - 15.0,
        n0 = names[0],
        n1 = names[1],
    );
    for (k, x, y) in pts {
        let px = m + (x - x0) / (x1 - x0) * s;
        let py = m + s - (y - y0) / (y1 - y0) * s;
        let colour = if Some(k) == chosen {
            "red"
        } else {
            "steelblue"
        };
        svg.push_str(&format!(
            "<circle cx=\"{px:.1}\" cy=\"{py:.1}\" r=\"4\" fill=\"{colour}\"/>\n"
        ));
    }
    svg.push_str("</svg>\n");
    svg
}
