//! Duplicate keys in a JSON file. `serde_json` keeps the last of two equal
//! keys in one object without a word, so a file that sets `"mu"` twice
//! runs with a value its author may not have meant; the loader refuses it
//! instead, naming the key and its JSON path.

use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use std::collections::BTreeSet;
use std::fmt;

/// The first duplicate key of `text` (which must be valid JSON) as
/// (dotted path of the object, key), in document order.
pub fn first_duplicate(text: &str) -> Option<(String, String)> {
    let mut found = None;
    let mut path = Vec::new();
    let mut de = serde_json::Deserializer::from_str(text);
    let _ = Walk {
        path: &mut path,
        found: &mut found,
    }
    .deserialize(&mut de);
    found
}

struct Walk<'a> {
    path: &'a mut Vec<String>,
    found: &'a mut Option<(String, String)>,
}

impl<'de> DeserializeSeed<'de> for Walk<'_> {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Walk<'_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("JSON")
    }
    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }
    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }
    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }
    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }
    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }
    fn visit_unit<E>(self) -> Result<(), E> {
        Ok(())
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let mut i = 0usize;
        loop {
            self.path.push(i.to_string());
            let more = seq.next_element_seed(Walk {
                path: self.path,
                found: self.found,
            })?;
            self.path.pop();
            if more.is_none() {
                return Ok(());
            }
            i += 1;
        }
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let mut seen = BTreeSet::new();
        while let Some(key) = map.next_key::<String>()? {
            if !seen.insert(key.clone()) {
                *self.found = Some((self.path.join("."), key));
                return Err(de::Error::custom("duplicate key"));
            }
            self.path.push(key);
            map.next_value_seed(Walk {
                path: self.path,
                found: self.found,
            })?;
            self.path.pop();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_duplicate_is_named_with_its_path() {
        assert_eq!(first_duplicate(r#"{"a": 1, "b": [1, {"c": 2}]}"#), None);
        assert_eq!(
            first_duplicate(r#"{"a": {"x": 1, "x": 2}, "a": 3}"#),
            Some(("a".into(), "x".into()))
        );
        assert_eq!(
            first_duplicate(r#"{"l": [0, {"k": {"m": 1, "m": 1}}]}"#),
            Some(("l.1.k".into(), "m".into()))
        );
        assert_eq!(
            first_duplicate(r#"{"seed": 1, "seed": 2}"#),
            Some((String::new(), "seed".into()))
        );
        // Equal keys in different objects are not duplicates.
        assert_eq!(first_duplicate(r#"[{"a": 1}, {"a": 2}]"#), None);
    }
}
