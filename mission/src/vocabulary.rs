//! The message vocabulary: what each dance means. The pattern is the message.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use vision::Pattern;

/// A mapping from pattern to meaning, configurable (serde: a table keyed by
/// `triangle`, `circle`, `rectangle`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Vocabulary(BTreeMap<Pattern, String>);

impl Default for Vocabulary {
    /// The MRoCS example: triangle "victim found", circle "area clear", rectangle
    /// "return to base".
    fn default() -> Self {
        Self(BTreeMap::from([
            (Pattern::Triangle, "victim found".to_owned()),
            (Pattern::Circle, "area clear".to_owned()),
            (Pattern::Rectangle, "return to base".to_owned()),
        ]))
    }
}

impl Vocabulary {
    pub fn new(entries: impl IntoIterator<Item = (Pattern, String)>) -> Self {
        Self(entries.into_iter().collect())
    }

    /// The meaning of a recognised pattern; `None` for `none` or an unmapped one.
    pub fn message(&self, pattern: Pattern) -> Option<&str> {
        self.0.get(&pattern).map(String::as_str)
    }

    /// The pattern that carries `message`, for the sender's side.
    pub fn pattern_for(&self, message: &str) -> Option<Pattern> {
        self.0
            .iter()
            .find(|(_, m)| m.as_str() == message)
            .map(|(p, _)| *p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_lookups_both_ways() {
        let v = Vocabulary::default();
        assert_eq!(v.message(Pattern::Triangle), Some("victim found"));
        assert_eq!(v.message(Pattern::None), None);
        assert_eq!(v.pattern_for("return to base"), Some(Pattern::Rectangle));
        assert_eq!(v.pattern_for("tea time"), None);
    }

    #[test]
    fn configurable_from_a_table() {
        let v: Vocabulary =
            serde_json::from_str(r#"{"circle": "all clear", "triangle": "help"}"#).unwrap();
        assert_eq!(v.message(Pattern::Circle), Some("all clear"));
        assert_eq!(v.message(Pattern::Rectangle), None);
        assert!(serde_json::from_str::<Vocabulary>(r#"{"hexagon": "x"}"#).is_err());
    }
}
