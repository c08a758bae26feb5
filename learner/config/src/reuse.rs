//! `[reuse]`: start a run from another run's composable policies and their critics
//! (docs/algorithm.md, section 10).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::actors::absolute_folder;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReuseConfig {
    /// The trained run folder (a HIU-SAC run of the same env, K and network sizes); relative
    /// to the folder of the config file that gives it, recorded absolute.
    pub from: PathBuf,
    /// Whether the reused parts stay as they are (true, the default) or are fine-tuned.
    #[serde(default = "frozen_by_default")]
    pub freeze: bool,
    /// The checkpoint folder of `from` the nets were taken from: its newest intact one when
    /// the run started, which the run folder's config.toml records (not to be set by hand).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<PathBuf>,
}

fn frozen_by_default() -> bool {
    true
}

impl ReuseConfig {
    /// Makes a relative `from` absolute under `config_dir`, the folder of the config file.
    pub fn anchor(&mut self, config_dir: &Path) {
        if self.from.is_relative() {
            self.from = absolute_folder(config_dir).join(&self.from);
        }
    }
}
