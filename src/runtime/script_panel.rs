//! What a script shows on the dashboard: the keys it registered (`dash.key`) with their labels
//! and the values it set (`dash.set`), cleared when a new version or run of the task starts.

use std::collections::BTreeMap;

/// The script's keys (in the order registered) and named values (by name).
#[derive(Clone, Debug, Default)]
pub struct ScriptPanel {
    keys: Vec<(String, String)>,
    values: BTreeMap<String, String>,
}

impl ScriptPanel {
    /// The keys and their labels, in the order registered.
    pub fn keys(&self) -> &[(String, String)] {
        &self.keys
    }

    /// The values by name.
    pub fn values(&self) -> &BTreeMap<String, String> {
        &self.values
    }

    /// The values as (name, text) pairs, by name.
    pub fn value_pairs(&self) -> Vec<(String, String)> {
        self.values
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }

    /// Takes the key off the panel (to register it again, or not).
    pub fn remove_key(&mut self, key: &str) {
        self.keys.retain(|(k, _)| k != key);
    }

    /// Registers `key` with `label` at the end (after [`Self::remove_key`] it moves there).
    pub fn add_key(&mut self, key: String, label: String) {
        self.remove_key(&key);
        self.keys.push((key, label));
    }

    /// Sets (or replaces) the value `name`.
    pub fn set_value(&mut self, name: String, text: String) {
        self.values.insert(name, text);
    }

    /// Forgets every key and value (a new version or run of the task).
    pub fn clear(&mut self) {
        self.keys.clear();
        self.values.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_registered_again_keeps_one_entry_at_the_end() {
        let mut p = ScriptPanel::default();
        p.add_key("a".into(), "first".into());
        p.add_key("b".into(), "b".into());
        p.add_key("a".into(), "again".into());
        assert_eq!(
            p.keys(),
            [
                ("b".into(), "b".into()),
                ("a".to_string(), "again".to_string())
            ]
        );
        p.set_value("z".into(), "1".into());
        p.set_value("y".into(), "2".into());
        p.set_value("z".into(), "3".into());
        assert_eq!(
            p.value_pairs(),
            [("y".to_string(), "2".to_string()), ("z".into(), "3".into())]
        );
        p.clear();
        assert!(p.keys().is_empty() && p.values().is_empty());
    }
}
