//! The workspace's sources stay readable: no file over 500 lines, no function over 80, in
//! every crate's `src/` (tests are exempt: `tests/` folders, `#[cfg(test)]` modules and test
//! modules in their own `tests.rs`). Assumes rustfmt's layout: a function ends at the first
//! line that closes a brace at the indentation of its `fn` line.

use std::path::{Path, PathBuf};

const MAX_FILE_LINES: usize = 500;
const MAX_FN_LINES: usize = 80;
const CRATES: [&str; 5] = ["shared", "envs", "actor", "learner", "bench"];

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

/// `(name, first line, length)` of each function outside tests in `lines`.
fn functions(lines: &[&str], exempt: bool) -> Vec<(String, usize, usize)> {
    let end = if exempt {
        0
    } else {
        lines
            .iter()
            .position(|l| l.trim() == "#[cfg(test)]")
            .unwrap_or(lines.len())
    };
    let mut found = Vec::new();
    for i in 0..end {
        let line = lines[i];
        let indent = line.len() - line.trim_start().len();
        let words: Vec<&str> = line.split_whitespace().collect();
        let Some(at) = words.iter().position(|&w| w == "fn") else {
            continue;
        };
        let qualifiers_only = words[..at]
            .iter()
            .all(|w| w.starts_with("pub") || matches!(*w, "const" | "unsafe" | "async"));
        if !qualifiers_only || line.trim_end().ends_with(';') || at + 1 >= words.len() {
            continue;
        }
        let name = words[at + 1].split(['(', '<']).next().unwrap().to_string();
        let closing = format!("{}}}", &line[..indent]);
        let last = (i + 1..lines.len())
            .find(|&j| lines[j].trim_end() == closing)
            .unwrap_or(lines.len() - 1);
        found.push((name, i + 1, last - i + 1));
    }
    found
}

#[test]
fn no_source_file_over_500_lines_and_no_function_over_80() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut over = Vec::new();
    for krate in CRATES {
        let mut files = Vec::new();
        rust_files(&root.join(krate).join("src"), &mut files);
        files.sort();
        for path in files {
            let name = path.strip_prefix(root).unwrap().display().to_string();
            let text = std::fs::read_to_string(&path).unwrap();
            let lines: Vec<&str> = text.split('\n').collect();
            if lines.len() > MAX_FILE_LINES {
                over.push(format!("{name}: {} lines", lines.len()));
            }
            let exempt = path.file_name().is_some_and(|f| f == "tests.rs");
            for (fn_name, first, len) in functions(&lines, exempt) {
                if len > MAX_FN_LINES {
                    over.push(format!("{name}:{first}: fn {fn_name} {len} lines"));
                }
            }
        }
    }
    assert!(over.is_empty(), "too long:\n{}", over.join("\n"));
}

#[test]
fn a_function_is_measured_from_its_fn_line_to_its_closing_brace() {
    let source =
        "pub(crate) unsafe fn a(x: u8) {\n    let y = x;\n}\nfn b();\n    fn c<T>() {\n    }\n";
    let lines: Vec<&str> = source.split('\n').collect();
    assert_eq!(
        functions(&lines, false),
        vec![("a".to_string(), 1, 3), ("c".to_string(), 5, 2)]
    );
    assert!(functions(&lines, true).is_empty());
}
