//! JSON has no infinity: a figure that is not finite is written as null and read back as
//! +infinity (a candidate that could not be scored).

use serde::{Deserialize, Deserializer, Serializer};

/// Writes `v`, or null when it is not finite.
pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(*v)
    } else {
        s.serialize_none()
    }
}

/// Reads a number, or null as +infinity.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}
