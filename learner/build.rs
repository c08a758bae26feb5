//! Stamps the git commit this crate is built from into `HIU_COMMIT` ("unknown" outside a git
//! checkout), so that every run's config.toml names the code that wrote it: the crate version
//! alone does not change between commits. A build from a checkout with uncommitted changes
//! carries the commit they start from, unmarked.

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
    println!("cargo:rustc-env=HIU_COMMIT={commit}");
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
