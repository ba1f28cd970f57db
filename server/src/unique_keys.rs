//! A duplicated key anywhere in a JSON text, found in one walk with serde (no tree built).
//! serde_json keeps the last value of a duplicated key, and a derived struct refuses one only at
//! its own level: `{"observation": {"rho": [...], "rho": [...]}}` would be read as the second.

use std::collections::HashSet;
use std::fmt;

use serde::de::{DeserializeSeed, Deserializer, Error, MapAccess, SeqAccess, Visitor};

/// Ok, or "duplicated key `a.b[2].c`" naming the first duplicated key by its path. A text that
/// is not JSON is Ok here: the typed reader names that error.
pub fn check(text: &[u8]) -> Result<(), String> {
    check_at(text, "")
}

/// [`check`] of a value found at `path` of a larger text (its keys are named from there).
pub fn check_at(text: &[u8], path: &str) -> Result<(), String> {
    let mut de = serde_json::Deserializer::from_slice(text);
    match (Walk { path: path.to_string() }).deserialize(&mut de) {
        Err(e) if e.is_data() => Err(e.to_string().split(" at line ").next().unwrap_or_default().to_string()),
        _ => Ok(()),
    }
}

/// One value at `path`.
struct Walk {
    path: String,
}

impl Walk {
    fn key(&self, k: &str) -> String {
        if self.path.is_empty() {
            k.to_string()
        } else {
            format!("{}.{k}", self.path)
        }
    }
}

impl<'de> DeserializeSeed<'de> for Walk {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Walk {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let mut seen = HashSet::new();
        while let Some(k) = map.next_key::<String>()? {
            let path = self.key(&k);
            if !seen.insert(k) {
                return Err(A::Error::custom(format!("duplicated key `{path}`")));
            }
            map.next_value_seed(Walk { path })?;
        }
        Ok(())
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let mut i = 0usize;
        while seq.next_element_seed(Walk { path: format!("{}[{i}]", self.path) })?.is_some() {
            i += 1;
        }
        Ok(())
    }
    fn visit_bool<E: Error>(self, _: bool) -> Result<(), E> {
        Ok(())
    }
    fn visit_i64<E: Error>(self, _: i64) -> Result<(), E> {
        Ok(())
    }
    fn visit_u64<E: Error>(self, _: u64) -> Result<(), E> {
        Ok(())
    }
    fn visit_f64<E: Error>(self, _: f64) -> Result<(), E> {
        Ok(())
    }
    fn visit_str<E: Error>(self, _: &str) -> Result<(), E> {
        Ok(())
    }
    fn visit_unit<E: Error>(self) -> Result<(), E> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicated_keys_are_named_by_their_path_at_any_depth() {
        assert_eq!(check(br#"{"a": 1, "a": 2}"#), Err("duplicated key `a`".into()));
        assert_eq!(check(br#"{"observation": {"rho": [1], "x": {}, "rho": [2]}}"#), Err("duplicated key `observation.rho`".into()));
        assert_eq!(check(br#"{"f": [{"k": 1}, {"k": 2, "k": 3}]}"#), Err("duplicated key `f[1].k`".into()));
        assert_eq!(check(br#"{"a\u0062": 1, "ab": 2}"#), Err("duplicated key `ab`".into()), "escapes are read before comparing");
        assert_eq!(check_at(br#"{"k": 1, "k": 2}"#, "forecast"), Err("duplicated key `forecast.k`".into()));
    }

    #[test]
    fn distinct_keys_and_non_json_pass() {
        for ok in [
            &br#"{"a": {"a": 1}, "b": [{"a": 1}, {"a": 2}], "c": null, "d": "x", "e": -1.5e3, "g": true}"#[..],
            b"[]",
            b"not json",
            b"{\"a\": 1",
        ] {
            assert_eq!(check(ok), Ok(()), "{}", String::from_utf8_lossy(ok));
        }
    }
}
