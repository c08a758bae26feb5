//! No import circle between the files of any crate: if `a.rs` names something of `b.rs`
//! (a `use`, or a `crate::`/`super::`/`self::` path in code), `b.rs` names nothing of `a.rs`,
//! directly or through other files. A circle means two files are one concept split in two, or
//! that a shared piece wants a file of its own.
//!
//! A path is resolved to the file that defines its item: through the deepest module that has
//! a file, then through that module's `pub use` re-exports (so a `mod.rs` that only lists
//! exports is never a hub that closes circles). Test code is left out: `tests.rs` modules and
//! everything after a file's `#[cfg(test)]`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

mod common;

/// A module path inside one crate root, `[]` for the root itself.
type Module = Vec<String>;

/// The modules of one crate root (a library, or one binary) and their source.
struct Tree {
    files: BTreeMap<Module, (PathBuf, String)>,
}

/// Rust source without comments, string and character contents, and test code.
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]") {
        Some(at) => &text[..at],
        None => text,
    };
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let rest = &text[i..];
        if rest.starts_with("//") {
            i += rest.find('\n').unwrap_or(rest.len());
        } else if rest.starts_with("/*") {
            let mut depth = 0;
            while i < b.len() {
                if text[i..].starts_with("/*") {
                    depth += 1;
                    i += 2;
                } else if text[i..].starts_with("*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if let Some(hashes) = raw_string_start(rest) {
            let close = format!("\"{}", "#".repeat(hashes));
            let body = hashes + 2;
            i += body
                + rest[body..]
                    .find(&close)
                    .map_or(rest.len() - body, |e| e + close.len());
            out.push_str("\"\"");
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && char_literal_len(rest).is_some() {
            i += char_literal_len(rest).unwrap();
            out.push_str("' '");
        } else {
            let c = rest.chars().next().unwrap();
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

/// `r"` -> 0, `r#"` -> 1, ...; `None` when `s` does not open a raw string.
fn raw_string_start(s: &str) -> Option<usize> {
    let s = s.strip_prefix('b').unwrap_or(s).strip_prefix('r')?;
    let hashes = s.len() - s.trim_start_matches('#').len();
    s[hashes..].starts_with('"').then_some(hashes)
}

/// The length of a character literal at the start of `s` (`'a'`, `'\n'`, `'\u{1F600}'`), or
/// `None` for a lifetime.
fn char_literal_len(s: &str) -> Option<usize> {
    let body = &s[1..];
    if let Some(escaped) = body.strip_prefix('\\') {
        let end = escaped.find('\'')?;
        return Some(end + 3);
    }
    let c = body.chars().next()?;
    body[c.len_utf8()..]
        .starts_with('\'')
        .then(|| c.len_utf8() + 2)
}

impl Tree {
    /// The crate roots under `src`: the library (or `main.rs`) and each binary of `src/bin/`.
    fn roots(src: &Path) -> Vec<Tree> {
        let mut roots = vec![Tree::read(src, &|p| !p.starts_with(src.join("bin")))];
        if let Ok(bins) = std::fs::read_dir(src.join("bin")) {
            for bin in bins.map(Result::unwrap).map(|e| e.path()) {
                if bin.is_dir() {
                    roots.push(Tree::read(&bin, &|_| true));
                }
            }
        }
        roots
    }

    fn read(dir: &Path, keep: &dyn Fn(&Path) -> bool) -> Tree {
        let mut paths = Vec::new();
        rust_files(dir, &mut paths);
        let mut files = BTreeMap::new();
        for path in paths.into_iter().filter(|p| keep(p)) {
            let rel = path.strip_prefix(dir).unwrap().with_extension("");
            let mut module: Module = rel.iter().map(|s| s.to_string_lossy().into()).collect();
            if matches!(
                module.last().map(String::as_str),
                Some("mod" | "lib" | "main")
            ) {
                module.pop();
            }
            if module.last().is_some_and(|m| m == "tests") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            files.insert(module, (path, code_of(&text)));
        }
        Tree { files }
    }

    /// The file that defines what `path` names, seen from `from`; `None` for other crates,
    /// std, and items of `from` itself.
    fn resolve(&self, from: &Module, path: &[String], depth: usize) -> Option<&PathBuf> {
        let (mut module, rest) = match path.first()?.as_str() {
            "crate" => (Vec::new(), &path[1..]),
            "self" => (from.clone(), &path[1..]),
            "super" => {
                let supers = path.iter().take_while(|s| *s == "super").count();
                let keep = from.len().checked_sub(supers)?;
                (from[..keep].to_vec(), &path[supers..])
            }
            _ => (from.clone(), path),
        };
        let mut rest = rest.iter();
        let mut item = None;
        for segment in rest.by_ref() {
            let mut child = module.clone();
            child.push(segment.clone());
            if self.files.contains_key(&child) {
                module = child;
            } else {
                item = Some(segment);
                break;
            }
        }
        if module == *from && item.is_some() && path[0] != "crate" {
            return None; // a local item, another crate or std
        }
        let (file, code) = self.files.get(&module)?;
        match item {
            Some(item) if depth < 8 => self
                .reexport(code, item)
                .and_then(|target| self.resolve(&module, &target, depth + 1))
                .or(Some(file)),
            _ => Some(file),
        }
    }

    /// The path that a `pub use` in `code` re-exports as `item`.
    fn reexport(&self, code: &str, item: &str) -> Option<Vec<String>> {
        use_statements(code, true)
            .into_iter()
            .flat_map(|tree| expand(&tree))
            .find(|(path, name)| name == item && path.last().is_some_and(|l| l != "*"))
            .map(|(path, _)| path)
    }

    /// Every path `file` names: its `use` trees expanded, and `crate::`/`super::`/`self::`
    /// paths in its code.
    fn named_paths(code: &str) -> Vec<Vec<String>> {
        let mut paths: Vec<Vec<String>> = use_statements(code, false)
            .into_iter()
            .flat_map(|tree| expand(&tree))
            // A glob (`use super::*`) names the module it reads.
            .map(|(mut path, _)| {
                path.retain(|s| s != "*");
                path
            })
            .filter(|p| !p.is_empty())
            .collect();
        let b = code.as_bytes();
        for start in ["crate::", "super::", "self::"] {
            for (at, _) in code.match_indices(start) {
                let before = at.checked_sub(1).map(|i| b[i]);
                if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_' || c == b'$') {
                    continue;
                }
                let end = code[at..]
                    .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                    .map_or(code.len(), |e| at + e);
                if matches!(b.get(end), Some(b'{' | b'*')) {
                    continue; // a `use` tree, expanded above
                }
                let segments = code[at..end].split("::").filter(|s| !s.is_empty());
                paths.push(segments.map(String::from).collect());
            }
        }
        paths
    }

    /// file -> the files it names.
    fn edges(&self) -> BTreeMap<&PathBuf, BTreeSet<&PathBuf>> {
        let mut edges = BTreeMap::new();
        for (module, (file, code)) in &self.files {
            let targets = Tree::named_paths(code)
                .iter()
                .filter_map(|path| self.resolve(module, path, 0))
                .filter(|target| *target != file)
                .collect();
            edges.insert(file, targets);
        }
        edges
    }
}

/// The trees of the `use` statements in `code` (`a::{b, c::D as E}`), only `pub` ones if
/// `public`.
fn use_statements(code: &str, public: bool) -> Vec<String> {
    let b = code.as_bytes();
    let mut trees = Vec::new();
    for (at, _) in code.match_indices("use ") {
        if at > 0 && (b[at - 1].is_ascii_alphanumeric() || b[at - 1] == b'_') {
            continue;
        }
        let Some(end) = code[at..].find(';') else {
            continue;
        };
        let before = code[..at].trim_end();
        let before = match before.strip_suffix(')') {
            Some(b) => b.rsplit_once('(').map_or(b, |(head, _)| head),
            None => before,
        };
        let is_pub = before.ends_with("pub");
        if is_pub || !public {
            let tree = &code[at + 4..at + end];
            trees.push(tree.split_whitespace().collect::<Vec<_>>().join(" "));
        }
    }
    trees
}

/// `a::{b, c::D as E}` -> `[([a, b], b), ([a, c, D], E)]`.
fn expand(tree: &str) -> Vec<(Vec<String>, String)> {
    let tree = tree.trim();
    let Some(open) = tree.find('{') else {
        let (path, alias) = match tree.split_once(" as ") {
            Some((p, a)) => (p.trim(), Some(a.trim())),
            None => (tree, None),
        };
        let segments: Vec<String> = path.split("::").map(|s| s.trim().to_string()).collect();
        let name = alias.map_or_else(|| segments.last().unwrap().clone(), String::from);
        return vec![(segments, name)];
    };
    let prefix: Vec<String> = tree[..open]
        .split("::")
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    let inner = &tree[open + 1..tree.rfind('}').unwrap()];
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[start..]);
    let mut out = Vec::new();
    for part in parts.into_iter().filter(|p| !p.trim().is_empty()) {
        for (path, name) in expand(part) {
            let mut full = prefix.clone();
            full.extend(path.into_iter().filter(|s| s != "self"));
            let name = if name == "self" {
                full.last().unwrap().clone()
            } else {
                name
            };
            out.push((full, name));
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().map(Result::unwrap) {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// One circle through `start`, if there is one: depth-first from each file it names.
fn circle_through<'a>(
    start: &'a PathBuf,
    edges: &BTreeMap<&'a PathBuf, BTreeSet<&'a PathBuf>>,
) -> Option<Vec<&'a PathBuf>> {
    let mut stack = vec![vec![start]];
    let mut seen = BTreeSet::new();
    while let Some(path) = stack.pop() {
        let last = *path.last().unwrap();
        for &next in edges.get(last).into_iter().flatten() {
            if next == start {
                return Some(path);
            }
            if seen.insert(next) {
                let mut longer = path.clone();
                longer.push(next);
                stack.push(longer);
            }
        }
    }
    None
}

#[test]
fn no_file_imports_itself_through_others() {
    let root = &common::root();
    let mut circles = BTreeSet::new();
    for krate in common::members() {
        for tree in Tree::roots(&root.join(krate).join("src")) {
            let edges = tree.edges();
            for &file in edges.keys() {
                if let Some(circle) = circle_through(file, &edges) {
                    let mut names: Vec<String> = circle
                        .iter()
                        .map(|p| p.strip_prefix(root).unwrap().display().to_string())
                        .collect();
                    // One entry per circle, whichever file it was found from.
                    let first = names.iter().enumerate().min_by_key(|(_, n)| *n).unwrap().0;
                    names.rotate_left(first);
                    circles.insert(names.join(" -> "));
                }
            }
        }
    }
    let list: Vec<String> = circles.into_iter().collect();
    assert!(list.is_empty(), "import circles:\n{}", list.join("\n"));
}

#[test]
fn paths_resolve_through_reexports_to_the_defining_file() {
    let code = |s: &str| (PathBuf::from(s), String::new());
    let mut tree = Tree {
        files: BTreeMap::new(),
    };
    let module = |s: &str| {
        s.split('/')
            .filter(|p| !p.is_empty())
            .map(String::from)
            .collect()
    };
    tree.files.insert(module(""), code("lib.rs"));
    tree.files.insert(
        module("a"),
        (
            PathBuf::from("a/mod.rs"),
            code_of("mod b;\nmod c;\npub use b::{Thing, other::Other as O};\n// pub use c::X;\n"),
        ),
    );
    tree.files.insert(module("a/b"), code("a/b.rs"));
    tree.files.insert(module("a/c"), code("a/c.rs"));
    let path = |s: &str| s.split("::").map(String::from).collect::<Vec<_>>();
    let from_c = module("a/c");
    assert_eq!(
        tree.resolve(&from_c, &path("super::Thing"), 0),
        Some(&PathBuf::from("a/b.rs"))
    );
    assert_eq!(
        tree.resolve(&from_c, &path("crate::a::O"), 0),
        Some(&PathBuf::from("a/b.rs"))
    );
    // Commented out, so not a re-export: the item is taken to live in mod.rs.
    assert_eq!(
        tree.resolve(&from_c, &path("super::X"), 0),
        Some(&PathBuf::from("a/mod.rs"))
    );
    assert_eq!(tree.resolve(&from_c, &path("std::fmt"), 0), None);
    assert_eq!(
        expand("x::{self, y::{Z as W, V}}"),
        vec![
            (path("x"), "x".to_string()),
            (path("x::y::Z"), "W".to_string()),
            (path("x::y::V"), "V".to_string()),
        ]
    );
    assert_eq!(
        code_of("let s = \"crate::x\"; // super::y\nlet c = '\"'; 'a: loop {}"),
        "let s = \"\"; \nlet c = ' '; 'a: loop {}"
    );
}

#[test]
fn two_files_that_name_each_other_make_a_circle() {
    let file = |path: &str, code: &str| (PathBuf::from(path), code_of(code));
    let tree = Tree {
        files: BTreeMap::from([
            (vec![], file("lib.rs", "mod a;\nmod b;\nmod c;\n")),
            (vec!["a".into()], file("a.rs", "use crate::b::Thing;\n")),
            (vec!["b".into()], file("b.rs", "fn f() { super::c::g() }\n")),
            (
                vec!["c".into()],
                file("c.rs", "fn g() -> crate::a::A { todo!() }\n"),
            ),
        ]),
    };
    let edges = tree.edges();
    let a = PathBuf::from("a.rs");
    let circle = circle_through(&a, &edges).expect("a -> b -> c -> a");
    assert_eq!(circle, [&a, &PathBuf::from("b.rs"), &PathBuf::from("c.rs")]);
    assert!(circle_through(&PathBuf::from("lib.rs"), &edges).is_none());
}
