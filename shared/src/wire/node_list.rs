//! Who is on a run's wire: the names and states of its iceoryx2 nodes, found with
//! `Node::list`; a learner tells its actors from the rest, and an actor its learner, by them.

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use super::transport::Transport;

type Ipc = ipc::Service;

impl Transport {
    /// Whether the run's `transitions` service exists (a learner created it, and it or a
    /// process attached to it is alive, or a killed run left it).
    pub fn has_transitions_service(&self) -> bool {
        super::services::transitions_exist(&self.config)
    }

    /// Names and states of this run's nodes.
    pub fn nodes(&self) -> Vec<(String, NodeState<Ipc>)> {
        let mut nodes = Vec::new();
        let _ = Node::<Ipc>::list(&self.config, |state| {
            let name = match &state {
                NodeState::Alive(view) => node_name(view),
                NodeState::Dead(view) => node_name(view),
                _ => String::new(),
            };
            nodes.push((name, state));
            CallbackProgression::Continue
        });
        nodes
    }

    /// The names of this run's live nodes.
    pub fn live_node_names(&self) -> Vec<String> {
        self.nodes()
            .into_iter()
            .filter(|(_, state)| matches!(state, NodeState::Alive(_)))
            .map(|(name, _)| name)
            .collect()
    }

    /// Removes the resources of this run's dead nodes; returns the names of the nodes removed.
    pub fn remove_dead_nodes(&self) -> Vec<String> {
        let mut removed = Vec::new();
        for (name, state) in self.nodes() {
            if let NodeState::Dead(view) = state {
                if view.try_remove_stale_resources().is_ok() {
                    removed.push(name);
                }
            }
        }
        removed
    }

    /// The unique id of the live node named `name`, if there is one.
    pub fn live_node_id(&self, name: &str) -> Option<u128> {
        self.nodes().iter().find_map(|(n, state)| match state {
            NodeState::Alive(view) if n == name => Some(view.id().value()),
            _ => None,
        })
    }

    /// Whether the node with unique id `id` is alive.
    pub fn node_is_alive(&self, id: u128) -> bool {
        self.nodes().iter().any(|(_, state)| match state {
            NodeState::Alive(view) => view.id().value() == id,
            _ => false,
        })
    }

    /// "NAME (pid P)" of every live node of this run but `node`.
    pub(super) fn live_nodes_except(&self, node: &Node<Ipc>) -> Vec<String> {
        let mut live = Vec::new();
        let _ = Node::<Ipc>::list(&self.config, |state| {
            if let NodeState::Alive(view) = &state {
                if view.id() != node.id() {
                    let pid = view
                        .id()
                        .pid::<Ipc>()
                        .map_or("?".to_string(), |p| p.value().to_string());
                    live.push(format!("{} (pid {pid})", node_name(view)));
                }
            }
            CallbackProgression::Continue
        });
        live
    }
}

fn node_name(view: &impl NodeView) -> String {
    view.details()
        .as_ref()
        .map(|d| d.name().to_string())
        .unwrap_or_default()
}
