//! Stepwise selection judged on held-out blocks (method notes: `design/discrepancy.md`).
//!
//! Each step fits every candidate together with the groups already chosen on the fit blocks and
//! scores it on the held-out blocks. The channels are weighted by the inverse RMS of the current
//! model's fit residual, so a channel that already fits to its noise counts as much as one that
//! does not, and nobody's units dominate. The best candidate is added only if
//! - the held-out RMSE of some channel falls by at least `MIN_GAIN` and the weighted held-out score
//!   falls,
//! - BIC on the fit blocks falls,
//! - a block-bootstrap 95 % interval of one of its coefficients excludes zero (plain least-squares
//!   errors are far too small on autocorrelated 100-1000 Hz residuals),
//! - its fitted contribution is above the resolution floor of the channel (a change nobody could
//!   measure is not an effect), and its fitted values are physical.
//!
//! After each addition every earlier group is checked again and dropped if the others now do its
//! work (held-out RMSE worse by less than `DROP_LOSS` without it).

use super::regress::{contribution, percentile_interval, solve, sse, weighted, Design, BOOTSTRAP_RESAMPLES};
use nalgebra::{DMatrix, DVector};

/// Clear-improvement threshold on a channel's held-out RMSE.
pub const MIN_GAIN: f64 = 0.05;
/// A chosen group is dropped when leaving it out costs less than this on every channel.
pub const DROP_LOSS: f64 = 0.02;
/// Two candidates are a tie when the second achieves this share of the first one's improvement.
pub const TIE_SHARE: f64 = 0.98;
/// Most groups one analysis adds.
pub const MAX_STEPS: usize = 8;

/// What the selection needs to know about each candidate group.
pub struct Candidate {
    pub name: String,
    /// Its columns in the design.
    pub cols: Vec<usize>,
    /// Tie-break rank (lower wins).
    pub prior: u8,
}

/// The verdict on one candidate at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    pub group: usize,
    /// Weighted held-out score relative to the current model (< 1 is better).
    pub score_ratio: f64,
    /// Largest relative fall of a channel's held-out RMSE.
    pub best_channel_gain: f64,
    pub verdict: String,
}

/// One step of the selection.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Step {
    pub candidates: Vec<Scored>,
    pub added: Option<usize>,
    pub dropped: Option<usize>,
}

/// The outcome: chosen groups (in design order of their columns), their coefficients and the
/// weights of the last step.
#[derive(Debug, Clone)]
pub struct Selection {
    pub chosen: Vec<usize>,
    pub steps: Vec<Step>,
    pub weights: [f64; 6],
}

/// Thresholds that depend on the data: the weight floor and the resolution floor per channel.
pub struct Floors {
    /// Smallest RMS a channel's weight is computed from (keeps ideal data finite).
    pub weight: [f64; 6],
    /// Smallest held-out RMS contribution that counts as an effect.
    pub resolution: [f64; 6],
}

struct Sets {
    fit: [DMatrix<f64>; 6],
    held: [DMatrix<f64>; 6],
    n_fit: f64,
    n_held: f64,
}

fn columns_of(candidates: &[Candidate], chosen: &[usize]) -> Vec<usize> {
    chosen.iter().flat_map(|&g| candidates[g].cols.iter().copied()).collect()
}

impl Sets {
    fn fit(&self, cols: &[usize], weights: &[f64; 6]) -> Option<DVector<f64>> {
        solve(&weighted(&self.fit, weights), cols)
    }

    fn mse(grams: &[DMatrix<f64>; 6], n: f64, cols: &[usize], theta: &DVector<f64>) -> [f64; 6] {
        std::array::from_fn(|c| sse(&grams[c], cols, theta) / n)
    }

    fn weights(&self, cols: &[usize], previous: &[f64; 6], floors: &Floors) -> [f64; 6] {
        let theta = self.fit(cols, previous).unwrap_or_else(|| DVector::zeros(cols.len()));
        let mse = Self::mse(&self.fit, self.n_fit, cols, &theta);
        std::array::from_fn(|c| 1.0 / mse[c].sqrt().max(floors.weight[c]))
    }
}

fn score(mse: &[f64; 6], weights: &[f64; 6]) -> f64 {
    mse.iter().zip(weights).map(|(m, w)| m * w * w).sum::<f64>() / 6.0
}

fn bic(weighted_sse: f64, n: f64, k: usize) -> f64 {
    n * (weighted_sse.max(1e-300) / n).ln() + k as f64 * n.ln()
}

/// Physical check of a group's fitted corrections.
pub type PhysicalCheck<'a> = dyn Fn(usize, &[f64]) -> bool + 'a;

/// Forward selection with a backward check (module notes).
pub fn stepwise(design: &Design, candidates: &[Candidate], floors: &Floors, physical: &PhysicalCheck) -> Selection {
    let sets = Sets {
        fit: design.channel_grams(false),
        held: design.channel_grams(true),
        n_fit: design.rows(false).max(1) as f64,
        n_held: design.rows(true).max(1) as f64,
    };
    let mut chosen: Vec<usize> = Vec::new();
    let mut steps = Vec::new();
    let mut weights = sets.weights(&[], &[1.0; 6], floors);

    for _ in 0..MAX_STEPS {
        let cols = columns_of(candidates, &chosen);
        weights = sets.weights(&cols, &weights, floors);
        let theta0 = sets.fit(&cols, &weights).unwrap_or_else(|| DVector::zeros(cols.len()));
        let mse0 = Sets::mse(&sets.held, sets.n_held, &cols, &theta0);
        let j0 = score(&mse0, &weights);
        let fit_w = weighted(&sets.fit, &weights);
        let bic0 = bic(sse(&fit_w, &cols, &theta0), sets.n_fit * 6.0, cols.len());

        let mut scored: Vec<(Scored, Vec<usize>, DVector<f64>)> = Vec::new();
        for g in 0..candidates.len() {
            if chosen.contains(&g) {
                continue;
            }
            let mut trial = chosen.clone();
            trial.push(g);
            let tcols = columns_of(candidates, &trial);
            let Some(theta) = sets.fit(&tcols, &weights) else { continue };
            let mse = Sets::mse(&sets.held, sets.n_held, &tcols, &theta);
            let gain = (0..6).map(|c| 1.0 - (mse[c] / mse0[c].max(1e-300)).sqrt()).fold(f64::MIN, f64::max);
            let ratio = score(&mse, &weights) / j0.max(1e-300);
            scored.push((
                Scored { group: g, score_ratio: ratio, best_channel_gain: gain, verdict: String::new() },
                tcols,
                theta,
            ));
        }
        scored.sort_by(|a, b| a.0.score_ratio.total_cmp(&b.0.score_ratio));
        // Ties (a candidate that explains nearly as much) go to the more plausible one.
        if let Some(best) = scored.first().map(|s| s.0.score_ratio) {
            let improvement = 1.0 - best;
            let tied = scored.iter().take_while(|s| 1.0 - s.0.score_ratio >= TIE_SHARE * improvement).count();
            if improvement > 0.0 && tied > 1 {
                scored[..tied].sort_by_key(|s| candidates[s.0.group].prior);
            }
        }

        let mut step = Step::default();
        for (entry, tcols, theta) in scored.iter_mut() {
            if step.added.is_some() {
                entry.verdict = "not tried (a better candidate was added)".into();
                continue;
            }
            let g = entry.group;
            let own: Vec<usize> = (tcols.len() - candidates[g].cols.len()..tcols.len()).collect();
            let own_theta: Vec<f64> = own.iter().map(|&i| theta[i]).collect();
            let own_cols: Vec<usize> = own.iter().map(|&i| tcols[i]).collect();
            let own_vec = DVector::from_column_slice(&own_theta);
            let visible = (0..6).any(|c| {
                (contribution(&sets.held[c], &own_cols, &own_vec) / sets.n_held).sqrt() >= floors.resolution[c]
            });
            let bic1 = bic(sse(&fit_w, tcols, theta), sets.n_fit * 6.0, tcols.len());
            entry.verdict = if entry.score_ratio >= 1.0 {
                "the weighted held-out score does not fall".into()
            } else if entry.best_channel_gain < MIN_GAIN {
                format!(
                    "held-out RMSE falls by {:.1} % at best (< {:.0} %)",
                    100.0 * entry.best_channel_gain.max(0.0),
                    100.0 * MIN_GAIN
                )
            } else if bic1 >= bic0 {
                "BIC does not fall".into()
            } else if !visible {
                "contribution below the resolution floor".into()
            } else if !physical(g, &own_theta) {
                "fitted value not physical".into()
            } else {
                let draws = design.bootstrap(tcols, &weights, BOOTSTRAP_RESAMPLES);
                let excludes_zero = own.iter().any(|&i| {
                    let (lo, hi) = percentile_interval(&draws, i);
                    lo > 0.0 || hi < 0.0
                });
                if excludes_zero {
                    step.added = Some(g);
                    "added".into()
                } else {
                    "95 % bootstrap interval includes zero".into()
                }
            };
        }
        step.candidates = scored.into_iter().map(|s| s.0).collect();
        let Some(added) = step.added else {
            steps.push(step);
            break;
        };
        chosen.push(added);

        // Backward check: can an earlier group go now?
        let all = columns_of(candidates, &chosen);
        if let Some(theta) = sets.fit(&all, &weights) {
            let mse_all = Sets::mse(&sets.held, sets.n_held, &all, &theta);
            let mut best_drop: Option<(usize, f64)> = None;
            for &h in chosen.iter().filter(|&&h| h != added) {
                let rest: Vec<usize> = chosen.iter().copied().filter(|&g| g != h).collect();
                let rcols = columns_of(candidates, &rest);
                let Some(rtheta) = sets.fit(&rcols, &weights) else { continue };
                let mse = Sets::mse(&sets.held, sets.n_held, &rcols, &rtheta);
                let loss = (0..6).map(|c| (mse[c] / mse_all[c].max(1e-300)).sqrt() - 1.0).fold(f64::MIN, f64::max);
                if loss < DROP_LOSS && best_drop.is_none_or(|(_, l)| loss < l) {
                    best_drop = Some((h, loss));
                }
            }
            if let Some((h, _)) = best_drop {
                chosen.retain(|&g| g != h);
                step.dropped = Some(h);
            }
        }
        steps.push(step);
    }
    Selection { chosen, steps, weights }
}

/// The coefficients of the chosen groups fitted together with `weights`, group by group.
pub fn coefficients(design: &Design, candidates: &[Candidate], chosen: &[usize], weights: &[f64; 6]) -> Vec<Vec<f64>> {
    let cols = columns_of(candidates, chosen);
    let theta =
        solve(&weighted(&design.channel_grams(false), weights), &cols).unwrap_or_else(|| DVector::zeros(cols.len()));
    let mut k = 0;
    chosen
        .iter()
        .map(|&g| {
            let n = candidates[g].cols.len();
            let v = theta.as_slice()[k..k + n].to_vec();
            k += n;
            v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sysid::regress::{Split, BLOCKS};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// 2400 rows in 12 blocks of 20-row chunks; three candidate columns on channels 0, 1 and 3.
    fn problem(signal: f64) -> (Design, Vec<Candidate>) {
        let n = 2400;
        let split = Split {
            block: (0..n).map(|k| k * BLOCKS / n).collect(),
            chunk: (0..n).map(|k| k / 20).collect(),
            chunk_block: (0..n / 20).map(|c| c * 20 * BLOCKS / n).collect(),
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, 0.1).unwrap();
        let x = |j: usize, k: usize| -> [f64; 6] {
            let t = k as f64 * 0.01;
            let mut c = [0.0; 6];
            match j {
                0 => c[0] = (1.3 * t).sin(),
                1 => c[1] = (0.7 * t).cos(),
                _ => c[3] = (2.1 * t).sin() * (0.3 * t).cos(),
            }
            c
        };
        let columns: Vec<Vec<[f64; 6]>> = (0..3).map(|j| (0..n).map(|k| x(j, k)).collect()).collect();
        let target: Vec<[f64; 6]> =
            (0..n).map(|k| std::array::from_fn(|c| signal * columns[0][k][c] + noise.sample(&mut rng))).collect();
        let refs: Vec<&[[f64; 6]]> = columns.iter().map(|c| c.as_slice()).collect();
        let design = Design::new(&split, &refs, &target);
        let candidates = (0..3).map(|j| Candidate { name: format!("x{j}"), cols: vec![j], prior: 0 }).collect();
        (design, candidates)
    }

    fn floors() -> Floors {
        Floors { weight: [1e-9; 6], resolution: [1e-6; 6] }
    }

    #[test]
    fn the_one_real_column_is_chosen_and_fitted() {
        let (design, candidates) = problem(2.0);
        let selection = stepwise(&design, &candidates, &floors(), &|_, _| true);
        assert_eq!(selection.chosen, vec![0]);
        let theta = coefficients(&design, &candidates, &selection.chosen, &selection.weights);
        assert!((theta[0][0] - 2.0).abs() < 0.02, "{theta:?}");
    }

    #[test]
    fn noise_alone_adds_nothing() {
        let (design, candidates) = problem(0.0);
        let selection = stepwise(&design, &candidates, &floors(), &|_, _| true);
        assert!(selection.chosen.is_empty(), "{:?}", selection.steps);
    }

    #[test]
    fn an_unphysical_fit_is_refused() {
        let (design, candidates) = problem(2.0);
        let selection = stepwise(&design, &candidates, &floors(), &|g, theta| g != 0 || theta[0] < 0.0);
        assert!(selection.chosen.is_empty());
        assert!(selection.steps[0].candidates.iter().any(|c| c.verdict.contains("not physical")));
    }
}
