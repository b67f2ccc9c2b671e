//! `hil validation`, `hil pareto` and `hil adaptation` on short drives: every row there, the
//! counts against the paper recomputed here, the best trade-off the rule says.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use hil::tune::sets::{CarChange, Case};
use hil::validation::{paper_goal, LAWS};
use suspd::config::Measurements;
use suspd::laws::{LawConfig, LawName};

fn short(road: &str, seed: u64, duration: f64, car: CarChange) -> Case {
    Case {
        road: road.into(),
        speed: 20.0,
        seed,
        duration,
        car,
    }
}

#[test]
fn the_validation_table_has_every_law_on_every_case_and_counts_the_papers_figures() {
    let cases = [
        short("paper-bumps", 1, 6.0, CarChange::Nominal),
        short("iso8608:C", 101, 4.0, CarChange::Springs(0.7)),
    ];
    let rows = hil::validation::table(
        &cases,
        &LawConfig::default(),
        &Default::default(),
        Measurements::Sensor,
    )
    .unwrap();
    assert_eq!(rows.len(), cases.len() * LAWS.len());
    let goal = paper_goal();
    for case in &cases {
        for law in LAWS {
            let row = rows
                .iter()
                .find(|r| r.case == case.label() && r.law == law.as_str())
                .unwrap_or_else(|| panic!("{law} on {}", case.label()));
            let met = (0..8).filter(|&i| row.reductions[i] >= goal[i]).count();
            assert_eq!(row.paper_figures_met, met, "{law}");
            assert!(
                row.tyre_load_change.is_finite() && row.travel_peak > 0.0,
                "{row:?}"
            );
        }
    }
    let md = hil::validation::markdown(&rows, Measurements::Sensor);
    assert_eq!(md.matches("\n| paper-bumps").count(), LAWS.len(), "{md}");
}

#[test]
fn the_pareto_front_holds_every_law_and_the_sweep_and_picks_by_the_rule() {
    let roads = [
        short("paper-bumps", 1, 6.0, CarChange::Nominal),
        short("iso8608:C", 101, 4.0, CarChange::Nominal),
    ];
    let front = hil::pareto::front(&roads, &LawConfig::default(), Measurements::State).unwrap();
    let sweep = hil::pareto::TYRE_FACTORS.len() * hil::pareto::ACCELERATION_FACTORS.len() - 1;
    assert_eq!(front.candidates.len(), LawName::ALL.len() - 1 + sweep);
    for c in &front.candidates {
        assert_eq!(c.roads.len(), 2);
        assert_eq!(
            c.road_holding_met,
            c.roads
                .iter()
                .all(|p| p.tyre_load <= hil::pareto::TYRE_GOAL),
            "{}",
            c.name
        );
    }
    match front.best() {
        Some(best) => {
            assert!(best.road_holding_met);
            for c in front.candidates.iter().filter(|c| c.road_holding_met) {
                assert!(c.paper_figures_met <= best.paper_figures_met, "{}", c.name);
            }
        }
        None => assert!(front.candidates.iter().all(|c| !c.road_holding_met)),
    }
    let svg = front.svg();
    assert!(svg.contains("<svg") && svg.contains("skyhook") && svg.contains("goal"));
    assert!(front.markdown().contains("Best trade-off") || front.best().is_none());
}

#[test]
fn the_adaptation_study_pairs_each_law_with_its_fixed_twin_at_every_factor() {
    let cases = [short("paper-bumps", 1, 6.0, CarChange::Nominal)];
    let scales = [0.5, 2.0];
    let study = hil::adaptation::study(
        &cases,
        &scales,
        &LawConfig::default(),
        Measurements::State,
        |_, _| {},
    )
    .unwrap();
    assert_eq!(study.rows.len(), 2 * (1 + scales.len()));
    for (adaptive, fixed) in hil::adaptation::PAIRS {
        assert_eq!(
            study
                .rows
                .iter()
                .filter(|r| r.law == fixed.as_str())
                .count(),
            1
        );
        let at: Vec<f64> = study
            .rows
            .iter()
            .filter(|r| r.law == adaptive.as_str())
            .map(|r| r.rate_factor)
            .collect();
        assert_eq!(at, scales);
    }
    // The scaled rates reach the law: at another factor the run differs.
    let a = &study.rows[1];
    let b = &study.rows[2];
    assert_ne!(a.ratios, b.ratios, "{a:?} {b:?}");
    assert!(study.markdown().contains("anfsmc against anfsmc-fixed"));
}
