//! The embedding example (`examples/embed.rs`), run as a test: every step
//! an embedding program takes works, and gives what the example says.

#[path = "../examples/embed.rs"]
mod embed;

#[test]
fn issue_15_the_embedding_example_runs() {
    let work = std::env::temp_dir().join(format!("mmpipe-embed-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    let summary = embed::run(&work).expect("the example runs");
    assert!(
        summary.smoothed_mean > 0.0 && summary.smoothed_mean < 255.0,
        "{summary:?}"
    );
    assert_eq!(summary.trials.len(), 4, "{summary:?}");
    assert!(summary.trials.iter().all(|(_, m)| m.is_some()), "{summary:?}");
    let best = summary
        .trials
        .iter()
        .min_by(|a, b| a.1.partial_cmp(&b.1).unwrap())
        .map(|t| t.0);
    assert_eq!(summary.best_sigma, best, "the best trial is the lowest delta_p");
    assert_eq!(summary.batch_done, 3);
    assert_eq!(
        summary.batch_events,
        1 + 3 * 2,
        "start, then item and done per input"
    );
    for seed in 1..=3 {
        assert!(work.join(format!("smoothed/scene-{seed}/smoothed.png")).is_file());
    }
    assert!(
        summary
            .mistake
            .contains("parameter `sigma` = -1.0 is out of range"),
        "{}",
        summary.mistake
    );
    assert!(
        summary.mistake.contains("smooth.sigma"),
        "names the value's source:\n{}",
        summary.mistake
    );
    assert_eq!(
        summary.given_mean, summary.smoothed_mean,
        "the scene given in memory is smoothed as the generated one"
    );
    let _ = std::fs::remove_dir_all(&work);
}
