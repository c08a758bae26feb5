//! `hiu clean`: the shared-memory leftovers of runs that are over.
//!
//! A learner killed with `kill -9` cannot remove its run's files; the next run in the same
//! folder does, and `clean` does it for every run at once.

use hiu_shared::wire::Transport;

/// Removes the files of every run (iceoryx2 prefix `hiu_HASH_`) whose nodes are all dead;
/// a run with a live node is left alone. One line per run found, saying what was done.
pub fn clean_leftovers() -> Vec<String> {
    Transport::runs_with_files()
        .into_iter()
        .map(|transport| {
            let live = transport.live_node_names();
            if !live.is_empty() {
                return format!(
                    "kept {}: live node(s) {}",
                    transport.prefix(),
                    live.join(", ")
                );
            }
            let dead = transport.remove_dead_nodes();
            let files = transport.remove_files();
            let nodes = if dead.is_empty() {
                String::new()
            } else {
                format!(" (dead node(s) {})", dead.join(", "))
            };
            format!("removed {files} file(s) of {}{nodes}", transport.prefix())
        })
        .collect()
}
