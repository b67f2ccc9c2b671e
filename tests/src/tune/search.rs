//! The search: independent starts, each a (1+1) evolution strategy in the unit cube of the
//! law's gains (a Gaussian step from the best point so far, kept when it scores no worse;
//! the step grows by 1.5 on success and shrinks by 1.5^¼ on failure, the one-fifth rule).
//! Start 0 begins at the centre of the cube, every other at a seeded random point. A start
//! depends only on the seed, its index and its share of the budget, so starts run in any
//! order, on any machine, and shards of them merge into exactly the unsharded result.

use rand_distr::{Distribution, Open01, StandardNormal};
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use suspd::laws::LawConfig;

use super::objective::{evaluate, CaseScore, Reference};
use super::space::Space;

const FIRST_STEP: f64 = 0.2;
const STEP_RANGE: (f64, f64) = (1e-3, 0.5);

/// What one start found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartResult {
    /// Its index.
    pub start: usize,
    /// Candidates it scored.
    pub evaluations: usize,
    /// Its best objective (null in JSON when no candidate could be scored).
    #[serde(with = "super::finite")]
    pub objective: f64,
    /// Where, in the unit cube.
    pub unit: Vec<f64>,
    /// The best candidate's figures per case.
    pub cases: Vec<CaseScore>,
    /// (evaluation, objective) at each improvement.
    pub improvements: Vec<(usize, f64)>,
}

/// Folds `v` back into [0, 1] by reflection at the faces.
fn reflect(v: f64) -> f64 {
    let v = v.rem_euclid(2.0);
    if v > 1.0 {
        2.0 - v
    } else {
        v
    }
}

/// The random stream of one start.
fn stream(seed: u64, start: usize) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed ^ (start as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Runs start `start` for `evaluations` candidates; `scored` hears each candidate's objective.
pub fn run_start(
    start: usize,
    evaluations: usize,
    seed: u64,
    space: &Space,
    base: &LawConfig,
    references: &[Reference],
    scored: &(dyn Fn(f64) + Sync),
) -> StartResult {
    let mut rng = stream(seed, start);
    let dims = space.dims.len();
    let mut x: Vec<f64> = if start == 0 {
        vec![0.5; dims]
    } else {
        (0..dims).map(|_| Open01.sample(&mut rng)).collect()
    };
    let (mut fx, mut cases) = evaluate(space.law, &space.config(base, &x), references);
    scored(fx);
    let mut improvements = vec![(0, fx)];
    let mut step = FIRST_STEP;
    for k in 1..evaluations.max(1) {
        let y: Vec<f64> = x
            .iter()
            .map(|&xi| {
                let z: f64 = StandardNormal.sample(&mut rng);
                reflect(xi + step * z)
            })
            .collect();
        let (fy, cy) = evaluate(space.law, &space.config(base, &y), references);
        scored(fy);
        if fy <= fx {
            if fy < fx {
                improvements.push((k, fy));
            }
            (x, fx, cases) = (y, fy, cy);
            step *= 1.5;
        } else {
            step /= 1.5f64.powf(0.25);
        }
        step = step.clamp(STEP_RANGE.0, STEP_RANGE.1);
    }
    StartResult {
        start,
        evaluations: evaluations.max(1),
        objective: fx,
        unit: x,
        cases,
        improvements: improvements
            .into_iter()
            .filter(|(_, f)| f.is_finite())
            .collect(),
    }
}

/// The best of a set of starts: lowest objective, the lowest start index on a tie.
pub fn best(starts: &[StartResult]) -> Option<&StartResult> {
    starts.iter().min_by(|a, b| {
        a.objective
            .total_cmp(&b.objective)
            .then(a.start.cmp(&b.start))
    })
}

/// How `budget` candidates split over `starts` starts: the first `budget % starts` get one
/// more.
pub fn share(budget: usize, starts: usize, start: usize) -> usize {
    let starts = starts.max(1);
    budget / starts + usize::from(start < budget % starts)
}
