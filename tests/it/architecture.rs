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

/// The library code of a file: comments and the contents of string and character literals
/// dropped, and every item marked `#[cfg(test)]` left out (unit tests may use any module).
fn library_code(text: &str) -> String {
    drop_test_items(&strip_comments_and_literals(text))
}

/// `text` without its comments (line, doc and block comments) and with every string, raw
/// string and character literal emptied, so that braces and paths inside them are not code.
fn strip_comments_and_literals(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    while i < c.len() {
        let at = |i: usize, k: usize| c.get(i + k).copied();
        match c[i] {
            '/' if at(i, 1) == Some('/') => {
                while i < c.len() && c[i] != '\n' {
                    i += 1;
                }
            }
            '/' if at(i, 1) == Some('*') => {
                let mut depth = 0usize;
                while i < c.len() {
                    if c[i] == '/' && at(i, 1) == Some('*') {
                        depth += 1;
                        i += 2;
                    } else if c[i] == '*' && at(i, 1) == Some('/') {
                        depth -= 1;
                        i += 2;
                        if depth == 0 {
                            break;
                        }
                    } else {
                        i += 1;
                    }
                }
                out.push(' ');
            }
            '"' => {
                i += 1;
                while i < c.len() && c[i] != '"' {
                    i += if c[i] == '\\' { 2 } else { 1 };
                }
                i += 1;
                out.push_str("\"\"");
            }
            'r' if !out
                .chars()
                .next_back()
                .is_some_and(|p| ident(p) && p != 'b')
                && matches!(at(i, 1), Some('"') | Some('#')) =>
            {
                let mut k = 1;
                while at(i, k) == Some('#') {
                    k += 1;
                }
                if at(i, k) != Some('"') {
                    out.push('r');
                    i += 1;
                    continue;
                }
                let hashes = k - 1;
                i += k + 1;
                while i < c.len() {
                    if c[i] == '"' && (1..=hashes).all(|h| c.get(i + h) == Some(&'#')) {
                        i += hashes + 1;
                        break;
                    }
                    i += 1;
                }
                out.push_str("\"\"");
            }
            '\'' if at(i, 1) == Some('\\') => {
                i += 2;
                while i < c.len() && c[i] != '\'' {
                    i += 1;
                }
                i += 1;
                out.push_str("' '");
            }
            '\'' if at(i, 2) == Some('\'') => {
                i += 3;
                out.push_str("' '");
            }
            ch => {
                out.push(ch);
                i += 1;
            }
        }
    }
    out
}

/// `code` (already without comments and literals) without the items marked `#[cfg(test)]`:
/// each such attribute and the item after it, to its closing brace or semicolon.
fn drop_test_items(code: &str) -> String {
    const ATTR: &str = "#[cfg(test)]";
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(i) = rest.find(ATTR) {
        out.push_str(&rest[..i]);
        rest = &rest[i + ATTR.len()..];
        let (mut braces, mut nest) = (0usize, 0usize);
        let mut end = rest.len();
        for (k, ch) in rest.char_indices() {
            match ch {
                '{' => braces += 1,
                '}' => {
                    braces = braces.saturating_sub(1);
                    if braces == 0 {
                        end = k + 1;
                        break;
                    }
                }
                '(' | '[' => nest += 1,
                ')' | ']' => nest = nest.saturating_sub(1),
                ';' if braces == 0 && nest == 0 => {
                    end = k + 1;
                    break;
                }
                _ => {}
            }
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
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

// ---------------------------------------------------------------------------------------
// Imports between files: inside a module, a file's imports point only down, so there is no
// circle of files (`a.rs` uses `b.rs` which uses `a.rs`). An import is the file a path names:
// `super::pid::PidController` imports `pid.rs`. A module's own file (`mod.rs`, or `name.rs`
// beside `name/`) declares its children and is their facade, so imports between a file and
// its ancestors are not edges, and an item reached through the facade (`super::Controller`,
// re-exported there) counts as an import of the module, not of the file defining it.
// ---------------------------------------------------------------------------------------

/// A `use` binding: the name bound and the path it stands for, as written.
type Binding = (String, Vec<String>);

/// One source file of the file graph.
struct SourceFile {
    /// Its path under `src/`, `/`-separated.
    name: String,
    /// Its module path: `["config", "validate"]` for `config/validate.rs`, `["config"]` for
    /// `config/mod.rs` (or `config.rs`), `[]` for `lib.rs`.
    module: Vec<String>,
    /// Its `use` bindings.
    uses: Vec<Binding>,
    /// Every path the file names: the paths of its `use` items and the `crate::`,
    /// `super::`, `self::` and `pixytrack::` paths in its code.
    paths: Vec<Vec<String>>,
}

/// The module path of a file under `src/` (`main.rs`, the binary's root, gives `None`).
fn module_path(name: &str) -> Option<Vec<String>> {
    let stem = name.strip_suffix(".rs")?;
    let mut parts: Vec<String> = stem.split('/').map(str::to_string).collect();
    match parts.last().map(String::as_str) {
        Some("main") if parts.len() == 1 => return None,
        Some("lib") if parts.len() == 1 => parts.clear(),
        Some("mod") => {
            parts.pop();
        }
        _ => {}
    }
    Some(parts)
}

/// The tokens of a piece of code that paths are made of: identifiers, `::`, `{`, `}`, `,`,
/// `*` and `;`; any other character ends the current token and is dropped as `.`.
fn path_tokens(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let c: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        if ch.is_alphanumeric() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            out.push(c[start..i].iter().collect());
            continue;
        }
        if ch == ':' && c.get(i + 1) == Some(&':') {
            out.push("::".to_string());
            i += 2;
            continue;
        }
        if ch.is_whitespace() {
            i += 1;
            continue;
        }
        out.push(match ch {
            '{' | '}' | ',' | '*' | ';' => ch.to_string(),
            _ => ".".to_string(),
        });
        i += 1;
    }
    out
}

/// Expands the use tree starting at `tokens[*pos]` under `prefix` into `(binding, path)`
/// pairs (a glob binds `*`), leaving `*pos` after the tree.
fn expand_use_tree(
    tokens: &[String],
    pos: &mut usize,
    prefix: Vec<String>,
    out: &mut Vec<Binding>,
) {
    let tok = |p: usize| tokens.get(p).map(String::as_str).unwrap_or(";");
    let mut path = prefix;
    loop {
        match tok(*pos) {
            "{" => {
                *pos += 1;
                while !matches!(tok(*pos), "}" | ";") {
                    expand_use_tree(tokens, pos, path.clone(), out);
                    if tok(*pos) == "," {
                        *pos += 1;
                    }
                }
                if tok(*pos) == "}" {
                    *pos += 1;
                }
                return;
            }
            "*" => {
                *pos += 1;
                out.push(("*".to_string(), path));
                return;
            }
            "::" => *pos += 1,
            t if t.chars().all(|ch| ch.is_alphanumeric() || ch == '_') => {
                *pos += 1;
                // `a::{self, ..}` binds `a`.
                if t != "self" || path.is_empty() {
                    path.push(t.to_string());
                }
                if tok(*pos) == "::" {
                    continue;
                }
                let mut binding = path.last().cloned().unwrap_or_default();
                if tok(*pos) == "as" {
                    binding = tok(*pos + 1).to_string();
                    *pos += 2;
                }
                out.push((binding, path));
                return;
            }
            _ => return,
        }
    }
}

/// The `use` bindings and the named paths of a file's library code.
fn file_paths(code: &str) -> (Vec<Binding>, Vec<Vec<String>>) {
    let tokens = path_tokens(code);
    let mut uses = Vec::new();
    let mut paths = Vec::new();
    let mut i = 0;
    while i < tokens.len() {
        let t = tokens[i].as_str();
        let after_sep = i == 0 || tokens[i - 1] != "::";
        if t == "use" {
            let mut pos = i + 1;
            let mut tree = Vec::new();
            expand_use_tree(&tokens, &mut pos, Vec::new(), &mut tree);
            for (binding, path) in tree {
                paths.push(path.clone());
                uses.push((binding, path));
            }
            i = pos.max(i + 1);
        } else if after_sep && matches!(t, "crate" | "super" | "self" | "pixytrack") {
            let mut path = vec![t.to_string()];
            let mut k = i + 1;
            while tokens.get(k).map(String::as_str) == Some("::")
                && tokens
                    .get(k + 1)
                    .is_some_and(|n| n.chars().all(|ch| ch.is_alphanumeric() || ch == '_'))
            {
                path.push(tokens[k + 1].clone());
                k += 2;
            }
            paths.push(path);
            i = k;
        } else {
            i += 1;
        }
    }
    (uses, paths)
}

/// The file graph of a set of sources (`(path under src/, text)`): its files and, for each,
/// the files it imports (indices into the first).
fn file_graph(sources: &[(String, String)]) -> (Vec<SourceFile>, Vec<BTreeSet<usize>>) {
    let files: Vec<SourceFile> = sources
        .iter()
        .filter_map(|(name, text)| {
            let module = module_path(name)?;
            let (uses, paths) = file_paths(&library_code(text));
            Some(SourceFile {
                name: name.clone(),
                module,
                uses,
                paths,
            })
        })
        .collect();
    let by_module: BTreeMap<&[String], usize> = files
        .iter()
        .enumerate()
        .map(|(i, f)| (f.module.as_slice(), i))
        .collect();
    let module_file = |m: &[String]| by_module.get(m).copied();

    // A path as written in `file`, made absolute (`None`: an external crate or std).
    fn absolute(
        file: &SourceFile,
        path: &[String],
        is_module: &dyn Fn(&[String]) -> bool,
    ) -> Option<Vec<String>> {
        let first = path.first()?;
        let (mut base, rest) = match first.as_str() {
            "crate" | "pixytrack" => (Vec::new(), &path[1..]),
            "self" => (file.module.clone(), &path[1..]),
            "super" => {
                let mut base = file.module.clone();
                let mut k = 0;
                while path.get(k).map(String::as_str) == Some("super") {
                    base.pop();
                    k += 1;
                }
                (base, &path[k..])
            }
            name => {
                let mut child = file.module.clone();
                child.push(name.to_string());
                if is_module(&child) {
                    (file.module.clone(), path)
                } else {
                    let (_, bound) = file.uses.iter().find(|(b, p)| b == name && p.len() > 1)?;
                    if bound.first() == Some(first) {
                        return None;
                    }
                    let mut whole = bound.clone();
                    whole.extend_from_slice(&path[1..]);
                    return absolute(file, &whole, is_module);
                }
            }
        };
        base.extend_from_slice(rest);
        Some(base)
    }

    let is_module = |m: &[String]| by_module.contains_key(m);
    let is_ancestor = |a: &[String], b: &[String]| a.len() <= b.len() && b[..a.len()] == *a;
    let mut edges = vec![BTreeSet::new(); files.len()];
    for (from, file) in files.iter().enumerate() {
        for path in &file.paths {
            let Some(abs) = absolute(file, path, &is_module) else {
                continue;
            };
            // The deepest module the path names is the file it imports.
            let mut module: Vec<String> = Vec::new();
            for seg in abs {
                module.push(seg);
                if !is_module(&module) {
                    module.pop();
                    break;
                }
            }
            let target = module_file(&module).expect("a module has a file");
            let (a, b) = (&file.module, &files[target].module);
            if target != from && !is_ancestor(a, b) && !is_ancestor(b, a) {
                edges[from].insert(target);
            }
        }
    }
    (files, edges)
}

/// The circles of a file graph: each strongly connected set of two or more files, named as
/// `a.rs <-> b.rs` with the imports that close it.
fn import_circles(files: &[SourceFile], edges: &[BTreeSet<usize>]) -> Vec<String> {
    // Tarjan's strongly connected components.
    struct Tarjan<'a> {
        edges: &'a [BTreeSet<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        components: Vec<Vec<usize>>,
    }
    impl Tarjan<'_> {
        fn visit(&mut self, v: usize) {
            self.index[v] = Some(self.next);
            self.low[v] = self.next;
            self.next += 1;
            self.stack.push(v);
            self.on_stack[v] = true;
            for &w in self.edges[v].iter() {
                match self.index[w] {
                    None => {
                        self.visit(w);
                        self.low[v] = self.low[v].min(self.low[w]);
                    }
                    Some(iw) if self.on_stack[w] => self.low[v] = self.low[v].min(iw),
                    Some(_) => {}
                }
            }
            if Some(self.low[v]) == self.index[v] {
                let mut component = Vec::new();
                while let Some(w) = self.stack.pop() {
                    self.on_stack[w] = false;
                    component.push(w);
                    if w == v {
                        break;
                    }
                }
                self.components.push(component);
            }
        }
    }
    let n = files.len();
    let mut t = Tarjan {
        edges,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: Vec::new(),
        next: 0,
        components: Vec::new(),
    };
    for v in 0..n {
        if t.index[v].is_none() {
            t.visit(v);
        }
    }
    let mut circles: Vec<String> = t
        .components
        .into_iter()
        .filter(|c| c.len() > 1)
        .map(|mut c| {
            c.sort_by(|a, b| files[*a].name.cmp(&files[*b].name));
            let names: Vec<&str> = c.iter().map(|&v| files[v].name.as_str()).collect();
            let inner: Vec<String> = c
                .iter()
                .flat_map(|&v| {
                    edges[v]
                        .iter()
                        .filter(|w| c.contains(w))
                        .map(move |&w| format!("{} -> {}", files[v].name, files[w].name))
                })
                .collect();
            format!("{} ({})", names.join(" <-> "), inner.join(", "))
        })
        .collect();
    circles.sort();
    circles
}

/// Every `.rs` file under `src/`: its path under `src/` and its text.
fn sources() -> Vec<(String, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    files
        .into_iter()
        .map(|f| {
            let rel = f.strip_prefix(&src).expect("under src");
            let name = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join("/");
            (name, std::fs::read_to_string(&f).expect("read source"))
        })
        .collect()
}

#[test]
fn no_import_circle_between_files() {
    let (files, edges) = file_graph(&sources());
    let circles = import_circles(&files, &edges);
    assert!(
        circles.is_empty(),
        "files that import each other (move what both need into a file below them):\n{}",
        circles.join("\n")
    );
}

#[test]
fn the_file_graph_reads_uses_paths_and_facades() {
    let src = |files: &[(&str, &str)]| -> Vec<String> {
        let owned: Vec<(String, String)> = files
            .iter()
            .map(|(n, t)| (n.to_string(), t.to_string()))
            .collect();
        let (files, edges) = file_graph(&owned);
        import_circles(&files, &edges)
    };
    // A circle through a `use` and an expression path.
    let got = src(&[
        ("lib.rs", "pub mod a;"),
        ("a/mod.rs", "mod x; mod y; pub use x::Thing;"),
        ("a/x.rs", "use super::y::Other; pub struct Thing;"),
        ("a/y.rs", "pub struct Other; fn f() { crate::a::x::Thing; }"),
    ]);
    assert_eq!(
        got,
        vec!["a/x.rs <-> a/y.rs (a/x.rs -> a/y.rs, a/y.rs -> a/x.rs)".to_string()]
    );
    // Grouped and aliased `use`s, `self::` and `super::super::` paths, a `name.rs` module.
    let got = src(&[
        ("lib.rs", "pub mod a;"),
        ("a.rs", "mod x; mod y; pub use self::x::{Thing as T};"),
        (
            "a/x.rs",
            "use super::{y::{self, z::Deep as D}}; pub struct Thing;",
        ),
        ("a/y.rs", "mod z;"),
        (
            "a/y/z.rs",
            "pub struct Deep; fn f() -> super::super::x::Thing { g() }",
        ),
    ]);
    assert_eq!(
        got,
        vec!["a/x.rs <-> a/y/z.rs (a/x.rs -> a/y/z.rs, a/y/z.rs -> a/x.rs)".to_string()],
    );
    // A parent and its children, comments, strings and test code make no circle.
    let got = src(&[
        ("lib.rs", "pub mod a;"),
        ("a/mod.rs", "mod x; mod y; pub use x::Thing; fn f() { y::g(); }"),
        ("a/x.rs", "use super::f; pub struct Thing; // super::y::g\n"),
        (
            "a/y.rs",
            "pub fn g() { let s = \"super::x::Thing\"; }\n#[cfg(test)]\nmod t { use super::super::x::Thing; }",
        ),
    ]);
    assert!(got.is_empty(), "{got:?}");
}

/// The library's sources (test code included: unit tests run among the harness's threads):
/// `src/` less the binary (`main.rs`, `cli/`), and the Python binding's Rust crate.
fn library_sources() -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = sources()
        .into_iter()
        .filter(|(name, _)| name != "main.rs" && !name.starts_with("cli/"))
        .collect();
    let binding = Path::new(env!("CARGO_MANIFEST_DIR")).join("bindings/python/src");
    let mut files = Vec::new();
    rust_files(&binding, &mut files);
    for f in files {
        let text = std::fs::read_to_string(&f).expect("read source");
        let rel = f.strip_prefix(&binding).expect("under the binding");
        out.push((format!("bindings/python/src/{}", rel.display()), text));
    }
    out
}

/// The calls that change a process's environment, as named in `code` (comments and literals
/// are not code).
fn environment_changes(code: &str) -> Vec<String> {
    path_tokens(&strip_comments_and_literals(code))
        .into_iter()
        .filter(|t| {
            matches!(
                t.as_str(),
                "set_var" | "remove_var" | "setenv" | "putenv" | "unsetenv"
            )
        })
        .collect()
}

#[test]
fn the_library_never_changes_its_environment() {
    // A library must not change its host's environment (and `set_var` is unsound while other
    // threads run): only the command's `main` may, before any thread starts.
    let found: Vec<String> = library_sources()
        .iter()
        .flat_map(|(name, text)| {
            environment_changes(text)
                .into_iter()
                .map(move |call| format!("{name}: {call}"))
        })
        .collect();
    assert!(
        found.is_empty(),
        "the library changes the environment: {found:?}"
    );
    // The Python package neither (its tests' conftest.py may, being the host there), but for
    // one assignment: `import pixytrack` points an unset XDG_RUNTIME_DIR at a private folder,
    // before the simulator starts a thread, as the command's `main` does (issue 28: the
    // package's callers see no driver warning).
    let package = Path::new(env!("CARGO_MANIFEST_DIR")).join("bindings/python/python/pixytrack");
    const QUIET: &str = "os.environ[\"XDG_RUNTIME_DIR\"] = path";
    for entry in std::fs::read_dir(&package).expect("read the Python package") {
        let path = entry.expect("dir entry").path();
        if path.extension().is_some_and(|e| e == "py") {
            let mut text = std::fs::read_to_string(&path).expect("read the Python source");
            if path.file_name().is_some_and(|n| n == "__init__.py") {
                assert_eq!(
                    text.matches(QUIET).count(),
                    1,
                    "{}: {QUIET}",
                    path.display()
                );
                text = text.replace(QUIET, "");
            }
            for bad in [
                "os.environ[",
                "environ.setdefault",
                "environ.update",
                "environ.pop",
                "putenv",
                "unsetenv",
            ] {
                assert!(!text.contains(bad), "{}: {bad}", path.display());
            }
        }
    }
}

#[test]
fn the_environment_check_reads_calls_not_comments() {
    let code = "// std::env::set_var in a comment\nlet s = \"remove_var\";\nstd::env::set_var(\"A\", \"1\");";
    assert_eq!(environment_changes(code), vec!["set_var".to_string()]);
    assert!(environment_changes("cmd.env(\"A\", \"1\"); let set_variable = 1;").is_empty());
}
