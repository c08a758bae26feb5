//! The `[env]` section: the keys every env has, then each env's own, read by its keys type.

use hiu_envs::section::EnvSection;
use hiu_envs::{keys_type, ENV_NAMES};

/// The section that `text` (the lines after `[env]`) gives, or the reason it is refused.
fn section(text: &str) -> Result<EnvSection, String> {
    #[derive(serde::Deserialize)]
    struct File {
        env: EnvSection,
    }
    let file: File =
        toml::from_str(&format!("[env]\n{text}")).map_err(|e| e.message().to_string())?;
    file.env.check().map_err(|e| e.to_string())?;
    Ok(file.env)
}

fn written(env: &EnvSection) -> String {
    #[derive(serde::Serialize)]
    struct File<'a> {
        env: &'a EnvSection,
    }
    toml::to_string(&File { env }).unwrap()
}

#[test]
fn a_key_the_named_env_does_not_own_is_refused_with_its_owners() {
    let refused = |text: &str| section(text).unwrap_err();
    assert_eq!(
        refused("name = \"reacher\"\ntrain_episode_length = 10\ncapture_starts = 0.5"),
        "env.capture_starts: a key of pusher, not of reacher (reacher has no keys besides \
         those of every env: name, train_episode_length, uniform_start, external)"
    );
    assert_eq!(
        refused("name = \"navigation2d\"\ntrain_episode_length = 10\ncompound_goal = [2.0, 2.0]"),
        "env.compound_goal: a key of navigation2d-4, not of navigation2d (navigation2d has no \
         keys besides those of every env: name, train_episode_length, uniform_start, external)"
    );
    assert_eq!(
        refused("name = \"pusher\"\ntrain_episode_length = 10\nhorizon = 5"),
        "env.horizon: a key of an external env (env.external = true), not of pusher (pusher \
         has obs_layout, capture_starts, capture_start_anchor, capture_start_heading, \
         capture_start_curriculum, capture_start_reach, capture_start_across, \
         capture_start_ramp besides those of every env: name, train_episode_length, \
         uniform_start, external)"
    );
    let typo = refused("name = \"pusher\"\ntrain_episode_length = 10\ncapture_start = 0.5");
    assert!(
        typo.starts_with("env.capture_start: no env has this key, pusher neither"),
        "{typo}"
    );
    let unknown = refused("name = \"cartpole\"\ntrain_episode_length = 10");
    assert!(
        unknown.starts_with("env.name = \"cartpole\": must be one of navigation2d,"),
        "{unknown}"
    );
}

#[test]
fn values_are_checked_by_the_env_that_owns_them() {
    let refused = |text: &str| section(text).unwrap_err();
    assert_eq!(
        refused("name = \"pusher\"\ntrain_episode_length = 10\nobs_layout = \"diagonal\""),
        "env.obs_layout = \"diagonal\": must be one of relative, absolute, relative-dm"
    );
    let corner =
        refused("name = \"navigation2d-4\"\ntrain_episode_length = 10\ncompound_goal = [1.0, 2.0]");
    assert!(
        corner.starts_with("env.compound_goal = [1.0, 2.0]: must be a corner"),
        "{corner}"
    );
    let typed = refused("name = \"pusher\"\ntrain_episode_length = 10\ncapture_starts = \"half\"");
    assert!(typed.contains("invalid type: string \"half\""), "{typed}");
    assert_eq!(
        refused("name = \"reacher\"\ntrain_episode_length = 10\nuniform_start = true"),
        "env.uniform_start = true: only navigation2d and navigation2d-4 have a uniform start, \
         not reacher"
    );
    // An external env's actors decide: the Python actor's Navigation2D starts uniformly.
    let external = "name = \"gymnasium:Foo-v1\"\ntrain_episode_length = 10\nuniform_start = \
                    true\nexternal = true\nobs_dim = 2\naction_low = [-1.0]\naction_high = \
                    [1.0]\ntasks = [\"a\", \"compound\"]\nhorizon = 10";
    assert!(section(external).is_ok());
}

#[test]
fn sections_that_mean_the_same_are_equal_and_written_alike() {
    let explicit = section(
        "name = \"pusher\"\ntrain_episode_length = 200\ncapture_start_ramp = 0\n\
         capture_start_curriculum = \"frontier\"\ncapture_starts = 1\n\
         capture_start_anchor = \"cylinder\"\ncapture_start_reach = 0.0",
    )
    .unwrap();
    let mut set = section("name = \"pusher\"\ntrain_episode_length = 200").unwrap();
    set.set("capture_starts", 1.0).unwrap();
    set.set("capture_start_anchor", "cylinder").unwrap();
    set.set("capture_start_curriculum", "frontier").unwrap();
    assert_eq!(explicit, set);
    // In the keys type's order, zero defaults left out, as before each env owned its keys.
    assert_eq!(
        written(&explicit.resolved().unwrap()),
        "[env]\nname = \"pusher\"\ntrain_episode_length = 200\nuniform_start = false\n\
         obs_layout = \"relative\"\ncapture_starts = 1.0\ncapture_start_anchor = \"cylinder\"\n\
         capture_start_curriculum = \"frontier\"\n"
    );
    let four = section("name = \"navigation2d-4\"\ntrain_episode_length = 31").unwrap();
    assert!(written(&four.resolved().unwrap()).ends_with("compound_goal = [-2.0, -2.0]\n"));
    let refused = set.set("capture_starts", "all").unwrap_err();
    assert!(refused.to_string().contains("invalid type"), "{refused}");
}

#[test]
fn every_env_this_build_knows_has_a_keys_type_and_builds_from_its_section() {
    for name in ENV_NAMES {
        assert!(keys_type(name, false).is_some(), "{name}");
        let env = section(&format!("name = \"{name}\"\ntrain_episode_length = 5")).unwrap();
        let built = env.make_training(name, 5).unwrap();
        assert_eq!(built.spec().id, *name);
        assert_eq!(env.spec().unwrap(), *built.spec());
    }
}

#[test]
fn each_keys_type_lists_exactly_the_keys_it_writes() {
    use hiu_envs::pusher::PusherKeys;
    use hiu_envs::section::{EnvKeys, ExternalKeys, ToTable};
    let pusher = PusherKeys {
        obs_layout: Some("relative".into()),
        capture_starts: 0.5,
        capture_start_anchor: Some("arm".into()),
        capture_start_heading: Some("goal".into()),
        capture_start_curriculum: Some("uniform".into()),
        capture_start_reach: 0.1,
        capture_start_across: 0.1,
        capture_start_ramp: 10,
    };
    let external = ExternalKeys {
        obs_dim: Some(2),
        action_low: Some(vec![-1.0]),
        action_high: Some(vec![1.0]),
        tasks: Some(vec!["a".into(), "compound".into()]),
        horizon: Some(10),
    };
    for (keys, written) in [
        (pusher.keys(), pusher.to_table()),
        (external.keys(), external.to_table()),
    ] {
        let written: Vec<&str> = written.keys().map(String::as_str).collect();
        assert_eq!(written, keys);
    }
}
