//! A law's name in JSON: the string `--law` takes.

use serde::{de::Error as _, Deserialize, Deserializer, Serializer};
use suspd::laws::LawName;

/// Writes the name.
pub fn serialize<S: Serializer>(law: &LawName, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(law.as_str())
}

/// Reads a name, refusing one that is not a law.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<LawName, D::Error> {
    let name = String::deserialize(d)?;
    name.parse().map_err(D::Error::custom)
}
