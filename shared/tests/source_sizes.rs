//! The workspace's sources stay readable. In every crate's `src/`: no file over 500 lines, no
//! function over 80 outside test code. Test code (`tests/` folders with their `common/`
//! helpers, `#[cfg(test)]` modules, test modules in their own `tests.rs`) has looser caps: no
//! file in a `tests/` folder over 600 lines, no function over 100. Assumes rustfmt's layout: a
//! function ends at the first line that closes a brace at the indentation of its `fn` line, and
//! a file's test code starts at its `#[cfg(test)]` line.

use std::ops::Range;
use std::path::{Path, PathBuf};

mod common;

const MAX_FILE_LINES: usize = 500;
const MAX_FN_LINES: usize = 80;
const MAX_TEST_FILE_LINES: usize = 600;
const MAX_TEST_FN_LINES: usize = 100;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    // Not every crate has a `tests/` folder.
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.map(Result::unwrap) {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Each `.rs` file under `krate/folder` as (path shown, its text, whether it is all test
/// code), sorted.
fn sources(root: &Path, krate: &str, folder: &str) -> Vec<(String, String, bool)> {
    let mut files = Vec::new();
    rust_files(&root.join(krate).join(folder), &mut files);
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let name = path.strip_prefix(root).unwrap().display().to_string();
            let all_test = folder == "tests" || path.file_name().is_some_and(|f| f == "tests.rs");
            (name, std::fs::read_to_string(&path).unwrap(), all_test)
        })
        .collect()
}

/// Index of the first line of test code in `lines`: 0 if the file is all test code, else its
/// `#[cfg(test)]` line, or the end if it has none.
fn test_code_start(lines: &[&str], all_test: bool) -> usize {
    if all_test {
        return 0;
    }
    lines
        .iter()
        .position(|l| l.trim() == "#[cfg(test)]")
        .unwrap_or(lines.len())
}

/// `(name, first line, length)` of each function whose `fn` line is in `within` (indices into
/// `lines`); its body may run past the range's end.
fn functions(lines: &[&str], within: Range<usize>) -> Vec<(String, usize, usize)> {
    let mut found = Vec::new();
    for i in within {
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
    let root = &common::root();
    let mut over = Vec::new();
    for krate in common::members() {
        for (name, text, all_test) in sources(root, &krate, "src") {
            let lines: Vec<&str> = text.split('\n').collect();
            if lines.len() > MAX_FILE_LINES {
                over.push(format!("{name}: {} lines", lines.len()));
            }
            let tests = test_code_start(&lines, all_test);
            for (fn_name, first, len) in functions(&lines, 0..tests) {
                if len > MAX_FN_LINES {
                    over.push(format!("{name}:{first}: fn {fn_name} {len} lines"));
                }
            }
        }
    }
    assert!(over.is_empty(), "too long:\n{}", over.join("\n"));
}

#[test]
fn no_test_file_over_600_lines_and_no_test_function_over_100() {
    let root = &common::root();
    let mut over = Vec::new();
    for krate in common::members() {
        // A `src/` file is held to the 500 lines of the test above, test code and all.
        for (folder, capped) in [("tests", true), ("src", false)] {
            for (name, text, all_test) in sources(root, &krate, folder) {
                let lines: Vec<&str> = text.split('\n').collect();
                if capped && lines.len() > MAX_TEST_FILE_LINES {
                    over.push(format!("{name}: {} lines", lines.len()));
                }
                let tests = test_code_start(&lines, all_test);
                for (fn_name, first, len) in functions(&lines, tests..lines.len()) {
                    if len > MAX_TEST_FN_LINES {
                        over.push(format!("{name}:{first}: fn {fn_name} {len} lines"));
                    }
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
        functions(&lines, 0..lines.len()),
        vec![("a".to_string(), 1, 3), ("c".to_string(), 5, 2)]
    );
    assert!(functions(&lines, 0..0).is_empty());
}

#[test]
fn test_code_starts_at_cfg_test_or_at_the_top_of_a_test_file() {
    let source = "fn a() {\n}\n#[cfg(test)]\nmod tests {\n    #[test]\n    fn t() {\n        a();\n    }\n}\n";
    let lines: Vec<&str> = source.split('\n').collect();
    assert_eq!(test_code_start(&lines, false), 2);
    assert_eq!(test_code_start(&lines, true), 0);
    assert_eq!(test_code_start(&lines[..2], false), 2);
    assert_eq!(functions(&lines, 0..2), vec![("a".to_string(), 1, 2)]);
    assert_eq!(
        functions(&lines, 2..lines.len()),
        vec![("t".to_string(), 6, 3)]
    );
}
