//! What a Pusher's training starts have learned, for checkpoints and the training log: the
//! frontier curriculum's values, their restore, and its capture rates.

use super::scene::Pusher;
use super::start_curriculum::{StartCurriculum, BINS};
use super::CaptureCurriculum;
use crate::Named;

impl Pusher {
    /// The frontier curriculum's values for a checkpoint (`Env::training_starts_state`); none
    /// with another curriculum, whose starts remember nothing.
    pub(super) fn curriculum_values(&self) -> Vec<f64> {
        match self.capture_starts.curriculum {
            CaptureCurriculum::Uniform => Vec::new(),
            CaptureCurriculum::Frontier => self.start_curriculum.to_values(),
        }
    }

    /// Restores `curriculum_values` (`Env::restore_training_starts`): empty values keep a
    /// fresh curriculum; values for an env without the frontier curriculum are refused.
    pub(super) fn restore_curriculum(&mut self, values: &[f64]) -> Result<(), String> {
        if values.is_empty() {
            return Ok(());
        }
        if self.capture_starts.curriculum != CaptureCurriculum::Frontier {
            return Err(format!(
                "the saved training starts hold a start curriculum ({} values) and this env's \
                 capture_start_curriculum is \"{}\"",
                values.len(),
                self.capture_starts.curriculum.name()
            ));
        }
        self.start_curriculum = StartCurriculum::from_values(values)?;
        Ok(())
    }

    /// The frontier curriculum's capture rate per bin, from the capture pose to the paper's,
    /// for the training log; none with another curriculum.
    pub(super) fn curriculum_summary(&self) -> Option<String> {
        if self.capture_starts.curriculum != CaptureCurriculum::Frontier {
            return None;
        }
        let shown: Vec<String> = self.start_curriculum.shown_rates().collect();
        Some(format!(
            "frontier curriculum, capture rate per tenth of the way back from the pocket \
             (- not yet tried): {}",
            shown.join(" ")
        ))
    }

    /// The frontier curriculum's recent capture rate per bin of the way back.
    pub fn curriculum_rates(&self) -> [f64; BINS] {
        self.start_curriculum.rates()
    }
}
