//! The module map of ARCHITECTURE.md, checked: every top-level module of `src/` may import
//! only the modules below it in [`LAYERS`], so there are no import cycles and the bottom
//! layers (`geometry`, `pixy2`, `vision`, `render`) never reach up into control or output.
//! Test-only code (after `#[cfg(test)]`) is not part of the map.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Top-level modules, lowest layer first. A module may import only modules listed before it.
/// Keep this in step with the table in ARCHITECTURE.md.
const LAYERS: &[&str] = &[
    "stop", "geometry", "pixy2", "vision", "input", "config", "track", "faults", "estimate",
    "control", "plant", "render", "scene", "sensing", "output", "sim", "run", "check", "sweep",
    "cli",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read src dir") {
        let path = entry.expect("dir entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The library code of a file: line comments dropped, and nothing from the first
/// `#[cfg(test)]` on (unit tests may use any module).
fn library_code(text: &str) -> String {
    let body = match text.find("#[cfg(test)]") {
        Some(i) => &text[..i],
        None => text,
    };
    body.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Names of the top-level modules a piece of code reaches through `crate::` (or, for the
/// binary's CLI, `pixytrack::`).
fn imported_modules(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before_ok = i == 0
            || !rest[..i]
                .chars()
                .next_back()
                .is_some_and(|c| c.is_alphanumeric() || c == '_');
        rest = &rest[i + prefix.len()..];
        if !before_ok {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a::X, b, c::{..}}`: the first path segment of each top-level item.
            let mut depth = 0usize;
            let mut item = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.insert(first_segment(&item));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 {
                    item.push(c);
                }
            }
            out.insert(first_segment(&item));
        } else {
            out.insert(first_segment(rest));
        }
    }
    out.retain(|m| !m.is_empty() && m != "self");
    out
}

fn first_segment(s: &str) -> String {
    s.trim()
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}

/// Module -> the modules it imports, for every top-level module of `src/`.
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in files {
        let rel = file.strip_prefix(&src).expect("under src");
        let first = rel.components().next().expect("a component");
        let top = first
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let code = library_code(&std::fs::read_to_string(&file).expect("read source"));
        let prefix = if top == "cli" {
            "pixytrack::"
        } else {
            "crate::"
        };
        let deps = graph.entry(top.clone()).or_default();
        for m in imported_modules(&code, prefix) {
            if m != top {
                deps.insert(m);
            }
        }
    }
    graph
}

#[test]
fn every_module_is_in_the_layer_table() {
    let graph = module_graph();
    let missing: Vec<_> = graph
        .keys()
        .filter(|m| !LAYERS.contains(&m.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "modules missing from LAYERS (and from ARCHITECTURE.md): {missing:?}"
    );
}

#[test]
fn modules_import_only_lower_layers() {
    let graph = module_graph();
    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let mut violations = Vec::new();
    for (module, deps) in &graph {
        let Some(r) = rank(module) else { continue };
        for dep in deps {
            match rank(dep) {
                Some(d) if d < r => {}
                Some(_) => violations.push(format!("{module} -> {dep}")),
                None => violations.push(format!("{module} -> {dep} (unknown module)")),
            }
        }
    }
    assert!(
        violations.is_empty(),
        "imports against the layer order (a cycle or an upward dependency): {violations:?}"
    );
}

#[test]
fn the_import_scanner_reads_grouped_and_nested_paths() {
    let code = "use crate::{config::{Scenario, Floor}, track, vision::Pixy};\n\
                let x = crate::plant::create(&sc); notcrate::fake; my_crate::other;";
    let got = imported_modules(code, "crate::");
    let want: BTreeSet<String> = ["config", "track", "vision", "plant"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(got, want);
}

#[test]
fn test_code_and_comments_are_not_part_of_the_map() {
    let text = "use crate::config; // crate::sweep in a comment\n#[cfg(test)]\nmod tests { use crate::run; }";
    let got = imported_modules(&library_code(text), "crate::");
    assert_eq!(
        got.into_iter().collect::<Vec<_>>(),
        vec!["config".to_string()]
    );
}
