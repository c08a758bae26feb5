//! What the critic makes of the replay (`hiu critic`): per learner task j, the mean of
//! Q1_j and Q2_j at the stored (s, a) next to the discounted return that followed them in
//! the replay, G_t = sum_k gamma^k r_{t+k} along the stored episode, split by the env's sparse
//! gate after the step (Pusher: the cylinder in the gripper's pocket). When training opens a
//! gate that the policy does not learn to open, this says whether the critic saw what those
//! transitions were worth.
//!
//! A transition's successor is the next stored transition that starts where it ended (the same
//! observation, bit for bit), so episodes of interleaved actors are followed too. G_t is known
//! where the episode terminates in the replay, or after `known_after(gamma)` steps (the rest
//! weighs under 1% of r_t's weight); the steps before a time limit or the replay's newest end
//! have no known return. G_t is the behaviour's hard return: the soft Q_j also counts the
//! entropy bonus of policy j, about alpha_j * H_j / (1 - gamma) on every row alike.

use std::collections::hash_map::{DefaultHasher, HashMap};
use std::hash::{Hash, Hasher};

use hiu_envs::Env;
use hiu_shared::EnvSpec;

use hiu_algo::qnet::{HeadInput, QNet};
use hiu_algo::replay::ReplayBuffer;
use hiu_algo::tasks::TaskMap;

/// Rows per Q forward pass.
const CHUNK: usize = 1024;

/// One group of stored transitions (all, or those after which the gate was open or closed).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CriticGroup {
    pub name: &'static str,
    pub transitions: usize,
    pub mean_reward: f64,
    /// Mean Q1 and Q2 over the group.
    pub mean_q: [f64; 2],
    /// The group's transitions with a known return, and their mean Q1 and return.
    pub with_return: usize,
    pub mean_q1_with_return: f64,
    pub mean_return: f64,
}

/// The critic of one learner task over the replay.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskCritic {
    pub label: String,
    /// All, then (for envs with a gate) gate open and gate closed.
    pub groups: Vec<CriticGroup>,
}

/// Steps after which the discounted rest of a return weighs under 1% of its first reward.
pub fn known_after(gamma: f64) -> usize {
    if gamma <= 0.0 {
        return 1;
    }
    (0.01f64.ln() / gamma.ln()).ceil().max(1.0) as usize
}

/// The replay's slots oldest first.
fn insertion_order(replay: &ReplayBuffer) -> Vec<usize> {
    let (len, next) = (replay.len(), replay.next_slot());
    if len < replay.capacity() {
        (0..len).collect()
    } else {
        (next..len).chain(0..next).collect()
    }
}

fn bits_hash(values: &[f32]) -> u64 {
    let mut h = DefaultHasher::new();
    for v in values {
        v.to_bits().hash(&mut h);
    }
    h.finish()
}

/// How the replay's stored episodes go on: each slot's successor, the later slot that starts
/// at its next observation, unless the step hit the time limit.
pub struct StoredEpisodes {
    /// The slots oldest first.
    order: Vec<usize>,
    successor: Vec<Option<usize>>,
}

impl StoredEpisodes {
    pub fn of(replay: &ReplayBuffer) -> Self {
        let layout = replay.layout();
        let order = insertion_order(replay);
        let mut position = vec![0usize; replay.len()];
        let mut starting_at: HashMap<u64, Vec<usize>> = HashMap::new();
        for (p, &slot) in order.iter().enumerate() {
            position[slot] = p;
            let obs = &replay.record(slot)[layout.obs()];
            starting_at.entry(bits_hash(obs)).or_default().push(slot);
        }
        let successor = (0..replay.len())
            .map(|slot| {
                let record = replay.record(slot);
                if record[layout.truncated()] > 0.5 {
                    return None;
                }
                let next_obs = &record[layout.next_obs()];
                starting_at
                    .get(&bits_hash(next_obs))?
                    .iter()
                    .copied()
                    .filter(|&s| {
                        position[s] > position[slot] && replay.record(s)[layout.obs()] == *next_obs
                    })
                    .min_by_key(|&s| position[s])
            })
            .collect();
        StoredEpisodes { order, successor }
    }

    /// G_t of every slot for env reward column `column`, `None` where it is not known (see
    /// the module doc).
    pub fn returns(&self, replay: &ReplayBuffer, column: usize, gamma: f64) -> Vec<Option<f64>> {
        let layout = replay.layout();
        let needed = known_after(gamma);
        // Per slot: (G, steps summed, terminated within them).
        let mut tail: Vec<(f64, usize, bool)> = vec![(0.0, 0, false); replay.len()];
        for &slot in self.order.iter().rev() {
            let record = replay.record(slot);
            let reward = record[layout.reward().start + column] as f64;
            let done = record[layout.done().start + column] > 0.5;
            tail[slot] = match self.successor[slot].filter(|_| !done) {
                Some(s) => {
                    let (g, steps, terminated) = tail[s];
                    (reward + gamma * g, steps + 1, terminated)
                }
                None => (reward, 1, done),
            };
        }
        tail.into_iter()
            .map(|(g, steps, terminated)| (terminated || steps >= needed).then_some(g))
            .collect()
    }
}

/// Q1 and Q2 of every slot's (s, a), per learner task: `[net][task][slot]`.
fn stored_q(replay: &ReplayBuffer, q: &QNet, params: [&[f32]; 2]) -> [Vec<Vec<f64>>; 2] {
    let layout = replay.layout();
    let mut buf = q.buffers::<f32>(CHUNK);
    let mut out = [0, 1].map(|_| vec![Vec::with_capacity(replay.len()); q.n_heads()]);
    let (mut obs, mut actions) = (Vec::new(), Vec::new());
    for start in (0..replay.len()).step_by(CHUNK) {
        let rows = CHUNK.min(replay.len() - start);
        obs.clear();
        actions.clear();
        for slot in start..start + rows {
            let record = replay.record(slot);
            obs.extend_from_slice(&record[layout.obs()]);
            actions.extend_from_slice(&record[layout.action()]);
        }
        for (net, values) in params.iter().zip(&mut out) {
            q.set_input(&mut buf, 0, rows, 0, &obs, &actions);
            q.forward(net, &mut buf, rows, HeadInput::Shared);
            for (head, v) in values.iter_mut().enumerate() {
                v.extend(buf.q[head][..rows].iter().map(|&x| x as f64));
            }
        }
    }
    out
}

/// The groups of one task from per-slot values; `gate` per slot, if the env has one.
fn groups(
    rewards: &[f64],
    q: [&[f64]; 2],
    returns: &[Option<f64>],
    gate: Option<&[bool]>,
) -> Vec<CriticGroup> {
    let summarise = |name: &'static str, keep: &dyn Fn(usize) -> bool| {
        let mut g = CriticGroup {
            name,
            ..CriticGroup::default()
        };
        for i in (0..rewards.len()).filter(|&i| keep(i)) {
            g.transitions += 1;
            g.mean_reward += rewards[i];
            g.mean_q[0] += q[0][i];
            g.mean_q[1] += q[1][i];
            if let Some(r) = returns[i] {
                g.with_return += 1;
                g.mean_q1_with_return += q[0][i];
                g.mean_return += r;
            }
        }
        let (n, k) = (g.transitions.max(1) as f64, g.with_return.max(1) as f64);
        g.mean_reward /= n;
        g.mean_q = g.mean_q.map(|x| x / n);
        g.mean_q1_with_return /= k;
        g.mean_return /= k;
        g
    };
    let mut out = vec![summarise("all", &|_| true)];
    if let Some(open) = gate {
        out.push(summarise("gate open", &|i| open[i]));
        out.push(summarise("gate closed", &|i| !open[i]));
    }
    out
}

/// The critic of every learner task over `replay`, labelled by the env's task names.
pub fn critic_fit(
    replay: &ReplayBuffer,
    q: &QNet,
    params: [&[f32]; 2],
    (spec, tasks): (&EnvSpec, &TaskMap),
    gamma: f64,
    env: Option<&dyn Env>,
) -> Vec<TaskCritic> {
    let layout = replay.layout();
    let gate: Option<Vec<bool>> = env.and_then(|env| {
        (0..replay.len())
            .map(|slot| env.gate_open(&replay.record(slot)[layout.next_obs()]))
            .collect()
    });
    let values = stored_q(replay, q, params);
    let episodes = StoredEpisodes::of(replay);
    tasks
        .columns
        .iter()
        .enumerate()
        .map(|(j, &column)| {
            let rewards: Vec<f64> = (0..replay.len())
                .map(|slot| replay.record(slot)[layout.reward().start + column] as f64)
                .collect();
            let returns = episodes.returns(replay, column, gamma);
            TaskCritic {
                label: spec.task_names[column].clone(),
                groups: groups(
                    &rewards,
                    [&values[0][j], &values[1][j]],
                    &returns,
                    gate.as_deref(),
                ),
            }
        })
        .collect()
}

/// The critics as `hiu critic` prints them, under `title`; `known_after` is the number of
/// steps after which a return counts as known (`known_after(gamma)`).
pub fn critic_table(title: &str, critics: &[TaskCritic], known_after: usize) -> String {
    let mut out = format!(
        "{title}\n\n| task | transitions | count | mean reward | mean Q1 | mean Q2 | with a known return | their mean Q1 | their mean return |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for critic in critics {
        for g in &critic.groups {
            let known = |x: f64| match g.with_return {
                0 => "".to_string(),
                _ => format!("{x:.3}"),
            };
            out.push_str(&format!(
                "| {} | {} | {} | {:.4} | {:.3} | {:.3} | {} | {} | {} |\n",
                critic.label,
                g.name,
                g.transitions,
                g.mean_reward,
                g.mean_q[0],
                g.mean_q[1],
                g.with_return,
                known(g.mean_q1_with_return),
                known(g.mean_return),
            ));
        }
    }
    out.push_str(&format!(
        "\nreturn: sum_k gamma^k r_(t+k) along the stored episode, known where it terminates in \
         the replay or after {known_after} steps; the soft Q also counts the policy's entropy \
         bonus. Gate: the env's sparse term could pay after the step.\n"
    ));
    out
}
