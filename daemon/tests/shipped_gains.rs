//! The shipped gains: every file in daemon/gains is `hil tune` output on the training set,
//! it holds its own law's table only, the defaults are those files over the untuned values,
//! and a config's `[laws]` keeps every shipped value it does not name.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use suspd::config::Config;
use suspd::laws::{shipped, LawConfig, LawName};

fn table_of(config: &LawConfig, table: &str) -> toml::Value {
    toml::Table::try_from(config).unwrap()[table].clone()
}

/// The `[laws]` table a tuned law's file holds: the sliding modes share `[smc]`.
fn table_name(law: &str) -> String {
    match law {
        "smc-tanh" | "smc-sat" => "smc".to_string(),
        other => other.replace('-', "_"),
    }
}

#[test]
fn shipped_gains_build_and_each_file_is_one_law_tuned_on_the_training_set() {
    let shipped = shipped::build().unwrap();
    assert_eq!(&shipped, shipped::shipped());
    assert_eq!(LawConfig::default(), shipped);
    for (law, text) in shipped::FILES {
        let name: LawName = law.parse().unwrap();
        assert_eq!(shipped::tuned_by(name), Some(law));
        let header = format!("# {law} gains from `hil tune --law {law} --set train ");
        assert!(text.starts_with(&header), "{law}: {text:.120}");
        let file: toml::Table = toml::from_str(text).unwrap();
        let tables: Vec<&String> = file.keys().collect();
        assert_eq!(tables, [&table_name(law)], "{law}");
        assert_eq!(
            toml::Value::Table(file[&table_name(law)].as_table().unwrap().clone()),
            table_of(&shipped, &table_name(law)),
            "{law}: the default is the file's table"
        );
        assert_ne!(
            table_of(&shipped, &table_name(law)),
            table_of(&LawConfig::untuned(), &table_name(law)),
            "{law}: tuning changed nothing"
        );
    }
}

#[test]
fn laws_without_a_file_run_their_untuned_values() {
    let (shipped, untuned) = (LawConfig::default(), LawConfig::untuned());
    for law in LawName::ALL {
        let table = match law {
            LawName::Passive => continue,
            LawName::AnfsmcFixed => "anfsmc".to_string(),
            LawName::AnfsmcEqFixed => "anfsmc_eq".to_string(),
            other => table_name(other.as_str()),
        };
        if shipped::tuned_by(law).is_none() {
            assert_eq!(
                table_of(&shipped, &table),
                table_of(&untuned, &table),
                "{law}"
            );
        }
    }
}

#[test]
fn a_config_keeps_every_shipped_value_it_does_not_name() {
    let config = Config::from_toml(
        "[laws.anfsmc]\nleakage = 0.125\n[laws.anfsmc.rates]\nw = 2.5\n",
        "test",
    )
    .unwrap();
    let shipped = LawConfig::default();
    let mut expected = shipped.clone();
    expected.anfsmc.leakage = 0.125;
    expected.anfsmc.rates.w = 2.5;
    assert_eq!(config.laws, expected);
    assert_eq!(config.laws.anfsmc.k, shipped.anfsmc.k);
    assert_eq!(config.laws.anfsmc.rates.g, shipped.anfsmc.rates.g);
    assert_eq!(Config::from_toml("", "test").unwrap().laws, shipped);
}

#[test]
fn a_bad_laws_key_is_an_error_that_names_its_line() {
    for (text, says) in [
        ("[laws.anfsmc]\nleakge = 0.1\n", "line 2"),
        ("[laws.lqr]\ntravel = \"high\"\n", "line 2"),
        ("[laws]\nnot_a_law = {}\n", "line 2"),
    ] {
        let e = Config::from_toml(text, "test").unwrap_err().to_string();
        assert!(e.contains(says), "{text:?}: {e}");
    }
}

#[test]
fn overlay_merges_tables_key_by_key() {
    let base = LawConfig::untuned();
    let table: toml::Table = toml::from_str("[skyhook]\ndamping = [1.0, 2.0, 3.0, 4.0]\n").unwrap();
    let laid = shipped::overlay(&base, table).unwrap();
    assert_eq!(laid.skyhook.damping, [1.0, 2.0, 3.0, 4.0]);
    assert_eq!(laid.skyhook.damper_cancel, base.skyhook.damper_cancel);
    assert_eq!(laid.lqr, base.lqr);
    let bad: toml::Table = toml::from_str("[skyhook]\ndamping = 3\n").unwrap();
    assert!(shipped::overlay(&base, bad).is_err());
}

#[test]
fn learning_rates_outside_the_measured_range_are_refused() {
    use suspd::laws::config::RATE_FACTORS;
    let shipped = LawConfig::default();
    let at = |key: &str, value: f64| {
        Config::from_toml(&format!("[laws.anfsmc.rates]\n{key} = {value}\n"), "test")
            .unwrap()
            .check()
    };
    let w = shipped.anfsmc.rates.w;
    assert!(at("w", w * RATE_FACTORS.0).is_ok());
    assert!(at("w", w * RATE_FACTORS.1).is_ok());
    for bad in [w * RATE_FACTORS.0 * 0.9, w * RATE_FACTORS.1 * 1.1, 0.0, -w] {
        let e = at("w", bad).unwrap_err().to_string();
        assert!(e.contains("laws.anfsmc.rates.w"), "{e}");
    }
    let e = Config::from_toml("[laws.anfsmc_eq.network.rates]\nc = 1e9\n", "test")
        .unwrap()
        .check()
        .unwrap_err()
        .to_string();
    assert!(e.contains("laws.anfsmc_eq.network.rates.c"), "{e}");
    assert!(Config::default().check().is_ok());
}
