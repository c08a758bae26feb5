//! The learner's crates are layered bottom-up, each with one job: a crate depends only on the
//! crates below it, and only the command line names the actor process's code. Cargo refuses a
//! circle between crates; this keeps the order itself from drifting.

mod common;

/// Bottom to top. The shared, env and actor crates sit below all of them.
const LAYERS: [&str; 5] = ["config", "algo", "run", "report", "cli"];

/// The `hiu-*` crates that `manifest`'s [dependencies] name (not its dev-dependencies).
fn hiu_dependencies(manifest: &str) -> Vec<String> {
    let start = manifest
        .find("\n[dependencies]\n")
        .expect("a [dependencies] table");
    let table = &manifest[start + "\n[dependencies]\n".len()..];
    let table = &table[..table.find("\n[").unwrap_or(table.len())];
    table
        .lines()
        .filter_map(|line| line.split_once(['.', ' ', '=']).map(|(name, _)| name))
        .filter(|name| name.starts_with("hiu-"))
        .map(String::from)
        .collect()
}

#[test]
fn each_learner_crate_depends_only_on_the_layers_below_it() {
    let members = common::members();
    let mut wrong = Vec::new();
    for (level, layer) in LAYERS.iter().enumerate() {
        let folder = format!("learner/{layer}");
        assert!(
            members.contains(&folder),
            "{folder} is not a workspace member"
        );
        let manifest =
            std::fs::read_to_string(common::root().join(&folder).join("Cargo.toml")).unwrap();
        for dependency in hiu_dependencies(&manifest) {
            let below = ["hiu-shared", "hiu-envs"].contains(&dependency.as_str())
                || (dependency == "hiu-actor" && *layer == "cli")
                || LAYERS[..level]
                    .iter()
                    .any(|lower| dependency == format!("hiu-{lower}"));
            if !below {
                wrong.push(format!("{folder} depends on {dependency}"));
            }
        }
    }
    assert!(wrong.is_empty(), "out of layer:\n{}", wrong.join("\n"));
}

#[test]
fn the_dependency_reader_sees_what_a_manifest_declares() {
    let manifest = "[package]\nname = \"x\"\n\n[dependencies]\nhiu-run.workspace = true\n\
                    hiu-actor = { path = \"a\" }\nserde = \"1\"\n\n[dev-dependencies]\n\
                    hiu-report.workspace = true\n";
    assert_eq!(hiu_dependencies(manifest), ["hiu-run", "hiu-actor"]);
}
