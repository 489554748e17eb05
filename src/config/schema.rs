//! The list of every key a scenario file accepts, found from the schema itself.
//!
//! [`keys`] asks the scenario parser: a probe file with an unknown key in a table makes serde
//! name every field of that table (`unknown field ..., expected one of ...`), an unknown value
//! of an enum key names every variant, and a tagged table (`[[faults]]`) names its tags. The
//! defaults come from the serialized [`Scenario::default`]. So the list cannot miss a field
//! that the parser accepts, and the book's scenario reference is checked against it (the test
//! `docs::every_scenario_key_is_in_the_reference`); `pixytrack schema` prints it.

use serde_json::Value;

use super::{ConfigError, Fault, FaultKind, Scenario, SensorSel};

/// The name used for the probes' unknown keys and values (never a real key or variant).
const PROBE: &str = "zz_schema_probe";

/// One key of the scenario schema.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemaKey {
    /// Dotted path as written in files and `--set`; `[]` marks an array of tables
    /// (`floor.zones[].mu`: the key `mu` of every `[[floor.zones]]` entry).
    pub path: String,
    /// The default value (JSON), where the schema has one: every key outside an array of
    /// tables, and the common keys of a tagged table. `Some(Value::Null)` is an optional key
    /// with no value by default; `None` is a key of an array entry (required, or defaulted by
    /// the entry's own rule, see the reference).
    pub default: Option<Value>,
    /// The values an enum key accepts, as written in files (empty for other keys).
    pub allowed: Vec<String>,
    /// For the keys of a tagged table (`[[faults]]`): the tags (`kind`s) that take this key;
    /// empty for every other key, and for the tag itself and the keys every tag takes.
    pub kinds: Vec<String>,
}

/// Every key a scenario accepts, tables first-to-last as the parser lists them, each table's
/// keys in its field order. Tables themselves (`robot`, `robot.start`) are not listed, only
/// their keys.
pub fn keys() -> Vec<SchemaKey> {
    let default = serde_json::to_value(Scenario::default()).unwrap_or(Value::Null);
    let mut out = Vec::new();
    table_keys(&[], Some(&default), &mut out);
    out
}

/// The names a serde message lists after `after` (`expected one of `a`, `b``, or
/// `expected `a` or `b``): every backtick-quoted word after it.
fn listed_names(msg: &str, after: &str) -> Option<Vec<String>> {
    let rest = &msg[msg.find(after)? + after.len()..];
    let names: Vec<String> = rest
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    Some(names)
}

/// The parser's message for a probe file, if it refuses it for a key (wrong type, unknown
/// name); `None` if the file is accepted or refused for another reason.
fn probe(text: &str) -> Option<String> {
    match Scenario::parse(text, "probe", &[]) {
        Err(ConfigError::Invalid { msg, .. }) => Some(msg),
        _ => None,
    }
}

/// The header line of a table (`[robot.start]`) or array of tables (`[[floor.zones]]`)
/// named by `path`; the root table has none.
fn header(path: &[&str], array: bool) -> String {
    match (path.is_empty(), array) {
        (true, _) => String::new(),
        (false, false) => format!("[{}]\n", path.join(".")),
        (false, true) => format!("[[{}]]\n", path.join(".")),
    }
}

/// The fields of the table at `path` (with `extra` lines in it), as the parser names them
/// when it meets an unknown one; `None` if it is no table or names none.
fn fields(path: &[&str], array: bool, extra: &str) -> Option<Vec<String>> {
    let msg = probe(&format!("{}{extra}{PROBE} = 1\n", header(path, array)))?;
    listed_names(&msg, &format!("unknown field `{PROBE}`, expected"))
}

/// The variants of the enum key `key` in the table at `path`, if it is one.
fn variants(path: &[&str], array: bool, extra: &str, key: &str) -> Vec<String> {
    probe(&format!(
        "{}{extra}{key} = \"{PROBE}\"\n",
        header(path, array)
    ))
    .and_then(|m| listed_names(&m, &format!("unknown variant `{PROBE}`, expected")))
    .unwrap_or_default()
}

/// Dotted name of a key in a table (`[]` after an array table's name).
fn dotted(path: &[&str], array: bool, key: &str) -> String {
    let mut s = path.join(".");
    if array {
        s.push_str("[]");
    }
    if !s.is_empty() {
        s.push('.');
    }
    s.push_str(key);
    s
}

/// The keys of the (plain) table at `path`, whose default is `default` (an object).
fn table_keys(path: &[&str], default: Option<&Value>, out: &mut Vec<SchemaKey>) {
    let Some(names) = fields(path, false, "") else {
        return;
    };
    for name in &names {
        let mut sub: Vec<&str> = path.to_vec();
        sub.push(name);
        let value = default.and_then(|d| d.get(name));
        match value {
            Some(Value::Object(_)) => table_keys(&sub, value, out),
            Some(Value::Array(a)) if !a.is_empty() => out.push(leaf(path, false, "", name, value)),
            _ => {
                if let Some(elem) = fields(&sub, true, "") {
                    array_keys(&sub, elem, out);
                } else if probe(&format!("{}missing_tag_probe = 1\n", header(&sub, true)))
                    .is_some_and(|m| m.contains("missing field"))
                {
                    tagged_keys(&sub, out);
                } else {
                    out.push(leaf(path, false, "", name, value));
                }
            }
        }
    }
}

/// A leaf key `name` of the table at `path`.
fn leaf(path: &[&str], array: bool, extra: &str, name: &str, default: Option<&Value>) -> SchemaKey {
    SchemaKey {
        path: dotted(path, array, name),
        default: default.cloned(),
        allowed: variants(path, array, extra, name),
        kinds: Vec::new(),
    }
}

/// The keys of an array of tables (`[[floor.zones]]`) whose entries take `names`.
fn array_keys(path: &[&str], names: Vec<String>, out: &mut Vec<SchemaKey>) {
    for name in &names {
        out.push(leaf(path, true, "", name, None));
    }
}

/// The keys of a tagged array of tables (`[[faults]]`): the tag `kind` with its values, the
/// keys every entry takes (its time window), and each tag's own keys.
fn tagged_keys(path: &[&str], out: &mut Vec<SchemaKey>) {
    let tag = "kind";
    let tags = variants(path, true, "", tag);
    out.push(SchemaKey {
        path: dotted(path, true, tag),
        default: None,
        allowed: tags.clone(),
        kinds: Vec::new(),
    });
    // The keys beside the tag that every entry takes: those of a serialized entry that are
    // not its tag's own. (`Fault` is the only tagged table; its common keys are flattened
    // around the tag's fields, which the probe cannot see.)
    let sample = Fault {
        kind: FaultKind::CameraDead {
            sensor: SensorSel::All,
        },
        from: 0.0,
        to: None,
    };
    let sample_tag = sample.name();
    let sample_value = serde_json::to_value(&sample).unwrap_or(Value::Null);
    let own = fields(path, true, &format!("{tag} = \"{sample_tag}\"\n")).unwrap_or_default();
    if let Value::Object(m) = &sample_value {
        for (k, v) in m {
            if k != tag && !own.contains(k) {
                out.push(SchemaKey {
                    path: dotted(path, true, k),
                    default: Some(v.clone()),
                    allowed: Vec::new(),
                    kinds: Vec::new(),
                });
            }
        }
    }
    // Each tag's keys, merged: a key several tags take is listed once with all of them.
    let mut merged: Vec<SchemaKey> = Vec::new();
    for t in &tags {
        let extra = format!("{tag} = \"{t}\"\n");
        for name in fields(path, true, &extra).unwrap_or_default() {
            let p = dotted(path, true, &name);
            if let Some(k) = merged.iter_mut().find(|k| k.path == p) {
                k.kinds.push(t.clone());
                for a in variants(path, true, &extra, &name) {
                    if !k.allowed.contains(&a) {
                        k.allowed.push(a);
                    }
                }
            } else {
                let mut k = leaf(path, true, &extra, &name, None);
                k.kinds.push(t.clone());
                merged.push(k);
            }
        }
    }
    out.extend(merged);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn find<'a>(keys: &'a [SchemaKey], path: &str) -> &'a SchemaKey {
        keys.iter().find(|k| k.path == path).unwrap_or_else(|| {
            panic!(
                "{path} missing from {:?}",
                keys.iter().map(|k| &k.path).collect::<Vec<_>>()
            )
        })
    }

    #[test]
    fn finds_plain_nested_optional_array_and_tagged_keys_with_defaults() {
        let keys = keys();
        assert_eq!(
            find(&keys, "duration").default,
            Some(serde_json::json!(20.0))
        );
        assert_eq!(
            find(&keys, "robot.start.x").default,
            Some(serde_json::json!(1.8))
        );
        assert_eq!(
            find(&keys, "sensors.latency_frames").default,
            Some(Value::Null)
        );
        assert_eq!(find(&keys, "plant.model").allowed, ["kinematic", "rapier"]);
        assert_eq!(find(&keys, "floor.zones[].shape").allowed, ["rect", "disc"]);
        assert!(find(&keys, "floor.barcodes[].code").default.is_none());
        let kinds = find(&keys, "faults[].kind");
        assert!(
            kinds.allowed.contains(&"lens_occlusion".to_string()),
            "{kinds:?}"
        );
        assert_eq!(
            find(&keys, "faults[].from").default,
            Some(serde_json::json!(0.0))
        );
        assert_eq!(find(&keys, "faults[].to").default, Some(Value::Null));
        let cov = find(&keys, "faults[].coverage");
        assert_eq!(cov.kinds, ["lens_occlusion", "barcode_smudge"]);
        assert!(find(&keys, "faults[].sensor").kinds.len() >= 4);
        // Tables are not keys; no probe name leaks out.
        assert!(keys
            .iter()
            .all(|k| k.path != "robot" && k.path != "robot.start"));
        assert!(keys.iter().all(|k| !k.path.contains(PROBE)));
    }

    #[test]
    fn reads_both_forms_of_serde_lists() {
        assert_eq!(
            listed_names(
                "unknown field `q`, expected `a` or `b`",
                "unknown field `q`, expected"
            ),
            Some(vec!["a".to_string(), "b".to_string()])
        );
        assert_eq!(
            listed_names(
                "unknown variant `q`, expected one of `a`, `b`, `c`",
                "expected"
            ),
            Some(vec!["a".into(), "b".into(), "c".into()])
        );
        assert_eq!(listed_names("invalid type", "expected"), None);
    }
}
