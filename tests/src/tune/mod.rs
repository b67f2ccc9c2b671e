//! `hil tune`: the one way shipped gains are made. A law's gains are searched on a training
//! set of roads and cars ([`sets`]) against an objective of comfort with road holding and
//! rattle space as constraints ([`objective`]), by independent seeded starts of a local
//! search ([`search`]) that run in parallel on every core and split into shards a batch
//! scheduler can spread over machines; [`merge`] joins the shards.
//!
//! Output: `DIR/LAW.toml`, the law's `[laws]` table (`hil compare --laws`, suspd's config),
//! and `DIR/LAW.json`, the record: set, seed, budget, every start's best and its figures per
//! case. A shard writes `DIR/LAW.shard-K-of-N.json` instead.

pub mod finite;
pub mod law_name;
pub mod objective;
pub mod search;
pub mod sets;
pub mod space;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use suspd::config::Measurements;
use suspd::laws::{LawConfig, LawName};

use search::StartResult;
use sets::TuningSet;
use space::Space;

/// One slice of a tuning's starts: K of N, counted from 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s:?}: expected K/N with 1 <= K <= N, as 2/8");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = k.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// What to tune and how hard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneSpec {
    /// The law.
    #[serde(with = "law_name")]
    pub law: LawName,
    /// Candidates scored in all (each one run of the law on every case of the set).
    pub budget: usize,
    /// Independent starts the budget is split over.
    pub starts: usize,
    /// The set.
    pub set: TuningSet,
    /// The seed of the starts' random streams.
    pub seed: u64,
    /// What the laws read: the car's sensors through the observer, or its true state.
    pub measurements: Measurements,
}

impl TuneSpec {
    /// The starts a budget gets by default: one per 100 candidates, at least one.
    pub fn default_starts(budget: usize) -> usize {
        (budget / 100).max(1)
    }
}

/// A tuning's record (`LAW.json`, or a shard's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneRecord {
    /// What was asked.
    pub spec: TuneSpec,
    /// The slice this record holds; none for a whole tuning or a merge.
    pub shard: Option<Shard>,
    /// The objective, in words.
    pub objective: String,
    /// The cases, as labelled in the figures.
    pub cases: Vec<String>,
    /// The starts this record holds, in index order.
    pub starts: Vec<StartResult>,
    /// The best start's gains, by name (absent when no candidate could be scored).
    pub best: Option<Best>,
}

/// The winning gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// The start that found them.
    pub start: usize,
    /// Their objective.
    pub objective: f64,
    /// Each tuned gain.
    pub gains: Vec<(String, f64)>,
}

/// A tuning that cannot run or whose output cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// Bad arguments.
    #[error("{0}")]
    Usage(String),
    /// The reference runs failed.
    #[error("the passive reference runs failed: {0}")]
    Reference(String),
    /// A file.
    #[error("{path}: {what}")]
    File {
        /// Which.
        path: PathBuf,
        /// What went wrong.
        what: String,
    },
}

const OBJECTIVE: &str = "mean over the cases of: the mean of the eight Table I figures over passive's (RMS displacement and acceleration of seat, heave, pitch and roll); plus 10 × the relative excess of each of those eight over passive's, of peak travel over 0.14 m and of dynamic tyre load over 1.05 × passive; plus 10 for a failsafe or an adapted parameter out of bounds; infinite when the run cannot be made";

fn space_of(law: LawName) -> Result<Space, TuneError> {
    Space::of(law).ok_or_else(|| TuneError::Usage(format!("{law} has no gains to tune")))
}

/// Runs a tuning, or the slice `shard` of it; `progress(done, total, best)` hears each
/// scored candidate.
pub fn tune(
    spec: &TuneSpec,
    shard: Option<Shard>,
    progress: impl Fn(usize, usize, f64) + Sync,
) -> Result<TuneRecord, TuneError> {
    let space = space_of(spec.law)?;
    if spec.budget == 0 || spec.starts == 0 || spec.starts > spec.budget {
        return Err(TuneError::Usage(format!(
            "--budget {} and --starts {}: both at least 1, no more starts than candidates",
            spec.budget, spec.starts
        )));
    }
    let mine: Vec<usize> = (0..spec.starts)
        .filter(|s| shard.is_none_or(|k| s % k.count == k.index - 1))
        .collect();
    if mine.is_empty() {
        return Err(TuneError::Usage(format!(
            "shard {:?} holds none of the {} starts: use at most {} shards",
            shard, spec.starts, spec.starts
        )));
    }
    let cases = spec.set.cases();
    let references =
        objective::references(&cases, spec.measurements).map_err(TuneError::Reference)?;
    let base = LawConfig::untuned();
    let total: usize = mine
        .iter()
        .map(|&s| search::share(spec.budget, spec.starts, s))
        .sum();
    let done = AtomicUsize::new(0);
    let best_so_far = Mutex::new(f64::INFINITY);
    let scored = |objective: f64| {
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        let best = match best_so_far.lock() {
            Ok(mut b) => {
                *b = b.min(objective);
                *b
            }
            Err(_) => objective,
        };
        progress(n, total, best);
    };
    let starts: Vec<StartResult> = mine
        .par_iter()
        .map(|&s| {
            search::run_start(
                s,
                search::share(spec.budget, spec.starts, s),
                spec.seed,
                &space,
                &base,
                &references,
                &scored,
            )
        })
        .collect();
    Ok(record(spec, shard, &space, &cases, starts))
}

fn record(
    spec: &TuneSpec,
    shard: Option<Shard>,
    space: &Space,
    cases: &[sets::Case],
    mut starts: Vec<StartResult>,
) -> TuneRecord {
    starts.sort_by_key(|s| s.start);
    let base = LawConfig::untuned();
    let best = search::best(&starts)
        .filter(|b| b.objective.is_finite())
        .map(|b| Best {
            start: b.start,
            objective: b.objective,
            gains: space.values(&space.config(&base, &b.unit)),
        });
    TuneRecord {
        spec: spec.clone(),
        shard,
        objective: OBJECTIVE.into(),
        cases: cases.iter().map(sets::Case::label).collect(),
        starts,
        best,
    }
}

/// Joins shard records of one tuning: every shard 1..=N once, the same spec.
pub fn merge(shards: &[TuneRecord]) -> Result<TuneRecord, TuneError> {
    let first = shards
        .first()
        .ok_or_else(|| TuneError::Usage("no shard records to merge".into()))?;
    let count = match first.shard {
        Some(s) => s.count,
        None => return Err(TuneError::Usage("a whole tuning is not a shard".into())),
    };
    let mut seen = vec![false; count];
    for r in shards {
        if r.spec != first.spec {
            return Err(TuneError::Usage(format!(
                "shards of different tunings: {:?} and {:?}",
                first.spec, r.spec
            )));
        }
        match r.shard {
            Some(s) if s.count == count && !seen[s.index - 1] => seen[s.index - 1] = true,
            other => {
                return Err(TuneError::Usage(format!(
                    "shard {other:?} does not belong with {count} shards, or came twice"
                )))
            }
        }
    }
    if let Some(missing) = seen.iter().position(|s| !s) {
        return Err(TuneError::Usage(format!(
            "shard {}/{count} is missing",
            missing + 1
        )));
    }
    let space = space_of(first.spec.law)?;
    let cases = first.spec.set.cases();
    let starts = shards.iter().flat_map(|r| r.starts.clone()).collect();
    Ok(record(&first.spec, None, &space, &cases, starts))
}

/// The `[laws]` table of the best gains, as `--laws` reads it (other laws keep their
/// defaults).
pub fn laws_toml(record: &TuneRecord) -> Result<String, TuneError> {
    let space = space_of(record.spec.law)?;
    let best = search::best(&record.starts)
        .filter(|b| b.objective.is_finite())
        .ok_or_else(|| {
            TuneError::Usage(format!(
                "no candidate of {} could be scored: nothing to write",
                record.spec.law
            ))
        })?;
    let config = space.config(&LawConfig::untuned(), &best.unit);
    let toml_error = |e: String| TuneError::File {
        path: PathBuf::from(format!("{}.toml", record.spec.law)),
        what: e,
    };
    let mut all = toml::Table::try_from(&config).map_err(|e| toml_error(e.to_string()))?;
    let mut one = toml::Table::new();
    if let Some(table) = all.remove(space.table) {
        one.insert(space.table.to_string(), table);
    }
    let body = toml::to_string(&one).map_err(|e| toml_error(e.to_string()))?;
    Ok(format!(
        "# {} gains from `hil tune --law {} --set {} --budget {} --starts {} --seed {}`,\n# objective {:.6} on {} cases ({} measurements).\n{body}",
        record.spec.law,
        record.spec.law,
        record.spec.set.as_str(),
        record.spec.budget,
        record.spec.starts,
        record.spec.seed,
        best.objective,
        record.cases.len(),
        record.spec.measurements.as_str(),
    ))
}

/// The file a record goes to in `dir`.
pub fn record_path(dir: &Path, law: LawName, shard: Option<Shard>) -> PathBuf {
    match shard {
        Some(s) => dir.join(format!("{law}.shard-{}-of-{}.json", s.index, s.count)),
        None => dir.join(format!("{law}.json")),
    }
}

fn write(path: &Path, text: &str) -> Result<(), TuneError> {
    std::fs::write(path, text).map_err(|e| TuneError::File {
        path: path.to_path_buf(),
        what: e.to_string(),
    })
}

/// Writes a record (and, for a whole tuning, its `LAW.toml`) into `dir`; returns the paths.
pub fn write_record(dir: &Path, record: &TuneRecord) -> Result<Vec<PathBuf>, TuneError> {
    std::fs::create_dir_all(dir).map_err(|e| TuneError::File {
        path: dir.to_path_buf(),
        what: e.to_string(),
    })?;
    let json_path = record_path(dir, record.spec.law, record.shard);
    let json = serde_json::to_string_pretty(record).map_err(|e| TuneError::File {
        path: json_path.clone(),
        what: e.to_string(),
    })?;
    write(&json_path, &(json + "\n"))?;
    let mut written = vec![json_path];
    if record.shard.is_none() {
        let toml_path = dir.join(format!("{}.toml", record.spec.law));
        write(&toml_path, &laws_toml(record)?)?;
        written.push(toml_path);
    }
    Ok(written)
}

/// Reads every shard record in `dirs` (`*.shard-K-of-N.json`).
pub fn read_shards(dirs: &[PathBuf]) -> Result<Vec<TuneRecord>, TuneError> {
    let mut records = Vec::new();
    for dir in dirs {
        let entries = std::fs::read_dir(dir).map_err(|e| TuneError::File {
            path: dir.clone(),
            what: e.to_string(),
        })?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.contains(".shard-") && n.ends_with(".json"))
            })
            .collect();
        paths.sort();
        for path in paths {
            let text = std::fs::read_to_string(&path).map_err(|e| TuneError::File {
                path: path.clone(),
                what: e.to_string(),
            })?;
            let record: TuneRecord = serde_json::from_str(&text).map_err(|e| TuneError::File {
                path: path.clone(),
                what: format!("not a shard record: {e}"),
            })?;
            records.push(record);
        }
    }
    if records.is_empty() {
        return Err(TuneError::Usage(format!(
            "no *.shard-K-of-N.json in {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok(records)
}
