//! What suspd's observer made of a sensor fault injected from a known step: flagged (counted
//! as `SensorFlagged`) and, since on the default car no sensor can be left out, the estimate
//! log's first unobservable row within 50 steps (100 ms at 500 Hz).

use std::path::Path;

/// The estimate log's (step, status) rows from `first_step` on.
pub fn estimate_statuses(dir: &Path, first_step: u64) -> Vec<(u64, String)> {
    let mut reader = csv::Reader::from_path(dir.join("estimates.csv")).unwrap();
    let headers = reader.headers().unwrap().clone();
    let column = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let (step, status) = (column("step"), column("status"));
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[step].parse().unwrap(), r[status].to_string())
        })
        .filter(|(k, _)| *k >= first_step)
        .collect()
}

/// `fault`, injected from `fault_step` of the run in `out` whose report is `report`, was
/// flagged within 50 steps.
pub fn assert_flagged_within_50_steps(
    report: &serde_json::Value,
    out: &Path,
    fault: &str,
    fault_step: u64,
) {
    let flagged = report["faults"]["rejected_by_kind"]["SensorFlagged"]
        .as_u64()
        .unwrap_or(0);
    let first = estimate_statuses(out, 1)
        .iter()
        .find(|(_, status)| status == "unobservable")
        .map(|(k, _)| *k);
    eprintln!("{fault}: {flagged} flags, first unobservable estimate at step {first:?}");
    assert!(flagged >= 1, "{fault}: not flagged: {}", report["faults"]);
    let first = first.unwrap_or(u64::MAX);
    assert!(
        (fault_step..=fault_step + 50).contains(&first),
        "{fault}: first unobservable estimate at step {first}, the fault from {fault_step}"
    );
}
