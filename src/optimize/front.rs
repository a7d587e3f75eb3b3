//! Working with a Pareto front: the two-objective hypervolume (the benchmark's measure), the
//! pick of one solution (models.md §8.7) and the front as CSV.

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
