//! How many terms each column group keeps (docs/error.md, "Column groups"): from each group's
//! measured error curve ([`crate::curve::GroupCurve`]) and the byte cost of its terms, either
//! the smallest model meeting every target, or, when the budget cannot hold that, the model in
//! the budget whose worst group is best (errors as fractions of their targets).

use crate::curve::{histogram_p999, GroupCurve, GroupPoint, BINS};

/// The error targets of a model, 8-bit codes (docs/error.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Targets {
    /// Fixed-exposure maximum (the paper's criterion: 1 code).
    pub fixed_max: f64,
    /// Adaptive-exposure maximum.
    pub adaptive_max: f64,
    /// Adaptive-exposure 99.9th percentile.
    pub adaptive_p999: f64,
}

impl Targets {
    /// A point's worst error as a fraction of its target: < 1 meets both maxima.
    fn score(&self, p: &GroupPoint) -> f64 {
        (p.fixed_max / self.fixed_max).max(p.adaptive_max / self.adaptive_max)
    }
}

/// The chosen point of every group (indices into its curve) and what it achieves.
#[derive(Debug, Clone, PartialEq)]
pub struct Allocation {
    pub choice: Vec<usize>,
    /// Bytes of the groups' factors, by `bytes(g, terms)`.
    pub bytes: usize,
    /// Whether the choice meets every target.
    pub met_targets: bool,
    /// Whether the budget (not the measured term counts) limited the choice.
    pub capped_by_bytes: bool,
}

/// Chooses a point per group. `bytes(g, terms)` is the file bytes of group g's factors at
/// that many terms; `budget` those of all groups together (`None`: no limit).
pub fn allocate(
    curves: &[GroupCurve],
    bytes: &dyn Fn(usize, usize) -> usize,
    targets: &Targets,
    budget: Option<usize>,
) -> Option<Allocation> {
    let total = |choice: &[usize]| -> usize {
        choice
            .iter()
            .enumerate()
            .map(|(g, &i)| bytes(g, curves[g].points[i].terms))
            .sum()
    };
    let fits = |choice: &[usize]| budget.is_none_or(|b| total(choice) <= b);
    if let Some(choice) = meeting_targets(curves, bytes, targets) {
        if fits(&choice) {
            return Some(Allocation {
                bytes: total(&choice),
                choice,
                met_targets: true,
                capped_by_bytes: false,
            });
        }
    }
    let choice = best_in_budget(curves, targets, &fits)?;
    let at_most = curves
        .iter()
        .zip(&choice)
        .any(|(c, &i)| i + 1 < c.points.len());
    Some(Allocation {
        bytes: total(&choice),
        met_targets: false,
        capped_by_bytes: budget.is_some() && at_most,
        choice,
    })
}

/// The smallest choice meeting every target, if the measured points hold one: each group at its
/// first point meeting both maxima, then, while the summed histogram's 99.9th percentile is at
/// or above its target, one more step for the group whose step removes the most entries above
/// the target per byte.
fn meeting_targets(
    curves: &[GroupCurve],
    bytes: &dyn Fn(usize, usize) -> usize,
    targets: &Targets,
) -> Option<Vec<usize>> {
    let mut choice: Vec<usize> = curves
        .iter()
        .map(|c| c.points.iter().position(|p| targets.score(p) < 1.0))
        .collect::<Option<_>>()?;
    // Entries at or above the p99.9 target: bins from the one holding the target.
    let first_bad_bin = crate::curve::bin(targets.adaptive_p999 as f32);
    let above =
        |p: &GroupPoint| -> u64 { p.histogram[first_bad_bin..].iter().map(|n| *n as u64).sum() };
    loop {
        let mut histogram = vec![0u32; BINS];
        for (c, &i) in curves.iter().zip(&choice) {
            histogram
                .iter_mut()
                .zip(&c.points[i].histogram)
                .for_each(|(x, y)| *x += y);
        }
        if histogram_p999(&histogram) < targets.adaptive_p999 {
            return Some(choice);
        }
        let step = (0..curves.len())
            .filter(|&g| choice[g] + 1 < curves[g].points.len())
            .map(|g| {
                let (now, next) = (
                    &curves[g].points[choice[g]],
                    &curves[g].points[choice[g] + 1],
                );
                let gained = above(now).saturating_sub(above(next)) as f64;
                let cost = bytes(g, next.terms)
                    .saturating_sub(bytes(g, now.terms))
                    .max(1);
                (g, gained / cost as f64)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        choice[step.0] += 1;
    }
}

/// The fitting choice whose worst group score is lowest: for a score level ε, each group takes
/// its first point scoring ≤ ε (or its best point if none does); bytes fall as ε rises, so the
/// lowest fitting ε is found by bisection over the points' scores.
fn best_in_budget(
    curves: &[GroupCurve],
    targets: &Targets,
    fits: &dyn Fn(&[usize]) -> bool,
) -> Option<Vec<usize>> {
    let at_level = |eps: f64| -> Vec<usize> {
        curves
            .iter()
            .map(|c| {
                c.points
                    .iter()
                    .position(|p| targets.score(p) <= eps)
                    .unwrap_or_else(|| best_point(c, targets))
            })
            .collect()
    };
    let mut levels: Vec<f64> = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| targets.score(p)))
        .collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    // The highest level takes every group's first point: the smallest choice of all.
    if !fits(&at_level(*levels.last()?)) {
        return None;
    }
    let (mut lo, mut hi) = (0, levels.len() - 1);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if fits(&at_level(levels[mid])) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    Some(at_level(levels[lo]))
}

/// The index of a curve's lowest-scoring point (the first of equals).
fn best_point(c: &GroupCurve, targets: &Targets) -> usize {
    (0..c.points.len())
        .min_by(|&a, &b| {
            targets
                .score(&c.points[a])
                .total_cmp(&targets.score(&c.points[b]))
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curve whose point i has `terms[i]` terms and errors `errors[i]` (fixed = adaptive / 2),
    /// with `entries` histogram entries at the adaptive error.
    fn curve(terms: &[usize], errors: &[f64], entries: u32) -> GroupCurve {
        GroupCurve {
            points: terms
                .iter()
                .zip(errors)
                .map(|(&terms, &e)| {
                    let mut histogram = vec![0; BINS];
                    histogram[crate::curve::bin(e as f32)] = entries;
                    GroupPoint {
                        terms,
                        fixed_max: e / 2.0,
                        adaptive_max: e,
                        histogram,
                        row_squared_error: vec![],
                        direction_fixed: vec![],
                        row_max: vec![],
                    }
                })
                .collect(),
        }
    }

    const TARGETS: Targets = Targets {
        fixed_max: 1.0,
        adaptive_max: 2.0,
        adaptive_p999: 0.5,
    };

    #[test]
    fn meets_targets_with_the_fewest_bytes() {
        let curves = [
            curve(&[1, 2, 3, 4], &[8.0, 1.9, 0.4, 0.1], 100),
            curve(&[1, 2, 3], &[1.5, 0.3, 0.2], 100),
        ];
        let bytes = |_g: usize, terms: usize| 10 * terms;
        let a = allocate(&curves, &bytes, &TARGETS, None).unwrap();
        // The maxima alone give points 1 and 0, every entry at 1.5 codes or more: the
        // percentile then needs one step of each group.
        assert!(a.met_targets);
        assert_eq!(a.choice, vec![2, 1]);
        assert_eq!(a.bytes, 50);
    }

    #[test]
    fn in_a_small_budget_the_worst_group_is_best() {
        let curves = [
            curve(&[1, 2, 3, 4], &[8.0, 4.0, 2.5, 0.5], 100),
            curve(&[1, 2, 3, 4], &[6.0, 3.0, 1.0, 0.2], 100),
        ];
        let bytes = |_g: usize, terms: usize| 10 * terms;
        let a = allocate(&curves, &bytes, &TARGETS, Some(50)).unwrap();
        assert!(!a.met_targets && a.capped_by_bytes);
        assert!(a.bytes <= 50);
        // Worst scores: (2.5/2, 3/2) at [2, 1] = 1.5 for 50 bytes; [1, 2] = 2 also fits.
        assert_eq!(a.choice, vec![2, 1]);
        assert!(allocate(&curves, &bytes, &TARGETS, Some(19)).is_none());
    }
}
