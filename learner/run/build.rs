//! Stamps the git commit this crate is built from into `HIU_COMMIT` ("unknown" outside a git
//! checkout), so that every run's config.toml names the code that wrote it: the crate version
//! alone does not change between commits. A build from a checkout whose sources differ from
//! that commit is marked `-dirty`.

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    // Uncommitted changes to what the binary is built from (the crates, the lock file).
    let sources = [
        "shared",
        "envs",
        "actor/src",
        "learner",
        "Cargo.toml",
        "Cargo.lock",
    ];
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut status = vec![
        "-C",
        root.to_str().unwrap_or("."),
        "status",
        "--porcelain",
        "--",
    ];
    status.extend(sources);
    let dirty = git(&status).is_some_and(|s| !s.is_empty());
    let mark = if dirty { "-dirty" } else { "" };
    println!("cargo:rustc-env=HIU_COMMIT={commit}{mark}");
    // ... and when those sources change, to tell.
    for source in sources {
        println!("cargo:rerun-if-changed=../../{source}");
    }
    // Build again when HEAD moves: a commit rewrites the branch's ref (loose or packed), a
    // checkout rewrites HEAD itself.
    let mut watched = vec!["HEAD".to_string(), "packed-refs".to_string()];
    watched.extend(git(&["symbolic-ref", "-q", "HEAD"]));
    for name in watched {
        // Only files that exist: cargo runs a script whose watched file is missing every time.
        let path = git(&["rev-parse", "--git-path", &name]).filter(|p| Path::new(p).exists());
        if let Some(path) = path {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}
