//! The iceoryx2 node names of a run's processes (docs/multiprocess.md): a process tells the
//! learner from the actors, and an actor's identity, by its node's name.

/// The learner node's name, which actors watch to tell a busy learner from a gone one.
pub const LEARNER_NODE: &str = "hiu-learner";

const ACTOR_PREFIX: &str = "hiu-actor-";

/// The node name of an actor incarnation: `hiu-actor-ID-PID`.
pub fn actor_node_name(actor_id: u32, pid: u32) -> String {
    format!("{ACTOR_PREFIX}{actor_id}-{pid}")
}

/// The node name of an evaluator process: `hiu-evaluator-PID`.
pub fn evaluator_node_name(pid: u32) -> String {
    format!("hiu-evaluator-{pid}")
}

/// The (actor id, pid) of an actor node name.
pub fn parse_actor_node_name(name: &str) -> Option<(u32, u32)> {
    let rest = name.strip_prefix(ACTOR_PREFIX)?;
    let (id, pid) = rest.split_once('-')?;
    Some((id.parse().ok()?, pid.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actor_node_names_read_back() {
        assert_eq!(actor_node_name(1003, 48211), "hiu-actor-1003-48211");
        assert_eq!(
            parse_actor_node_name("hiu-actor-1003-48211"),
            Some((1003, 48211))
        );
        assert_eq!(parse_actor_node_name(LEARNER_NODE), None);
        assert_eq!(parse_actor_node_name("hiu-actor-x-1"), None);
    }
}
