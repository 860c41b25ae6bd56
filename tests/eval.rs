//! The thesis's chapter 4 experiment on the default simulated population.
use handfit::sim::eval::{EvalConfig, EvalReport, replicate, run_experiment};

fn all_numbers(report: &EvalReport) -> Vec<f64> {
    let mut v = vec![
        report.hand_size_model.a,
        report.hand_size_model.b,
        report.hand_size_model.r2,
        report.summary.personalized.thesis_error,
        report.summary.personalized.frame_error,
        report.summary.fixed.thesis_error,
        report.summary.fixed.frame_error,
        report.summary.curl.thesis_error,
        report.summary.curl.frame_error,
    ];
    for u in &report.users {
        v.push(u.estimated_hand_size_cm);
        v.push(u.hand_size_error_cm);
        v.extend(u.base_persons.iter().map(|b| b.weight));
        for m in &u.motions {
            for r in [&m.personalized, &m.fixed, &m.curl] {
                v.extend(&r.ratios);
                v.extend(r.thesis_error.per_finger);
                v.extend(r.frame_error.per_finger);
                v.push(r.thesis_error.mean);
                v.push(r.frame_error.mean);
            }
        }
    }
    v
}

#[test]
fn default_population_runs_whole_and_finite() {
    let config = EvalConfig::default();
    let report = run_experiment(&config).expect("the default experiment runs");

    // Every claim is checked and all that fail are reported together.
    let mut failures: Vec<String> = report
        .refused
        .iter()
        .map(|r| format!("calibration of {} refused: {}", r.name, r.reason))
        .collect();
    assert_eq!(report.users.len() + report.refused.len(), 5);
    assert_eq!(report.representative_motions.len(), 4);
    assert_eq!(report.fixed_base, "synthetic-18.1");
    let numbers = all_numbers(&report);
    assert!(
        numbers.iter().all(|x| x.is_finite()),
        "a number is not finite"
    );
    // The JSON form holds no null where a number belongs.
    let json = serde_json::to_string(&report).unwrap();
    assert!(!json.contains("null"), "JSON has a null");

    let inside: Vec<_> = report
        .users
        .iter()
        .filter(|u| u.inside_base_range)
        .collect();
    assert!(
        inside.len() >= 3,
        "users 17.6, 19.1, 20.0 are inside 17.0..20.5"
    );

    for u in &report.users {
        assert_eq!(
            u.motions.len(),
            5,
            "4 representative motions and the bottle"
        );
        for m in &u.motions {
            for r in [&m.personalized.ratios, &m.fixed.ratios] {
                assert_eq!(r.len(), 4);
                let sum: f64 = r.iter().sum();
                assert!((sum - 1.0).abs() < 1e-6, "mean ratios sum to {sum}");
                assert!(r.iter().all(|x| (0.0..=1.0).contains(x)));
            }
        }
    }

    let s = &report.summary;
    if s.personalized.frame_error >= s.curl.frame_error {
        failures.push(format!(
            "personalized {:.2} deg vs curl {:.2} deg per frame",
            s.personalized.frame_error, s.curl.frame_error
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The thesis's two claims, held over ten independent simulated populations: a single
/// population of three base persons is too small to carry them (each base person's own
/// finger proportions tilt the hand-size line of eq 3.1), so they are asserted where
/// they mean something. `handfit eval --populations 30` prints the same figures.
#[test]
fn replicated_populations_support_the_thesis_claims() {
    let r = replicate(&EvalConfig::default(), 10, &mut |_| {}).expect("replication runs");
    assert_eq!(r.populations.len(), 10);
    assert!(
        r.populations.iter().all(|p| p.refused == 0),
        "no user is refused"
    );
    assert_eq!(
        r.inside_users, 30,
        "three users inside the base range per population"
    );
    assert!(
        r.median_inside_error_cm < 1.0,
        "median hand-size error inside the base range {:.2} cm",
        r.median_inside_error_cm
    );
    assert!(
        r.inside_below_1cm * 4 >= r.inside_users * 3,
        "{} of {} users inside the base range below 1.0 cm",
        r.inside_below_1cm,
        r.inside_users
    );
    assert!(
        r.personalized_frame_error < r.fixed_frame_error,
        "personalized {:.2} deg vs fixed {:.2} deg per frame over all users",
        r.personalized_frame_error,
        r.fixed_frame_error
    );
    assert!(r.personalized_frame_error < r.curl_frame_error);
}

#[test]
fn same_config_gives_the_same_report() {
    let mut config = EvalConfig::default();
    if let handfit::sim::eval::Population::Simulated {
        user_hand_sizes,
        base_trials,
        test_trials,
        ..
    } = &mut config.population
    {
        *user_hand_sizes = vec![18.0];
        *base_trials = 4;
        *test_trials = 2;
    }
    let a = serde_json::to_string(&run_experiment(&config).unwrap()).unwrap();
    let b = serde_json::to_string(&run_experiment(&config).unwrap()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn too_few_base_persons_is_an_error_not_a_panic() {
    let mut config = EvalConfig::default();
    if let handfit::sim::eval::Population::Simulated {
        base_hand_sizes, ..
    } = &mut config.population
    {
        *base_hand_sizes = vec![18.0];
    }
    let err = run_experiment(&config).unwrap_err();
    assert!(err.to_string().contains("two base persons"), "{err}");
}
