//! Pareto machinery: dominance, fast non-dominated sorting and crowding distance (Deb et
//! al. 2002), and the Fonseca & Fleming (1993) rank-based fitness with sharing (models.md
//! §8.1). Everything is deterministic: ties keep index order.

use super::Individual;

/// `a` dominates `b`: no worse in every objective and better in at least one (minimising).
#[must_use]
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    let mut better = false;
    for (x, y) in a.iter().zip(b) {
        if x > y {
            return false;
        }
        if x < y {
            better = true;
        }
    }
    better
}

/// The fronts of `pop` (indices, first front first), each in ascending index order.
#[must_use]
pub fn non_dominated_fronts(pop: &[Individual]) -> Vec<Vec<usize>> {
    let n = pop.len();
    let mut dominated_by_me: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut count = vec![0usize; n];
    for i in 0..n {
        for j in (i + 1)..n {
            let (a, b) = (&pop[i].objectives, &pop[j].objectives);
            if dominates(a, b) {
                dominated_by_me[i].push(j);
                count[j] += 1;
            } else if dominates(b, a) {
                dominated_by_me[j].push(i);
                count[i] += 1;
            }
        }
    }
    let mut fronts = Vec::new();
    let mut current: Vec<usize> = (0..n).filter(|&i| count[i] == 0).collect();
    while !current.is_empty() {
        let mut next = Vec::new();
        for &i in &current {
            for &j in &dominated_by_me[i] {
                count[j] -= 1;
                if count[j] == 0 {
                    next.push(j);
                }
            }
        }
        next.sort_unstable();
        fronts.push(std::mem::replace(&mut current, next));
    }
    fronts
}

/// Crowding distance of each member of `front` (same order); boundary points get +∞.
#[must_use]
pub fn crowding(pop: &[Individual], front: &[usize]) -> Vec<f64> {
    let k = front.len();
    let mut d = vec![0.0; k];
    if k <= 2 {
        return vec![f64::INFINITY; k];
    }
    let m = pop[front[0]].objectives.len();
    let mut order: Vec<usize> = (0..k).collect();
    for o in 0..m {
        let val = |i: usize| pop[front[i]].objectives[o];
        order.sort_by(|&a, &b| val(a).total_cmp(&val(b)).then(a.cmp(&b)));
        let (lo, hi) = (val(order[0]), val(order[k - 1]));
        d[order[0]] = f64::INFINITY;
        d[order[k - 1]] = f64::INFINITY;
        let range = hi - lo;
        if !(range.is_finite() && range > 0.0) {
            continue;
        }
        for w in 1..(k - 1) {
            d[order[w]] += (val(order[w + 1]) - val(order[w - 1])) / range;
        }
    }
    d
}

/// Fonseca–Fleming fitness of every member of `pop` (higher is better; models.md §8.1):
/// rank = 1 + number of dominators; raw fitness interpolated linearly from N (best) to 1
/// (worst) in rank order and averaged within each rank; shared by the niche count over
/// normalised objective distance with radius `sigma_share`, rescaled so each rank keeps
/// its total.
#[must_use]
pub fn fonseca_fleming_fitness(pop: &[Individual], sigma_share: f64) -> Vec<f64> {
    let n = pop.len();
    let rank: Vec<usize> = (0..n)
        .map(|i| {
            1 + (0..n)
                .filter(|&j| dominates(&pop[j].objectives, &pop[i].objectives))
                .count()
        })
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| (rank[i], i));
    let mut raw = vec![0.0; n];
    let mut start = 0;
    while start < n {
        let r = rank[order[start]];
        let end = start + order[start..].iter().take_while(|&&i| rank[i] == r).count();
        // Positions start..end get N - pos (linear from N to 1); their mean is shared.
        let mean = (start..end).map(|p| (n - p) as f64).sum::<f64>() / (end - start) as f64;
        let members = &order[start..end];
        let niche = niche_counts(pop, members, sigma_share);
        let shared: Vec<f64> = niche.iter().map(|m| mean / m).collect();
        let scale = mean * members.len() as f64 / shared.iter().sum::<f64>();
        for (&i, s) in members.iter().zip(shared) {
            raw[i] = s * scale;
        }
        start = end;
    }
    raw
}

/// Niche count m_i = Σ_j max(0, 1 − d_ij/σ) within `members`, d normalised per objective
/// by the members' range.
fn niche_counts(pop: &[Individual], members: &[usize], sigma: f64) -> Vec<f64> {
    let m = pop[members[0]].objectives.len();
    let span: Vec<f64> = (0..m)
        .map(|o| {
            let vals = members
                .iter()
                .map(|&i| pop[i].objectives[o])
                .filter(|v| v.is_finite());
            let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
            if hi > lo { hi - lo } else { 1.0 }
        })
        .collect();
    members
        .iter()
        .map(|&i| {
            members
                .iter()
                .map(|&j| {
                    let d2: f64 = (0..m)
                        .map(|o| {
                            let d = (pop[i].objectives[o] - pop[j].objectives[o]) / span[o];
                            if d.is_finite() { d * d } else { 0.0 }
                        })
                        .sum();
                    (1.0 - d2.sqrt() / sigma).max(0.0)
                })
                .sum::<f64>()
        })
        .collect()
}
