//! The thesis's chapter 4 experiment on the default simulated population.
use handfit::sim::eval::{EvalConfig, EvalReport, run_experiment};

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
fn default_population_reproduces_the_thesis_claims() {
    let config = EvalConfig::default();
    let report = run_experiment(&config).expect("the default experiment runs");

    assert!(
        report.refused.is_empty(),
        "calibrations refused: {:?}",
        report.refused
    );
    assert_eq!(report.users.len(), 5);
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
    for u in &inside {
        assert!(
            u.hand_size_error_cm < 1.0,
            "{}: estimated {:.2} cm for {:.2} cm",
            u.name,
            u.estimated_hand_size_cm,
            u.true_hand_size_cm
        );
    }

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
    assert!(
        s.personalized.frame_error < s.fixed.frame_error,
        "personalized {:.2} deg vs fixed {:.2} deg per frame",
        s.personalized.frame_error,
        s.fixed.frame_error
    );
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
