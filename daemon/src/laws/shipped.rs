//! The gains suspd ships: `daemon/gains/LAW.toml`, each written by `hil tune --law LAW --set
//! train` and copied in unchanged, compiled into the binary. A law without a file runs its
//! untuned values ([`LawConfig::untuned`]).
//!
//! Every `[laws]` table suspd or `hil` reads is laid over these: a key a file leaves out
//! keeps its shipped value, at any depth.

use std::sync::OnceLock;

use super::config::LawConfig;

/// The shipped tuning files: the law each tunes and its text.
pub const FILES: [(&str, &str); 7] = [
    ("semi-active", include_str!("../../gains/semi-active.toml")),
    ("skyhook", include_str!("../../gains/skyhook.toml")),
    ("pid", include_str!("../../gains/pid.toml")),
    ("smc-tanh", include_str!("../../gains/smc-tanh.toml")),
    ("lqr", include_str!("../../gains/lqr.toml")),
    ("anfsmc", include_str!("../../gains/anfsmc.toml")),
    ("anfsmc-eq", include_str!("../../gains/anfsmc-eq.toml")),
];

/// A `[laws]` table that does not describe the laws.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct OverlayError(pub String);

/// Lays `table` (the `[laws]` tables, as a TOML table) over `base`: a value `table` gives
/// replaces `base`'s, tables merge key by key. Unknown keys and wrong types are errors.
pub fn overlay(base: &LawConfig, table: toml::Table) -> Result<LawConfig, OverlayError> {
    let mut merged = toml::Table::try_from(base).map_err(|e| OverlayError(e.to_string()))?;
    merge(&mut merged, table);
    merged
        .try_into()
        .map_err(|e: toml::de::Error| OverlayError(e.message().to_string()))
}

fn merge(into: &mut toml::Table, from: toml::Table) {
    for (key, value) in from {
        match (into.get_mut(&key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(value)) => merge(inner, value),
            (_, value) => {
                into.insert(key, value);
            }
        }
    }
}

/// The untuned values with every shipped file laid over them, in [`FILES`] order.
pub fn build() -> Result<LawConfig, OverlayError> {
    let mut config = LawConfig::untuned();
    for (law, text) in FILES {
        let table: toml::Table = toml::from_str(text)
            .map_err(|e| OverlayError(format!("daemon/gains/{law}.toml: {}", e.message())))?;
        config = overlay(&config, table)
            .map_err(|e| OverlayError(format!("daemon/gains/{law}.toml: {e}")))?;
    }
    Ok(config)
}

/// The shipped gains, built once.
pub fn shipped() -> &'static LawConfig {
    static SHIPPED: OnceLock<LawConfig> = OnceLock::new();
    // The files are compiled in and `shipped_gains` in the tests builds them, so a failure
    // here is a build that never passed its tests.
    SHIPPED.get_or_init(|| build().expect("daemon/gains/*.toml are valid [laws] tables"))
}

/// The shipped tuning file whose gains `law` runs, when there is one: a fixed variant runs
/// its adaptive law's gains, and both boundary layers of the sliding mode share one table.
pub fn tuned_by(law: super::LawName) -> Option<&'static str> {
    use super::LawName;
    let tuned = match law {
        LawName::AnfsmcFixed => LawName::Anfsmc,
        LawName::AnfsmcEqFixed => LawName::AnfsmcEq,
        LawName::SmcSat => LawName::SmcTanh,
        other => other,
    };
    FILES
        .iter()
        .map(|(name, _)| *name)
        .find(|name| *name == tuned.as_str())
}
