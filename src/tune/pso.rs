//! Particle Swarm Optimisation exactly as the paper's eq. 50:
//!
//! `v_k = ξ·(ω·v_{k−1} + c1·rand·(pbest − x_{k−1})) + c2·rand·(gbest − x_{k−1})`, `x_k = x_{k−1} + v_k`
//!
//! with c1 = c2 = 1.8, ξ = 0.73, ω = 1.2 (the paper's weights; note that, as printed, ξ multiplies
//! the inertia and the cognitive term but not the social one). `rand` is a fresh uniform [0, 1)
//! number per particle, dimension and term. Velocities are clamped to ±(box width) and positions
//! to the search box. Costs of one iteration are evaluated in parallel (rayon); the random numbers
//! are drawn in a fixed order from one seeded ChaCha generator, so the result depends on the seed
//! only, not on the thread count.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// The swarm's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsoOptions {
    pub particles: usize,
    pub iterations: usize,
    pub c1: f64,
    pub c2: f64,
    /// ξ (constriction).
    pub xi: f64,
    /// ω (inertia).
    pub w: f64,
}

impl PsoOptions {
    /// The paper's weights with the given swarm size and iteration count.
    pub fn paper(particles: usize, iterations: usize) -> Self {
        PsoOptions { particles, iterations, c1: 1.8, c2: 1.8, xi: 0.73, w: 1.2 }
    }
}

/// Lower and upper bounds per dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchBox {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl SearchBox {
    pub fn dims(&self) -> usize {
        self.lo.len()
    }

    fn clamp(&self, k: usize, x: f64) -> f64 {
        x.clamp(self.lo[k], self.hi[k])
    }
}

/// The best point found and how the best cost fell.
#[derive(Debug, Clone, PartialEq)]
pub struct PsoResult {
    pub best: Vec<f64>,
    pub best_cost: f64,
    /// The global best cost after the initial swarm (entry 0) and after each iteration.
    pub history: Vec<f64>,
    pub evaluations: usize,
}

/// A cost that is NaN counts as infinitely bad.
fn sanitize(cost: f64) -> f64 {
    if cost.is_nan() {
        f64::INFINITY
    } else {
        cost
    }
}

/// Minimises `cost` over `search_box`. `seeds` are starting points for the first particles (e.g.
/// the current gains, so the result is never worse than them); the rest start uniformly in the box.
/// `on_iteration` is called after each iteration with (iteration, best cost).
pub fn minimize(
    cost: impl Fn(&[f64]) -> f64 + Sync,
    search_box: &SearchBox,
    options: &PsoOptions,
    seeds: &[Vec<f64>],
    seed: u64,
    mut on_iteration: impl FnMut(usize, f64),
) -> PsoResult {
    let dims = search_box.dims();
    let n = options.particles.max(1);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let width: Vec<f64> = (0..dims).map(|k| search_box.hi[k] - search_box.lo[k]).collect();
    let mut x: Vec<Vec<f64>> = (0..n)
        .map(|i| match seeds.get(i) {
            Some(s) => (0..dims).map(|k| search_box.clamp(k, s[k])).collect(),
            None => (0..dims).map(|k| search_box.lo[k] + rng.gen::<f64>() * width[k]).collect(),
        })
        .collect();
    let mut v: Vec<Vec<f64>> =
        (0..n).map(|_| (0..dims).map(|k| (rng.gen::<f64>() * 2.0 - 1.0) * 0.1 * width[k]).collect()).collect();
    let evaluate = |x: &[Vec<f64>]| -> Vec<f64> { x.par_iter().map(|p| sanitize(cost(p))).collect() };

    let mut costs = evaluate(&x);
    let mut pbest = x.clone();
    let mut pbest_cost = costs.clone();
    let mut g = 0;
    for i in 1..n {
        if pbest_cost[i] < pbest_cost[g] {
            g = i;
        }
    }
    let mut gbest = pbest[g].clone();
    let mut gbest_cost = pbest_cost[g];
    let mut history = vec![gbest_cost];
    let mut evaluations = n;

    for iteration in 0..options.iterations {
        for i in 0..n {
            for k in 0..dims {
                let (r1, r2): (f64, f64) = (rng.gen(), rng.gen());
                let vk = options.xi * (options.w * v[i][k] + options.c1 * r1 * (pbest[i][k] - x[i][k]))
                    + options.c2 * r2 * (gbest[k] - x[i][k]);
                v[i][k] = vk.clamp(-width[k], width[k]);
                x[i][k] = search_box.clamp(k, x[i][k] + v[i][k]);
            }
        }
        costs = evaluate(&x);
        evaluations += n;
        for i in 0..n {
            if costs[i] < pbest_cost[i] {
                pbest_cost[i] = costs[i];
                pbest[i].clone_from(&x[i]);
                if costs[i] < gbest_cost {
                    gbest_cost = costs[i];
                    gbest.clone_from(&x[i]);
                }
            }
        }
        history.push(gbest_cost);
        on_iteration(iteration + 1, gbest_cost);
    }
    PsoResult { best: gbest, best_cost: gbest_cost, history, evaluations }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| (v - 0.5) * (v - 0.5)).sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2)
    }

    fn square_box(dims: usize, half: f64) -> SearchBox {
        SearchBox { lo: vec![-half; dims], hi: vec![half; dims] }
    }

    #[test]
    fn finds_the_sphere_minimum() {
        // The paper's weights keep the swarm exploring (ξω = 0.88 with c1ξ + c2 = 3.1 lies outside
        // PSO's second-order stability region), so it closes in slowly: tolerances say so.
        let result = minimize(sphere, &square_box(2, 5.0), &PsoOptions::paper(30, 200), &[], 11, |_, _| {});
        assert!(result.best_cost < 1e-4, "{result:?}");
        for x in &result.best {
            assert!((x - 0.5).abs() < 1e-2, "{result:?}");
        }
    }

    #[test]
    fn finds_the_rosenbrock_minimum_in_2d() {
        let result = minimize(rosenbrock, &square_box(2, 2.0), &PsoOptions::paper(30, 200), &[], 5, |_, _| {});
        assert!((result.best[0] - 1.0).abs() < 1e-2 && (result.best[1] - 1.0).abs() < 2e-2, "{result:?}");
        assert!(result.best_cost < 1e-4, "{result:?}");
    }

    #[test]
    fn same_seed_same_result_other_seed_other_path() {
        let run = |seed| minimize(rosenbrock, &square_box(2, 2.0), &PsoOptions::paper(10, 20), &[], seed, |_, _| {});
        let (a, b, c) = (run(3), run(3), run(4));
        assert_eq!(a, b);
        assert_ne!(a.history, c.history);
    }

    #[test]
    fn history_never_rises_and_seeds_bound_the_result() {
        let start = vec![vec![0.5, 0.5, 0.5, 0.5]];
        let result = minimize(sphere, &square_box(4, 5.0), &PsoOptions::paper(5, 3), &start, 1, |_, _| {});
        assert_eq!(result.history[0], 0.0, "the seed particle is the optimum");
        assert!(result.history.windows(2).all(|w| w[1] <= w[0]));
        assert_eq!(result.evaluations, 5 * 4);
    }

    #[test]
    fn positions_stay_in_the_box() {
        let result = minimize(|x| -x[0] - x[1], &square_box(2, 1.0), &PsoOptions::paper(8, 30), &[], 2, |_, _| {});
        assert_eq!(result.best, vec![1.0, 1.0], "the corner of the box");
    }
}
