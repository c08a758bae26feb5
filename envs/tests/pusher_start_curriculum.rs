//! Pusher's frontier curriculum (`capture_start_curriculum = "frontier"`): starts anchored at
//! the cylinder are drawn most often from the bins of the way back whose recent episodes
//! captured about half the time; its memory survives a checkpoint's values and nothing else.

use hiu_envs::pusher::{
    CaptureAnchor, CaptureCurriculum, CaptureStarts, StartCurriculum, CURRICULUM_BINS,
};
use hiu_envs::{Env, Pusher};
use hiu_shared::Rng;

const BINS: usize = CURRICULUM_BINS;

fn bin_of(back: f64) -> usize {
    ((back * BINS as f64) as usize).min(BINS - 1)
}

#[test]
fn the_frontier_curriculum_draws_most_often_where_about_half_the_episodes_capture() {
    // Bins 0-2 always capture, 3-6 half the time, 7-9 never.
    let capture_chance = |bin: usize| match bin {
        0..=2 => 1.0,
        3..=6 => 0.5,
        _ => 0.0,
    };
    let mut curriculum = StartCurriculum::default();
    let mut rng = Rng::new(5);
    let mut late_draws = [0usize; BINS];
    for episode in 0..3000 {
        let back = curriculum.draw(&mut rng);
        assert!((0.0..1.0).contains(&back), "{back}");
        let bin = bin_of(back);
        curriculum.observe(rng.uniform() < capture_chance(bin));
        curriculum.episode_ended();
        if episode >= 2000 {
            late_draws[bin] += 1;
        }
    }
    let rates = curriculum.rates();
    eprintln!("rates {rates:.2?}, last 1000 draws per bin {late_draws:?}");
    assert!(rates[..3].iter().all(|&r| r == 1.0), "{rates:?}");
    assert!(rates[7..].iter().all(|&r| r == 0.0), "{rates:?}");
    assert!(
        rates[3..7].iter().all(|&r| (0.15..=0.85).contains(&r)),
        "{rates:?}"
    );
    // Weights 0.05 at the ends against up to 0.30 in the middle: the middle four bins take
    // most draws, each several times an end bin's.
    let middle: usize = late_draws[3..7].iter().sum();
    assert!(middle > 650, "{late_draws:?}");
    let most_at_an_end = late_draws[..3]
        .iter()
        .chain(&late_draws[7..])
        .max()
        .unwrap();
    let least_in_the_middle = late_draws[3..7].iter().min().unwrap();
    assert!(*least_in_the_middle > 2 * most_at_an_end, "{late_draws:?}");
    // No bin is abandoned.
    assert!(late_draws.iter().all(|&n| n > 10), "{late_draws:?}");
}

#[test]
fn a_start_curriculum_survives_its_values_and_refuses_malformed_ones() {
    let mut curriculum = StartCurriculum::default();
    let mut rng = Rng::new(1);
    for i in 0..50 {
        curriculum.draw(&mut rng);
        curriculum.observe(i % 3 == 0);
        curriculum.episode_ended();
    }
    let values = curriculum.to_values();
    assert_eq!(values.len(), 2 * BINS);
    assert_eq!(values[BINS..].iter().sum::<f64>(), 50.0);
    assert_eq!(StartCurriculum::from_values(&values).unwrap(), curriculum);

    let refusal = |values: &[f64]| StartCurriculum::from_values(values).unwrap_err();
    assert_eq!(
        refusal(&values[1..]),
        "a start curriculum holds 20 values (10 rates, 10 counts), not 19"
    );
    let mut bad_rate = values.clone();
    bad_rate[2] = 1.5;
    assert_eq!(
        refusal(&bad_rate),
        "a start curriculum's rate 1.5 is outside [0, 1]"
    );
    let mut bad_count = values.clone();
    bad_count[BINS + 1] = 2.5;
    assert_eq!(
        refusal(&bad_count),
        "a start curriculum's episode count 2.5 is not a whole number"
    );
    let mut nan = values;
    nan[0] = f64::NAN;
    assert!(refusal(&nan).contains("outside [0, 1]"));
}

#[test]
fn an_episode_is_scored_in_the_bin_it_started_in_not_the_one_drawn() {
    let mut curriculum = StartCurriculum::default();
    let mut rng = Rng::new(2);
    let drawn = bin_of(curriculum.draw(&mut rng));
    // A way back that halved: the start lies in a nearer bin than drawn (or farther, for a
    // draw in bin 0).
    let started = if drawn == 0 {
        0.35
    } else {
        drawn as f64 / BINS as f64 / 2.0
    };
    assert_ne!(bin_of(started), drawn);
    curriculum.started_at(started);
    curriculum.observe(true);
    curriculum.episode_ended();
    let counts = |c: &StartCurriculum| c.to_values()[BINS..].to_vec();
    let mut expected = vec![0.0; BINS];
    expected[bin_of(started)] = 1.0;
    assert_eq!(counts(&curriculum), expected);
    assert_eq!(curriculum.rates()[bin_of(started)], 1.0);
    assert_eq!(curriculum.rates()[drawn], 0.5, "the drawn bin is untouched");
    // No capture pose fits: the episode starts at the paper's pose, all the way back.
    curriculum.draw(&mut rng);
    curriculum.started_at(1.0);
    curriculum.episode_ended();
    expected[BINS - 1] += 1.0;
    assert_eq!(counts(&curriculum), expected);
    // Between episodes it changes nothing.
    curriculum.started_at(0.0);
    curriculum.episode_ended();
    assert_eq!(counts(&curriculum), expected);
}

fn frontier() -> CaptureStarts {
    CaptureStarts {
        fraction: 1.0,
        anchor: CaptureAnchor::Cylinder,
        curriculum: CaptureCurriculum::Frontier,
        ..CaptureStarts::default()
    }
}

#[test]
fn a_frontier_pusher_scores_each_episode_by_its_capture_and_draws_more_where_some_capture() {
    // The arm holds still (zero torque) for five steps: only starts at the pocket capture.
    let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(frontier());
    let mut obs = [0.0f32; 10];
    let (mut next, mut reward, mut done) = ([0.0f32; 10], [0.0f32; 3], [false; 3]);
    for episode in 0..400u64 {
        env.set_training_episode(episode);
        env.reset(1000 + episode, &mut obs);
        for _ in 0..5 {
            env.step(&[0.0; 3], &mut next, &mut reward, &mut done);
        }
        env.training_episode_ended();
    }
    let rates = env.curriculum_rates();
    let values = env.training_starts_state();
    let counts = &values[BINS..];
    eprintln!("rates {rates:.2?}, episodes per bin {counts:?}");
    // Every episode was scored. Bin 0 (up to 5 cm of retreat) holds the starts whose
    // cylinder lies inside the 3 cm gate; from half the way back on, an arm that holds still
    // never captures. (A start whose drawn way back overlaps the cylinder halves it, and is
    // scored in the nearer bin it starts in: 73 of these 400, counted once by a print.)
    assert_eq!(counts.iter().sum::<f64>(), 400.0);
    assert!(rates[0] > 0.1, "{rates:?}");
    assert!(rates[5..].iter().all(|&r| r == 0.0), "{rates:?}");
    // So bin 0 is drawn more often than the others on average.
    let others = counts[1..].iter().sum::<f64>() / (BINS - 1) as f64;
    assert!(counts[0] > 1.2 * others, "{counts:?}");

    // A uniform curriculum keeps no state, and neither env takes another's values.
    let uniform = CaptureStarts {
        curriculum: CaptureCurriculum::Uniform,
        ..frontier()
    };
    let mut plain = Pusher::new(Pusher::HORIZON).with_capture_starts(uniform);
    assert!(plain.training_starts_state().is_empty());
    assert_eq!(
        plain.restore_training_starts(&values).unwrap_err(),
        "the saved training starts hold a start curriculum (20 values) and this env's \
         capture_start_curriculum is \"uniform\""
    );
    // The training log's line shows each bin's rate, "-" where no episode started yet.
    let summary = env.training_starts_summary().unwrap();
    let first = format!("from the pocket (- not yet tried): {:.2} ", rates[0]);
    assert!(summary.contains(&first), "{summary}");
    let mut fresh = Pusher::new(Pusher::HORIZON).with_capture_starts(frontier());
    assert!(
        fresh
            .training_starts_summary()
            .unwrap()
            .ends_with("): - - - - - - - - - -"),
        "{:?}",
        fresh.training_starts_summary()
    );
    assert_eq!(plain.training_starts_summary(), None);
    assert!(fresh.restore_training_starts(&values[..5]).is_err());
    fresh.restore_training_starts(&values).unwrap();
    assert_eq!(fresh.training_starts_state(), values);
}

#[test]
fn a_frontier_curriculum_with_a_ramp_or_without_the_cylinder_anchor_is_refused() {
    let ramped = CaptureStarts {
        ramp: 100,
        ..frontier()
    };
    assert_eq!(
        ramped.check().unwrap_err().to_string(),
        "capture_start_curriculum = \"frontier\" draws the way back from the capture itself: \
         capture_start_ramp must be 0"
    );
    let at_arm = CaptureStarts {
        anchor: CaptureAnchor::Arm,
        ..frontier()
    };
    assert_eq!(
        at_arm.check().unwrap_err().to_string(),
        "capture_start_curriculum = \"frontier\" needs capture_start_anchor = \"cylinder\": \
         only starts that place the arm choose its heading and its way back"
    );
}
