//! The workspace as the tests of its sources see it.

use std::path::{Path, PathBuf};

/// The workspace's root folder.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The crates' folders, relative to the root, as the root Cargo.toml's `members` lists them:
/// a crate added there is checked without anyone remembering to add it here.
pub fn members() -> Vec<String> {
    let manifest = std::fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let start = manifest
        .find("members = [")
        .expect("a [workspace] members list");
    let list = &manifest[start..];
    let list = &list[..list.find(']').unwrap()];
    let members: Vec<String> = list
        .split('"')
        .skip(1)
        .step_by(2)
        .map(String::from)
        .collect();
    for member in &members {
        assert!(
            root().join(member).join("src").is_dir(),
            "workspace member {member} has no src/"
        );
    }
    assert!(members.len() >= 5, "members = {members:?}");
    members
}
