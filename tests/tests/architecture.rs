//! The architecture's rules, checked on the source: no import circle between
//! the files of any crate (a file that uses another, through `crate::` or
//! `super::`, must not be used back, directly or around a loop), test modules
//! aside. A parent `mod.rs` naming its children is a declaration, not a use.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use regex::Regex;

/// The workspace's crates with a `src/`.
const CRATES: &[&str] = &[
    "physics", "scene", "protocol", "flags", "server", "client", "tests",
];

/// A file's module path within its crate (`core/mod.rs` is `["core"]`).
type ModPath = Vec<String>;

fn module_path(src: &Path, file: &Path) -> ModPath {
    let rel = file.strip_prefix(src).expect("under src");
    let mut parts: Vec<String> = rel
        .with_extension("")
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// `text` without `#[cfg(test)] mod NAME { ... }` blocks and line comments.
fn without_tests(text: &str) -> String {
    let start =
        Regex::new(r"#\[cfg\(test\)\]\s*(pub(\(crate\))?\s+)?mod\s+\w+\s*\{").expect("regex");
    let mut out = String::new();
    let mut rest = text;
    while let Some(m) = start.find(rest) {
        out.push_str(&rest[..m.start()]);
        let mut depth = 1;
        let mut end = m.end();
        for (i, c) in rest[m.end()..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                _ => {}
            }
            if depth == 0 {
                end = m.end() + i + 1;
                break;
            }
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    out.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The file-to-file uses of one crate.
fn uses(src: &Path) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<ModPath> = files.iter().map(|f| module_path(src, f)).collect();
    let path = Regex::new(r"\b(crate|super)((?:::\w+)+)").expect("regex");
    let mut graph = BTreeMap::new();
    for file in &files {
        let here = module_path(src, file);
        let text = without_tests(&std::fs::read_to_string(file).expect("readable"));
        let mut targets = BTreeSet::new();
        for m in path.captures_iter(&text) {
            let mut segments: Vec<&str> = m[2].split("::").skip(1).collect();
            let mut base = if &m[1] == "crate" {
                Vec::new()
            } else {
                here[..here.len().saturating_sub(1)].to_vec()
            };
            while segments.first() == Some(&"super") {
                base.pop();
                segments.remove(0);
            }
            // The longest prefix that is a file of the crate.
            for n in (0..=segments.len()).rev() {
                let mut candidate = base.clone();
                candidate.extend(segments[..n].iter().map(|s| s.to_string()));
                if modules.contains(&candidate) {
                    if candidate != here {
                        targets.insert(candidate);
                    }
                    break;
                }
            }
        }
        graph.insert(here, targets);
    }
    graph
}

/// The strongly connected components with more than one file (Tarjan).
fn circles(graph: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> Vec<Vec<ModPath>> {
    struct State<'a> {
        graph: &'a BTreeMap<ModPath, BTreeSet<ModPath>>,
        index: BTreeMap<&'a ModPath, usize>,
        low: BTreeMap<&'a ModPath, usize>,
        stack: Vec<&'a ModPath>,
        on_stack: BTreeSet<&'a ModPath>,
        found: Vec<Vec<ModPath>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a ModPath) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on_stack.insert(v);
        for w in s.graph.get(v).into_iter().flatten() {
            if !s.index.contains_key(w) {
                visit(s, w);
                let low = s.low[v].min(s.low[w]);
                s.low.insert(v, low);
            } else if s.on_stack.contains(w) {
                let low = s.low[v].min(s.index[w]);
                s.low.insert(v, low);
            }
        }
        if s.low[v] == s.index[v] {
            let mut component = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack.remove(w);
                component.push(w.clone());
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                s.found.push(component);
            }
        }
    }
    let mut state = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        found: Vec::new(),
    };
    for v in graph.keys() {
        if !state.index.contains_key(v) {
            visit(&mut state, v);
        }
    }
    state.found
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace")
        .to_path_buf()
}

#[test]
fn no_crate_has_an_import_circle() {
    let mut found = Vec::new();
    for krate in CRATES {
        let src = workspace().join(krate).join("src");
        for circle in circles(&uses(&src)) {
            let names: Vec<String> = circle.iter().map(|m| m.join("/")).collect();
            found.push(format!("{krate}: {}", names.join(" <-> ")));
        }
    }
    assert!(found.is_empty(), "import circles:\n{}", found.join("\n"));
}

#[test]
fn the_checker_sees_a_circle() {
    // Two files that use each other, and one that only uses: one circle.
    let dir = quiver_tests::scratch_dir("architecture");
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("a")).expect("dirs");
    std::fs::write(src.join("lib.rs"), "mod a;\nmod c;\n").expect("lib");
    std::fs::write(src.join("a/mod.rs"), "mod b;\nuse crate::c::X;\n").expect("a");
    std::fs::write(
        src.join("a/b.rs"),
        "use super::Y;\n#[cfg(test)]\nmod tests { use crate::c::Z; }\n",
    )
    .expect("b");
    std::fs::write(src.join("c.rs"), "use crate::a::b::W;\n").expect("c");
    let found = circles(&uses(&src));
    assert_eq!(found.len(), 1, "{found:?}");
    let mut names: Vec<String> = found[0].iter().map(|m| m.join("/")).collect();
    names.sort();
    assert_eq!(names, ["a", "a/b", "c"]);
}
