//! What a gradient step reads and changes: the agent, the replay buffer and the mini-batch
//! drawn from it, the replay's random stream, and the counts of what was learned from. The
//! loops change it through `Session`, which also tells the recorder.

use hiu_algo::batch::Batch;
use hiu_algo::hiusac::HiuSac;
use hiu_algo::replay::ReplayBuffer;
use hiu_algo::tasks::TaskMap;
use hiu_algo::valid_record::ValidRecord;
use hiu_shared::Rng;

pub struct Trainer {
    pub agent: HiuSac<f32>,
    pub replay: ReplayBuffer,
    pub(crate) batch: Batch<f32>,
    pub(crate) replay_rng: Rng,
    /// The seed of the in-process actor, forked from the run seed between the agent's and the
    /// replay's streams.
    pub actor_seed: u64,
    /// Transitions inserted into the replay buffer.
    pub env_steps: u64,
    pub grad_steps: u64,
    /// Iterations closed so far (row 0 of progress.csv is the evaluation before training).
    pub iteration: usize,
    /// Transitions offered since the last iteration closed, refused ones included: where the
    /// feeding loop stands in the current iteration.
    pub iteration_steps: usize,
}

impl Trainer {
    /// Stores one validated record and counts it.
    pub fn insert(&mut self, record: ValidRecord<'_>) {
        self.iteration_steps += 1;
        self.replay.insert(record);
        self.env_steps += 1;
    }

    /// Whether the replay holds enough transitions for a gradient step (more than one batch).
    pub fn can_learn(&self) -> bool {
        self.replay.len() > self.batch.rows
    }

    /// One HIU-SAC gradient step on a mini-batch sampled uniformly for `tasks`. A NaN or
    /// infinite loss is an error naming the network (its parameters are then unusable), and
    /// the step is not counted.
    pub fn gradient_step(&mut self, tasks: &TaskMap) -> Result<(), String> {
        self.replay
            .sample(&mut self.replay_rng, &tasks.columns, &mut self.batch);
        self.agent.update(&self.batch);
        let s = &self.agent.stats;
        for (net, loss) in [
            ("Q", s.q_loss),
            ("policy", s.policy_loss),
            ("temperature", s.alpha_loss),
        ] {
            if !loss.is_finite() {
                return Err(format!("{net} network: loss is {loss}"));
            }
        }
        self.grad_steps += 1;
        Ok(())
    }

    /// Why the networks are unusable, if they are: the first NaN or infinite parameter.
    pub fn non_finite_parameters(&self) -> Option<String> {
        let a = &self.agent;
        let nets: [(&str, &[f32]); 6] = [
            ("policy", &a.policy_params),
            ("Q1", &a.q_params[0]),
            ("Q2", &a.q_params[1]),
            ("Q1 target", &a.q_target[0]),
            ("Q2 target", &a.q_target[1]),
            ("temperature", &a.log_alpha),
        ];
        nets.iter().find_map(|(net, params)| {
            let i = params.iter().position(|x| !x.is_finite())?;
            Some(format!("{net} network: parameter {i} is {}", params[i]))
        })
    }
}
