//! The README and the book (`docs/`, mdBook layout) cannot drift from the code. Without
//! mdBook installed, these tests check that:
//!
//! - every scenario key the parser accepts is a row of the book's scenario reference
//!   (`docs/src/scenarios.md`) with its default, unit and allowed values, and no row names a
//!   key the parser refuses (the key list is `pixytrack::config::schema::keys`, found from the
//!   parser itself);
//! - every `log.csv` column and every `summary.json` key (of a real run) is in the outputs
//!   chapter, and every fault kind's keys are in the faults chapter's table;
//! - every TOML example passes `pixytrack check` (sweep files: the sweep parser);
//! - every `pixytrack ...` command line parses with the CLI's own clap parser;
//! - every relative link and image resolves (file, and `#anchor` to a heading), and every
//!   chapter is in `SUMMARY.md`;
//! - the README stays short and gives the test command `.ci/run` runs.
//!
//! `docs/pictures.sh` regenerates the pictures; `picture_of_the_three_views` is one of them.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn book() -> PathBuf {
    root().join("docs/src")
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The README and every page of the book (SUMMARY.md and every chapter file), with text.
fn pages() -> Vec<(PathBuf, String)> {
    let mut out = vec![(root().join("README.md"), read(&root().join("README.md")))];
    let mut files: Vec<PathBuf> = std::fs::read_dir(book())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    files.sort();
    assert!(files.len() > 10, "the book has {} pages", files.len());
    for f in files {
        let t = read(&f);
        out.push((f, t));
    }
    out
}

fn chapter(name: &str) -> String {
    read(&book().join(name))
}

/// A fenced code block: its info string (`toml`, `sh`, `toml,sweep`), text and first line.
struct Block {
    info: String,
    text: String,
    line: usize,
}

/// The fenced code blocks of a Markdown text (fences may be indented, as in lists).
fn blocks(md: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut cur: Option<Block> = None;
    for (i, l) in md.lines().enumerate() {
        let t = l.trim_start();
        if let Some(rest) = t.strip_prefix("```") {
            match cur.take() {
                Some(b) => out.push(b),
                None => {
                    cur = Some(Block {
                        info: rest.trim().to_string(),
                        text: String::new(),
                        line: i + 2,
                    })
                }
            }
        } else if let Some(b) = cur.as_mut() {
            b.text.push_str(l);
            b.text.push('\n');
        }
    }
    assert!(cur.is_none(), "an unclosed code fence");
    out
}

/// The lines of a Markdown text outside code blocks, with their 1-based numbers.
fn prose(md: &str) -> Vec<(usize, &str)> {
    let mut fence = false;
    let mut out = Vec::new();
    for (i, l) in md.lines().enumerate() {
        if l.trim_start().starts_with("```") {
            fence = !fence;
            continue;
        }
        if !fence {
            out.push((i + 1, l));
        }
    }
    out
}

/// The inline code spans of a line (text between matching runs of backticks) and the line
/// with them taken out (backticks included).
fn scan_spans(line: &str) -> (Vec<String>, String) {
    let mut spans = Vec::new();
    let mut rest = String::new();
    let b = line.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'`' {
            let n = b[i..].iter().take_while(|c| **c == b'`').count();
            let fence = &line[i..i + n];
            if let Some(end) = line[i + n..].find(fence) {
                spans.push(line[i + n..i + n + end].trim().to_string());
                i += n + end + n;
                continue;
            }
            rest.push_str(fence);
            i += n;
        } else {
            let c = line[i..].chars().next().unwrap();
            rest.push(c);
            i += c.len_utf8();
        }
    }
    (spans, rest)
}

/// The inline code spans of a line.
fn spans(line: &str) -> Vec<String> {
    scan_spans(line).0
}

/// A line with its inline code spans taken out (backticks included).
fn without_spans(line: &str) -> String {
    scan_spans(line).1
}

/// The cells of a table row, split at `|` outside code spans.
fn cells(row: &str) -> Vec<String> {
    let row = row.trim().trim_start_matches('|').trim_end_matches('|');
    let mut out = vec![String::new()];
    let mut code = false;
    for c in row.chars() {
        match c {
            '`' => {
                code = !code;
                out.last_mut().unwrap().push(c);
            }
            '|' if !code => out.push(String::new()),
            _ => out.last_mut().unwrap().push(c),
        }
    }
    out.into_iter().map(|s| s.trim().to_string()).collect()
}

/// The Markdown tables of a text whose header's first cell is `first`: the rows' cells.
fn table_rows(md: &str, first: &str) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let mut inside = false;
    for (_, l) in prose(md) {
        if !l.trim_start().starts_with('|') {
            inside = false;
            continue;
        }
        let c = cells(l);
        if c.iter().all(|s| s.chars().all(|ch| ch == '-' || ch == ':')) {
            continue;
        }
        if !inside {
            inside = c[0] == first;
            continue;
        }
        rows.push(c);
    }
    rows
}

// ---- (a) the scenario reference ------------------------------------------------------------

/// A TOML value written in a table cell (the first code span), as JSON.
fn cell_value(cell: &str) -> Option<Value> {
    let s = spans(cell).into_iter().next()?;
    let t: toml::Table = format!("v = {s}").parse().ok()?;
    serde_json::to_value(t.get("v")?).ok()
}

/// Whether two JSON values are equal, numbers compared as f64 (TOML writes `1.0e-5`, JSON
/// `1e-5`; `4` in a file is `4.0` in a float key).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => x.as_f64() == y.as_f64(),
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
        }
        _ => a == b,
    }
}

/// Every key the scenario parser accepts has a row `| key | default | unit | range | meaning |`
/// in the reference: the default as the parser's, a unit and a range given, and an enum key's
/// allowed values exactly the parser's; every row is a real key.
#[test]
fn every_scenario_key_is_in_the_reference() {
    let keys = pixytrack::config::schema::keys();
    assert!(keys.len() > 150, "{} keys", keys.len());
    let md = chapter("scenarios.md");
    let rows = table_rows(&md, "key");
    let mut by_key: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for r in &rows {
        assert_eq!(r.len(), 5, "a reference row has 5 cells: {r:?}");
        let k = spans(&r[0]).into_iter().next().unwrap_or_default();
        assert!(
            by_key.insert(k.clone(), r.clone()).is_none(),
            "{k} twice in the reference"
        );
    }
    let mut problems = Vec::new();
    for k in &keys {
        let Some(r) = by_key.get(&k.path) else {
            problems.push(format!(
                "{}: not in the reference (default {:?})",
                k.path, k.default
            ));
            continue;
        };
        match &k.default {
            Some(d) if !d.is_null() => match cell_value(&r[1]) {
                Some(v) if same(&v, d) => {}
                other => problems.push(format!(
                    "{}: the reference says default {:?}, the schema {d}",
                    k.path, other
                )),
            },
            _ => {
                if r[1].is_empty() {
                    problems.push(format!("{}: no default written", k.path));
                }
            }
        }
        if r[2].is_empty() {
            problems.push(format!("{}: no unit written (`-` for none)", k.path));
        }
        if r[3].is_empty() {
            problems.push(format!("{}: no range written", k.path));
        }
        if !k.allowed.is_empty() {
            let written: BTreeSet<String> = spans(&r[3])
                .into_iter()
                .filter_map(|s| s.strip_prefix('"')?.strip_suffix('"').map(str::to_string))
                .collect();
            let real: BTreeSet<String> = k.allowed.iter().cloned().collect();
            if written != real {
                problems.push(format!(
                    "{}: the reference allows {written:?}, the schema {real:?}",
                    k.path
                ));
            }
        }
    }
    let real: BTreeSet<&str> = keys.iter().map(|k| k.path.as_str()).collect();
    for k in by_key.keys() {
        if !real.contains(k.as_str()) {
            problems.push(format!("{k}: in the reference, but no scenario key"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// One end of a range written in the reference: the number and whether it is allowed.
#[derive(Debug, Clone, Copy)]
struct End {
    at: f64,
    inclusive: bool,
}

/// The range of a reference row, if it is written in one of the plain forms `a..b`,
/// `each a..b`, `> a`, `>= a`, `> a, at most b`, `(a, b]` (and nothing after it but a
/// `;` remark); other forms (conditions on other keys, whole numbers) give `None`.
fn plain_range(cell: &str) -> Option<(Option<End>, Option<End>)> {
    let c = cell.split(';').next()?.trim();
    let c = c.strip_prefix("each ").unwrap_or(c);
    let c = c.strip_prefix("dc: ").unwrap_or(c);
    let num = |s: &str| s.trim().parse::<f64>().ok();
    if let Some(rest) = c.strip_prefix(">= ") {
        return Some((
            Some(End {
                at: num(rest)?,
                inclusive: true,
            }),
            None,
        ));
    }
    if let Some(rest) = c.strip_prefix("> ") {
        let (lo, hi) = match rest.split_once(", at most ") {
            Some((l, h)) => (
                num(l)?,
                Some(End {
                    at: num(h)?,
                    inclusive: true,
                }),
            ),
            None => (num(rest)?, None),
        };
        return Some((
            Some(End {
                at: lo,
                inclusive: false,
            }),
            hi,
        ));
    }
    if let Some(inner) = c.strip_prefix('(').and_then(|s| s.strip_suffix(']')) {
        let (l, h) = inner.split_once(',')?;
        return Some((
            Some(End {
                at: num(l)?,
                inclusive: false,
            }),
            Some(End {
                at: num(h)?,
                inclusive: true,
            }),
        ));
    }
    let (l, h) = c.split_once("..")?;
    // `1..32 samples`, `0..1000 (0 = global shutter)`: the number is the first word.
    let h = h.split_whitespace().next()?;
    Some((
        Some(End {
            at: num(l)?,
            inclusive: true,
        }),
        Some(End {
            at: num(h)?,
            inclusive: true,
        }),
    ))
}

/// Whether the default scenario with `key` set to `value` (every element of an array key;
/// written as a whole number for an `integer` key; with `dc`, on `dc` motors) passes the
/// parser's checks.
fn accepts(key: &str, default: &Value, value: f64, integer: bool, dc: bool) -> bool {
    let v = if integer {
        format!("{}", value as i64)
    } else {
        format!("{value:?}")
    };
    let set = match default {
        Value::Array(a) => format!("{key}=[{}]", vec![v; a.len()].join(", ")),
        _ => format!("{key}={v}"),
    };
    // The `dc` motor keys are checked only with `motors.model = "dc"`.
    let mut sets = vec![set];
    if dc {
        sets.push("motors.model=dc".into());
    }
    pixytrack::config::Scenario::parse("", "probe", &sets).is_ok()
}

/// The ranges the reference writes in a plain form are the parser's: a value just outside
/// each end is refused, and an end that is allowed (`a..b`, `>= a`, `at most b`) is
/// accepted. Keys outside arrays of tables, with a numeric default; the ranges that name
/// other keys, and the inside of an exclusive end (`> 0`, where other keys set how small a
/// value can be), are not probed.
#[test]
fn the_reference_ranges_are_the_parsers() {
    let keys = pixytrack::config::schema::keys();
    let rows = table_rows(&chapter("scenarios.md"), "key");
    let mut checked = 0;
    let mut problems = Vec::new();
    for r in &rows {
        let key = spans(&r[0]).into_iter().next().unwrap_or_default();
        let Some(k) = keys.iter().find(|k| k.path == key) else {
            continue;
        };
        let Some(default) = k.default.as_ref().filter(|d| !d.is_null()) else {
            continue;
        };
        let scalar = match default {
            Value::Array(a) => a.first().cloned().unwrap_or(Value::Null),
            d => d.clone(),
        };
        if !scalar.is_number() {
            continue;
        }
        let Some((lo, hi)) = plain_range(&r[3]) else {
            continue;
        };
        if key.contains("[]") {
            continue;
        }
        let dc = r[3].starts_with("dc: ");
        checked += 1;
        let integer = scalar.is_u64() || scalar.is_i64();
        let step = |x: f64| {
            if integer {
                1.0
            } else {
                1e-3 * x.abs().max(1.0)
            }
        };
        for (end, outward) in [(lo, -1.0), (hi, 1.0)] {
            let Some(e) = end else { continue };
            // Unsigned keys cannot hold a value below 0 at all; the type refuses it.
            if integer && e.at + outward * step(e.at) < 0.0 && scalar.is_u64() {
                continue;
            }
            let outside = if e.inclusive {
                e.at + outward * step(e.at)
            } else {
                e.at
            };
            if accepts(&key, default, outside, integer, dc) {
                problems.push(format!("{key}: {outside} is accepted, outside `{}`", r[3]));
            }
            if e.inclusive && !accepts(&key, default, e.at, integer, dc) {
                problems.push(format!("{key}: {} is refused, inside `{}`", e.at, r[3]));
            }
        }
    }
    assert!(checked >= 50, "{checked} ranges checked");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The faults chapter's table has a row per fault kind, naming each of its keys.
#[test]
fn every_fault_kind_and_its_keys_are_in_the_faults_table() {
    let keys = pixytrack::config::schema::keys();
    let kinds = &keys
        .iter()
        .find(|k| k.path == "faults[].kind")
        .unwrap()
        .allowed;
    assert!(kinds.len() >= 9, "{kinds:?}");
    let rows = table_rows(&chapter("faults.md"), "kind");
    let mut problems = Vec::new();
    for kind in kinds {
        let Some(r) = rows.iter().find(|r| spans(&r[0]).first() == Some(kind)) else {
            problems.push(format!("fault kind {kind}: no row"));
            continue;
        };
        // `at = [x, y]` names the key `at`: the first word of each code span.
        let named: BTreeSet<String> = spans(&r[1])
            .iter()
            .filter_map(|s| s.split([' ', '=']).next().map(str::to_string))
            .collect();
        for k in keys.iter().filter(|k| k.kinds.contains(kind)) {
            let name = k.path.rsplit('.').next().unwrap();
            if !named.contains(name) {
                problems.push(format!("fault kind {kind}: key {name} not in its row"));
            }
        }
    }
    for r in &rows {
        let k = spans(&r[0]).into_iter().next().unwrap_or_default();
        if !kinds.contains(&k) {
            problems.push(format!("faults table: {k} is no fault kind"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

// ---- (b) outputs -------------------------------------------------------------------------

/// The names a chapter writes in code spans, with the shorthands of its lists expanded:
/// `x,y,theta` (several names in one span), `cI_x0` (I = 1, 2, 3), `rms_e1..3` and `e1..e3`.
fn written_names(md: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (_, l) in prose(md) {
        for s in spans(l) {
            for part in s.split([',', ' ']) {
                let part = part.trim();
                if part.is_empty() {
                    continue;
                }
                let mut names = vec![part.to_string()];
                if let Some((a, b)) = part.split_once("..") {
                    // `rms_e1..3` / `e1..e3` / `max_abs_e1..3`: a numbered run.
                    let stem = a.trim_end_matches(|c: char| c.is_ascii_digit());
                    let from: u32 = a[stem.len()..].parse().unwrap_or(0);
                    let to: u32 = b.trim_start_matches(stem).parse().unwrap_or(0);
                    if from > 0 && to >= from && to - from < 10 {
                        names = (from..=to).map(|i| format!("{stem}{i}")).collect();
                    }
                }
                for n in names {
                    if n.contains('I') {
                        for i in 1..=3 {
                            out.insert(n.replace('I', &i.to_string()));
                        }
                    }
                    out.insert(n);
                }
            }
        }
    }
    out
}

/// A short run's folder (kinematic plant, ideal sensing), kept for the whole test binary.
fn short_run() -> &'static Path {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("docs-short-run");
        let st = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
            .args(["run", "--quiet", "--no-video", "--no-plots"])
            .args(["--set", "duration=0.5", "--set", "plant.model=kinematic"])
            .args(["--set", "sensors.model=truth", "--out"])
            .arg(&dir)
            .status()
            .unwrap();
        assert!(st.success());
        dir
    })
}

/// Every `log.csv` column (the log writer's header, and a real run's) and every
/// `summary.json` key of a real run is written in the outputs chapter.
#[test]
fn every_log_column_and_summary_key_is_in_the_outputs_chapter() {
    let names = written_names(&chapter("outputs.md"));
    let dir = short_run();
    let header = read(&dir.join("log.csv"));
    let header: Vec<String> = header
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(String::from)
        .collect();
    assert_eq!(
        header,
        pixytrack::output::log::columns(),
        "the writer's header"
    );
    let summary: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    let keys: Vec<String> = summary.as_object().unwrap().keys().cloned().collect();
    assert!(keys.len() > 30 && header.len() > 60);
    let mut missing = Vec::new();
    for c in &header {
        if !names.contains(c) {
            missing.push(format!("log column {c}"));
        }
    }
    for k in &keys {
        if !names.contains(k) {
            missing.push(format!("summary key {k}"));
        }
    }
    assert!(
        missing.is_empty(),
        "not in docs/src/outputs.md: {}",
        missing.join(", ")
    );
}

// ---- (c) TOML examples -------------------------------------------------------------------

/// Every ```toml block of the README and the book passes `pixytrack check` (written to a
/// file of its own); ```toml,sweep blocks are sweep files and pass the sweep parser. No other
/// TOML info string is allowed, so nothing escapes the check.
#[test]
fn every_toml_example_passes_check() {
    let tmp = tempfile::tempdir().unwrap();
    let mut checked = 0;
    let mut problems = Vec::new();
    for (page, md) in pages() {
        for b in blocks(&md) {
            if !b.info.starts_with("toml") {
                continue;
            }
            let at = format!("{}:{}", page.display(), b.line);
            let file = tmp.path().join(format!("example-{checked}.toml"));
            std::fs::write(&file, &b.text).unwrap();
            checked += 1;
            match b.info.as_str() {
                "toml" => {
                    let out = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
                        .arg("check")
                        .arg(&file)
                        .output()
                        .unwrap();
                    if !out.status.success() {
                        problems.push(format!(
                            "{at}: {}",
                            String::from_utf8_lossy(&out.stderr).trim()
                        ));
                    }
                }
                "toml,sweep" => {
                    // Relative scenario paths are the repository's: parse it as if it
                    // stood in the repository's root.
                    let as_if = root().join(format!("example-{checked}.toml"));
                    if let Err(e) = pixytrack::sweep::Sweep::parse(&b.text, &as_if) {
                        problems.push(format!("{at}: {e}"));
                    }
                }
                other => problems.push(format!("{at}: unknown info string {other}")),
            }
        }
    }
    assert!(checked >= 5, "{checked} TOML examples");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

// ---- (d) command lines -------------------------------------------------------------------

/// Splits a shell line into words (single and double quotes; no expansions).
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quote: Option<char> = None;
    let mut any = false;
    for c in line.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), c) => cur.push(c),
            (None, '\'' | '"') => {
                quote = Some(c);
                any = true;
            }
            (None, c) if c.is_whitespace() => {
                if !cur.is_empty() || any {
                    out.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            (None, c) => cur.push(c),
        }
    }
    if !cur.is_empty() || any {
        out.push(cur);
    }
    out
}

/// A shell line with its variables (`${NAME}`, `$NAME`) replaced by `1`, as a shell would
/// expand them with every variable set to 1 (a batch script's task index, say).
fn expand_variables(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(i) = rest.find('$') {
        out.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        let len = if let Some(inner) = after.strip_prefix('{') {
            inner.find('}').map_or(0, |e| e + 2)
        } else {
            after
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(after.len())
        };
        if len == 0 {
            out.push('$');
        } else {
            out.push('1');
        }
        rest = &after[len..];
    }
    out.push_str(rest);
    out
}

/// The arguments after `pixytrack` (or `cargo run --release --`) of a command line, if it
/// is one; a line that is a usage synopsis (`[OPTIONS]`, `A|B`, `...`) is none.
fn pixytrack_args(line: &str) -> Option<Vec<String>> {
    let line = line.trim().trim_start_matches("$ ");
    let line = match line.find(" #") {
        Some(i) => &line[..i],
        None => line,
    };
    let w = words(&expand_variables(line));
    let start = if w.first().is_some_and(|s| s == "pixytrack") {
        1
    } else if w.len() >= 3 && w[..3] == ["cargo", "run", "--release"] {
        match w.get(3).map(String::as_str) {
            None => 3,
            Some("--") => 4,
            Some(_) => return None,
        }
    } else {
        return None;
    };
    let args = w[start..].to_vec();
    let synopsis = args
        .iter()
        .any(|a| a.starts_with('[') || a.contains('|') || a.contains("...") || a == "<COMMAND>");
    (!synopsis).then_some(args)
}

/// The command lines of a page: the lines of its ```sh blocks (joined at a trailing `\`), the
/// quoted commands of its ```yaml blocks and its inline code spans.
fn command_lines(md: &str) -> Vec<(usize, Vec<String>)> {
    let mut out = Vec::new();
    for b in blocks(md) {
        if b.info == "yaml" {
            // A container's command: `["sh", "-c", "pixytrack sweep ..."]`.
            for (i, l) in b.text.lines().enumerate() {
                if let Some(at) = l.find("\"pixytrack ") {
                    let s = &l[at + 1..];
                    let s = &s[..s.find('"').unwrap_or(s.len())];
                    if let Some(a) = pixytrack_args(s) {
                        out.push((b.line + i, a));
                    }
                }
            }
            continue;
        }
        if !matches!(b.info.as_str(), "sh" | "bash" | "console" | "shell") {
            continue;
        }
        let mut joined = String::new();
        for (i, l) in b.text.lines().enumerate() {
            if let Some(s) = l.strip_suffix('\\') {
                joined.push_str(s);
                joined.push(' ');
                continue;
            }
            joined.push_str(l);
            if let Some(a) = pixytrack_args(&joined) {
                out.push((b.line + i, a));
            }
            joined.clear();
        }
    }
    for (n, l) in prose(md) {
        for s in spans(l) {
            if let Some(mut a) = pixytrack_args(&s) {
                // `pixytrack check` in a sentence names a command: it must exist.
                if a.len() == 1 {
                    a.push("--help".into());
                }
                out.push((n, a));
            }
        }
    }
    out
}

fn parses(args: &[String]) -> Result<(), String> {
    let out = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args(["parse-args", "--"])
        .args(args)
        .output()
        .unwrap();
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr)
            .lines()
            .next()
            .unwrap_or("")
            .to_string())
    }
}

/// Every `pixytrack ...` command line of the README and the book parses with the CLI's own
/// clap parser (the hidden `pixytrack parse-args -- ARGS`, which a wrong line fails).
#[test]
fn every_command_line_parses() {
    // The checker itself refuses what clap refuses.
    assert!(parses(&["run".into(), "--no-such-flag".into()]).is_err());
    assert!(parses(&[
        "render".into(),
        "paper-fig5".into(),
        "--at".into(),
        "T".into()
    ])
    .is_err());
    assert!(parses(&["run".into(), "--help".into()]).is_ok());
    assert!(parses(&["no-such-command".into(), "--help".into()]).is_err());
    assert_eq!(
        pixytrack_args("pixytrack sweep s.toml --shard ${TASK}/16 -j $CPUS # a comment"),
        Some(
            vec!["sweep", "s.toml", "--shard", "1/16", "-j", "1"]
                .into_iter()
                .map(String::from)
                .collect()
        )
    );
    assert_eq!(pixytrack_args("pixytrack run [SCENARIO] [--out DIR]"), None);
    let mut checked = 0;
    let mut problems = Vec::new();
    for (page, md) in pages() {
        for (line, args) in command_lines(&md) {
            checked += 1;
            if let Err(e) = parses(&args) {
                problems.push(format!(
                    "{}:{line}: pixytrack {}: {e}",
                    page.display(),
                    args.join(" ")
                ));
            }
        }
    }
    assert!(checked >= 30, "{checked} command lines");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

// ---- (e) links ---------------------------------------------------------------------------

/// The heading ids of a page, as mdBook (and GitHub) make them: lower case, spaces to `-`,
/// other punctuation dropped; a repeated id gets `-1`, `-2`, ...
fn anchors(md: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for (_, l) in prose(md) {
        let Some(h) = l.strip_prefix('#') else {
            continue;
        };
        let text = h.trim_start_matches('#').trim();
        let id: String = text
            .chars()
            .filter_map(|c| {
                if c.is_alphanumeric() || c == '_' || c == '-' {
                    Some(c.to_ascii_lowercase())
                } else if c.is_whitespace() {
                    Some('-')
                } else {
                    None
                }
            })
            .collect();
        let n = seen.entry(id.clone()).or_insert(0);
        out.insert(if *n == 0 {
            id.clone()
        } else {
            format!("{id}-{n}")
        });
        *n += 1;
    }
    out
}

/// The link and image targets of a line: `[text](target)` and `![alt](target)`.
fn link_targets(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        let Some(end) = after.find(')') else { break };
        let t = after[..end]
            .split_whitespace()
            .next()
            .unwrap_or("")
            .to_string();
        out.push(t);
        rest = &after[end..];
    }
    out
}

/// Every relative link and image of the README and the book names a file that exists, and an
/// `#anchor` a heading of that page; every chapter file is in `SUMMARY.md`.
#[test]
fn every_relative_link_and_image_resolves() {
    let mut problems = Vec::new();
    let mut checked = 0;
    for (page, md) in pages() {
        let dir = page.parent().unwrap();
        for (n, l) in prose(&md) {
            // Code spans hold no links.
            for t in link_targets(&without_spans(l)) {
                if t.starts_with("http://") || t.starts_with("https://") || t.starts_with("mailto:")
                {
                    continue;
                }
                checked += 1;
                let (file, anchor) = match t.split_once('#') {
                    Some((f, a)) => (f, Some(a)),
                    None => (t.as_str(), None),
                };
                let target = if file.is_empty() {
                    page.clone()
                } else {
                    dir.join(file)
                };
                if !target.exists() {
                    problems.push(format!("{}:{n}: {t}: no such file", page.display()));
                    continue;
                }
                if let Some(a) = anchor {
                    if target.extension().is_some_and(|e| e == "md")
                        && !anchors(&read(&target)).contains(a)
                    {
                        problems.push(format!("{}:{n}: {t}: no such heading", page.display()));
                    }
                }
            }
        }
    }
    assert!(checked >= 20, "{checked} links");
    // Every chapter is reachable from the book's table of contents.
    let summary = chapter("SUMMARY.md");
    let listed: BTreeSet<String> = summary.lines().flat_map(link_targets).collect();
    for (page, _) in pages().iter().skip(1) {
        let name = page.file_name().unwrap().to_string_lossy().to_string();
        if name != "SUMMARY.md" && !listed.contains(&name) {
            problems.push(format!("{name}: not in SUMMARY.md"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The README stays a landing page (at most 250 lines, pictures first), says how to render
/// the book, and gives the test command that `.ci/run` runs, exactly.
#[test]
fn the_readme_is_short_and_gives_the_ci_test_command() {
    let readme = read(&root().join("README.md"));
    let n = readme.lines().count();
    assert!(n <= 250, "README.md has {n} lines");
    let first_picture = readme.find("![").expect("a picture");
    let first_block = readme.find("```").expect("a code block");
    assert!(
        first_picture < first_block,
        "pictures come before the commands"
    );
    assert!(readme.contains("mdbook build docs"));
    let test_cmd = "cargo test --release";
    assert!(
        blocks(&readme)
            .iter()
            .any(|b| b.text.lines().any(|l| l.trim().starts_with(test_cmd)
                && l.trim()[test_cmd.len()..]
                    .trim_start()
                    .starts_with(['#', '\n'])
                || l.trim() == test_cmd)),
        "the README's test command"
    );
    let ci = read(&root().join(".ci/run"));
    assert!(
        ci.lines().any(|l| l.trim() == test_cmd),
        ".ci/run runs `{test_cmd}`"
    );
}

// ---- pictures ------------------------------------------------------------------------------

/// The three Pixy2 views of paper-fig5 with the line program's vectors, over the overview, as
/// a video frame shows them: rendered by the renderer `pixytrack render` uses, the vectors
/// from the line program on those very frames. Saved under the test scratch folder; with
/// `UPDATE_DOCS=1` also as the book's picture (`docs/src/pictures/views.png`, which
/// `docs/pictures.sh` regenerates).
#[test]
fn picture_of_the_three_views() {
    use pixytrack::config::Scenario;
    use pixytrack::output::compose::{compose_frame, InsetOverlay, MAIN_VECTOR_RGBA};
    use pixytrack::render::AdapterPreference;
    // The pose after 6 s of the shipped scenario (ideal sensing to get there quickly; the
    // views are rendered with the shipped Pixy2 camera model).
    let sc = Scenario::builtin("paper-fig5", &["sensors.model=geometric".into()]).unwrap();
    let t = 6.0;
    let frames =
        pixytrack::run::render_frames(&sc, &[t], AdapterPreference::from_env().unwrap()).unwrap();
    let get = |n: &str| {
        frames
            .iter()
            .find(|(k, _)| k.ends_with(n))
            .unwrap_or_else(|| panic!("{n} not rendered"))
            .1
            .clone()
    };
    let views = [get("-pixy1"), get("-pixy2"), get("-pixy3")];
    let overview = get("-overview");
    let mut overlays: [InsetOverlay; 3] = Default::default();
    for (i, v) in views.iter().enumerate() {
        // The line program on this frame, held for a few frames so its trackers settle.
        let work = pixytrack::vision::WorkingImage::from_decoded(image::DynamicImage::ImageRgba8(
            v.clone(),
        ))
        .unwrap();
        let feats =
            pixytrack::vision::extract_images(&vec![work; 8], &sc.sensors.pixy, sc.sensors.rate)
                .unwrap();
        let f = feats.last().unwrap();
        let v4 = |v: &pixytrack::vision::Vector| {
            [
                f32::from(v.x0),
                f32::from(v.y0),
                f32::from(v.x1),
                f32::from(v.y1),
            ]
        };
        assert!(f.main.is_some(), "sensor {} sees no line at {t} s", i + 1);
        overlays[i] = InsetOverlay {
            vectors: f.vectors.iter().map(v4).collect(),
            main: f.main.as_ref().map(v4),
            intersections: f
                .intersections
                .iter()
                .map(|p| [f32::from(p.x), f32::from(p.y)])
                .collect(),
            valid: true,
        };
    }
    let caption = format!("paper-fig5 at t = {t} s: the three Pixy2 views and their vectors");
    let pic = compose_frame(&overview, &views, &overlays, &caption);
    let red = pic.pixels().filter(|p| **p == MAIN_VECTOR_RGBA).count();
    assert!(red > 60, "{red} main-vector pixels");
    let file = Path::new(env!("CARGO_TARGET_TMPDIR")).join("views.png");
    pic.save(&file).unwrap();
    if std::env::var("UPDATE_DOCS").as_deref() == Ok("1") {
        let docs = book().join("pictures/views.png");
        std::fs::create_dir_all(docs.parent().unwrap()).unwrap();
        pic.save(&docs).unwrap();
    }
}
