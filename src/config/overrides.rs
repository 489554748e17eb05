//! The `--set key.path=value` override engine: lays overrides onto the parsed TOML table
//! before it is deserialised, so that an override is checked exactly like the file.

use super::error::{tame, ConfigError};

/// Lays `over` onto `base`: tables merge key by key, anything else replaces.
pub(crate) fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Applies one `key.path=value` override to a TOML table, creating tables on the way.
/// A path part may index an existing array: `controller.gains[0]=0.05`,
/// `floor.zones[1].mu=0.2`.
pub fn apply_set(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let bad = |msg: &str| ConfigError::BadSet {
        arg: tame(arg),
        msg: tame(msg),
    };
    let (path, raw) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected key.path=value, e.g. robot.start.x=1.9"))?;
    let path = path.trim();
    if path.is_empty() || path.split('.').any(|p| p.trim().is_empty()) {
        return Err(bad("the key path is empty or has an empty part"));
    }
    let raw = raw.trim();
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    // Split into steps: a key, then any number of [index].
    enum Step<'a> {
        Key(&'a str),
        Index(usize),
    }
    let mut steps = Vec::new();
    for part in path.split('.').map(str::trim) {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() {
            return Err(bad(&format!("`{part}`: an index must follow a key name")));
        }
        steps.push(Step::Key(key));
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .ok_or_else(|| bad(&format!("`{part}`: missing `]`")))?;
            let idx: usize = rest[1..close].trim().parse().map_err(|_| {
                bad(&format!(
                    "`{part}`: an index must be a non-negative integer"
                ))
            })?;
            steps.push(Step::Index(idx));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(bad(&format!("`{part}`: unexpected text after `]`")));
            }
        }
    }
    // Work on a copy so that a failed override leaves `table` as it was.
    let mut root = toml::Value::Table(table.clone());
    let mut cur = &mut root;
    let n = steps.len();
    let mut shown = String::new();
    for (k, step) in steps.iter().enumerate() {
        let last = k + 1 == n;
        match step {
            Step::Key(key) => {
                let toml::Value::Table(t) = cur else {
                    return Err(bad(&format!(
                        "`{shown}` is not a table, so it has no key `{key}`"
                    )));
                };
                if last {
                    t.insert((*key).to_string(), value);
                    break;
                }
                cur = t
                    .entry((*key).to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if !shown.is_empty() {
                    shown.push('.');
                }
                shown.push_str(key);
            }
            Step::Index(i) => {
                let toml::Value::Array(a) = cur else {
                    return Err(bad(&format!(
                        "`{shown}` is not an array, so it has no [{i}]"
                    )));
                };
                let len = a.len();
                let Some(slot) = a.get_mut(*i) else {
                    return Err(bad(&format!(
                        "`{shown}` has {len} element(s), so [{i}] does not exist"
                    )));
                };
                if last {
                    *slot = value;
                    break;
                }
                cur = slot;
                shown.push_str(&format!("[{i}]"));
            }
        }
    }
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    Ok(())
}
