//! The experiment on every member of the simulator family ([`crate::sim::family`]):
//! each method over each variant's populations, and one table of what it gives.
//!
//! A method is claimed on the whole family, not on one simulator, since each variant
//! says differently what makes people differ. Decisions made here:
//! - A user's per-frame error for a method is the mean over the user's motions that
//!   the method applies to of the motion's per-frame error (as [`super::Summary`]
//!   averages motions).
//! - A variant's mean is the mean over every user of every population of those user
//!   means; its worst user is the largest of them.
//! - Across the family: the mean of the variant means (each variant weighs the same,
//!   whatever its number of users) and the worst user of any variant, over the variants
//!   the method applies to.
//! - Version 5 uses its own base persons' hand sizes (the bundled profiles'); every
//!   other variant the experiment's.
//! - Populations run on every core at once; each is independent and seeded, and the
//!   results are put back in seed order, so the table is that of a run on one core.
use super::method::Method;
use super::report::UserResult;
use super::{EvalConfig, EvalError, Population, run_experiment};
use crate::sim::{Variant, describe};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One variant's experiment over its populations.
#[derive(Debug, Clone)]
pub struct VariantRun {
    pub name: String,
    pub description: String,
    /// What the reports call its simulator.
    pub simulator: String,
    pub base_hand_sizes: Vec<f64>,
    /// Per population, in seed order: the seed and its users' results.
    pub populations: Vec<(u64, Vec<UserResult>)>,
    /// Users whose calibration was refused, over all populations.
    pub refused: usize,
}

/// One method on one variant (or across the family), per-frame error in degrees.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyCell {
    /// Mean over users of each user's mean per-frame error.
    pub mean: f64,
    /// The largest user mean.
    pub worst: f64,
    /// Who that is (`"seed <s> <user>"`, across the family prefixed by the variant).
    pub worst_user: String,
    /// Users the method was scored on.
    pub users: usize,
}

/// One method against the thesis's (`personalized`), user by user over the family.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgainstThesis {
    /// Users both were scored on.
    pub users: usize,
    /// Users for whom this method's per-frame error exceeds the thesis's.
    pub worse: usize,
    /// The largest excess, degrees (0 when it is never worse), and whose.
    pub largest_excess: f64,
    pub largest_excess_user: String,
    /// `worse`, variant by variant, in the order of [`FamilyTable::variants`]: where
    /// the thesis's method holds its own.
    pub worse_by_variant: Vec<usize>,
}

/// One method on one motion across the family.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MotionCell {
    pub motion: String,
    /// The mean over the variants of each variant's mean over its users' per-frame
    /// error on this motion, degrees.
    pub mean: f64,
}

/// One method's cells.
#[derive(Debug, Clone, Serialize)]
pub struct FamilyRow {
    pub method: Method,
    /// In the order of [`FamilyTable::variants`]; `None` where the method applied to
    /// no user.
    pub variants: Vec<Option<FamilyCell>>,
    /// Over every variant it applies to.
    pub across: Option<FamilyCell>,
    /// User by user against `personalized`, over every variant.
    pub against_thesis: Option<AgainstThesis>,
    /// The across-family mean over `own`'s (the limit), when both apply.
    pub over_own: Option<f64>,
    /// Across the family, motion by motion in name order: which motions a method's
    /// error comes from.
    pub motions: Vec<MotionCell>,
}

/// What a variant was.
#[derive(Debug, Clone, Serialize)]
pub struct VariantSummary {
    pub name: String,
    pub description: String,
    pub simulator: String,
    pub base_hand_sizes: Vec<f64>,
    pub seeds: Vec<u64>,
    pub users: usize,
    pub refused: usize,
}

/// The family's table: rows are methods, columns variants.
#[derive(Debug, Clone, Serialize)]
pub struct FamilyTable {
    pub variants: Vec<VariantSummary>,
    pub rows: Vec<FamilyRow>,
}

/// A user's mean per-frame error for `m` over the motions it applies to.
pub fn user_frame_error(user: &UserResult, m: Method) -> Option<f64> {
    let v: Vec<f64> = user
        .motions
        .iter()
        .filter_map(|r| r.get(m))
        .map(|r| r.frame_error.mean)
        .collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn cell(run: &VariantRun, m: Method) -> Option<FamilyCell> {
    let mut sum = 0.0;
    let mut n = 0usize;
    let mut worst: Option<(f64, String)> = None;
    for (seed, users) in &run.populations {
        for u in users {
            let Some(e) = user_frame_error(u, m) else {
                continue;
            };
            sum += e;
            n += 1;
            if worst.as_ref().is_none_or(|(w, _)| e > *w) {
                worst = Some((e, format!("seed {seed} {}", u.name)));
            }
        }
    }
    let (worst, worst_user) = worst?;
    Some(FamilyCell {
        mean: sum / n as f64,
        worst,
        worst_user,
        users: n,
    })
}

fn across(names: &[String], cells: &[Option<FamilyCell>]) -> Option<FamilyCell> {
    let present: Vec<(&String, &FamilyCell)> = names
        .iter()
        .zip(cells)
        .filter_map(|(n, c)| c.as_ref().map(|c| (n, c)))
        .collect();
    let (name, w) = present
        .iter()
        .copied()
        .reduce(|a, b| if b.1.worst > a.1.worst { b } else { a })?;
    Some(FamilyCell {
        mean: present.iter().map(|(_, c)| c.mean).sum::<f64>() / present.len() as f64,
        worst: w.worst,
        worst_user: format!("{name} {}", w.worst_user),
        users: present.iter().map(|(_, c)| c.users).sum(),
    })
}

fn against_thesis(runs: &[VariantRun], m: Method) -> Option<AgainstThesis> {
    let mut out = AgainstThesis {
        users: 0,
        worse: 0,
        largest_excess: 0.0,
        largest_excess_user: String::new(),
        worse_by_variant: vec![0; runs.len()],
    };
    for (v, r) in runs.iter().enumerate() {
        for (seed, users) in &r.populations {
            for u in users {
                let (Some(e), Some(t)) = (
                    user_frame_error(u, m),
                    user_frame_error(u, Method::Personalized),
                ) else {
                    continue;
                };
                out.users += 1;
                if e > t {
                    out.worse += 1;
                    out.worse_by_variant[v] += 1;
                    if e - t > out.largest_excess {
                        out.largest_excess = e - t;
                        out.largest_excess_user = format!("{} seed {seed} {}", r.name, u.name);
                    }
                }
            }
        }
    }
    (out.users > 0).then_some(out)
}

/// `m` motion by motion: per variant the mean over the users who did the motion, then
/// the mean over the variants where anyone did (as [`across`] weighs variants).
fn per_motion(runs: &[VariantRun], m: Method) -> Vec<MotionCell> {
    let mut variant_means: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for r in runs {
        let mut sums: BTreeMap<&str, (f64, usize)> = BTreeMap::new();
        for u in r.populations.iter().flat_map(|(_, users)| users) {
            for mo in &u.motions {
                if let Some(res) = mo.get(m) {
                    let e = sums.entry(mo.motion.as_str()).or_default();
                    e.0 += res.frame_error.mean;
                    e.1 += 1;
                }
            }
        }
        for (motion, (sum, n)) in sums {
            variant_means
                .entry(motion)
                .or_default()
                .push(sum / n as f64);
        }
    }
    variant_means
        .into_iter()
        .map(|(motion, means)| MotionCell {
            motion: motion.to_string(),
            mean: means.iter().sum::<f64>() / means.len() as f64,
        })
        .collect()
}

/// The table of these runs: every method that was scored on some user of some run,
/// in [`Method`] order.
pub fn tabulate(runs: &[VariantRun]) -> FamilyTable {
    let methods: BTreeSet<Method> = runs
        .iter()
        .flat_map(|r| &r.populations)
        .flat_map(|(_, users)| users)
        .flat_map(|u| &u.motions)
        .flat_map(|m| m.methods.keys().copied())
        .collect();
    let names: Vec<String> = runs.iter().map(|r| r.name.clone()).collect();
    let mut rows: Vec<FamilyRow> = methods
        .into_iter()
        .map(|m| {
            let variants: Vec<Option<FamilyCell>> = runs.iter().map(|r| cell(r, m)).collect();
            FamilyRow {
                method: m,
                across: across(&names, &variants),
                variants,
                against_thesis: against_thesis(runs, m),
                over_own: None,
                motions: per_motion(runs, m),
            }
        })
        .collect();
    let own = rows
        .iter()
        .find(|r| r.method == Method::Own)
        .and_then(|r| r.across.as_ref().map(|c| c.mean));
    for r in &mut rows {
        r.over_own = own
            .zip(r.across.as_ref())
            .filter(|(o, _)| *o > 0.0)
            .map(|(o, c)| c.mean / o);
    }
    FamilyTable {
        variants: runs
            .iter()
            .map(|r| VariantSummary {
                name: r.name.clone(),
                description: r.description.clone(),
                simulator: r.simulator.clone(),
                base_hand_sizes: r.base_hand_sizes.clone(),
                seeds: r.populations.iter().map(|(s, _)| *s).collect(),
                users: r.populations.iter().map(|(_, u)| u.len()).sum(),
                refused: r.refused,
            })
            .collect(),
        rows,
    }
}

/// `config` as `variant` runs it on population `k` (seed `config.seed + k`).
pub fn variant_config(config: &EvalConfig, variant: &Variant, k: usize) -> EvalConfig {
    let mut c = EvalConfig {
        seed: config.seed.wrapping_add(k as u64),
        physics: variant.base,
        user_physics: (variant.users != variant.base).then_some(variant.users),
        capture: None,
        ..config.clone()
    };
    if let (
        Some(sizes),
        Population::Simulated {
            base_hand_sizes, ..
        },
    ) = (variant.base_hand_sizes, &mut c.population)
    {
        *base_hand_sizes = sizes.to_vec();
    }
    c
}

type Job = Result<(Vec<UserResult>, usize), EvalError>;

/// Runs the simulated experiment of `config` on every variant of `variants`, on
/// `populations` populations each (seeds `config.seed`, `config.seed + 1`, ...), and
/// tabulates it; calls `step` after each population of each variant (from any thread).
pub fn run_family(
    config: &EvalConfig,
    variants: &[Variant],
    populations: usize,
    step: &(dyn Fn() + Sync),
) -> Result<(Vec<VariantRun>, FamilyTable), EvalError> {
    if !matches!(config.population, Population::Simulated { .. }) {
        return Err(EvalError::Invalid(
            "the simulator family needs a simulated population, not recordings".into(),
        ));
    }
    if populations == 0 || variants.is_empty() {
        return Err(EvalError::Invalid(
            "the simulator family needs at least one variant and one population".into(),
        ));
    }
    let jobs: Vec<EvalConfig> = variants
        .iter()
        .flat_map(|v| (0..populations).map(move |k| variant_config(config, v, k)))
        .collect();
    let results: Mutex<Vec<Option<Job>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    let out = run_experiment(job).map(|r| (r.users, r.refused.len()));
                    // A poisoned lock means another worker panicked; the scope
                    // re-raises that panic once every worker has ended.
                    if let Ok(mut all) = results.lock() {
                        all[i] = Some(out);
                    }
                    step();
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| EvalError::Invalid("a population's run failed".into()))?;
    let mut results = results.into_iter();
    let mut runs = Vec::with_capacity(variants.len());
    for (v, first) in variants.iter().zip(jobs.chunks(populations)) {
        let mut run = VariantRun {
            name: v.name.to_string(),
            description: v.description.to_string(),
            simulator: describe(first[0].physics, first[0].user_physics),
            base_hand_sizes: match &first[0].population {
                Population::Simulated {
                    base_hand_sizes, ..
                } => base_hand_sizes.clone(),
                Population::Recordings { .. } => Vec::new(),
            },
            populations: Vec::with_capacity(populations),
            refused: 0,
        };
        for job in first {
            let out = results
                .next()
                .flatten()
                .ok_or_else(|| EvalError::Invalid("a population was not run".into()))?;
            let (users, refused) = out?;
            run.populations.push((job.seed, users));
            run.refused += refused;
        }
        runs.push(run);
    }
    let table = tabulate(&runs);
    Ok((runs, table))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::report::{MethodResult, MotionResult};
    use crate::eval::scoring::ErrorSummary;
    use std::collections::BTreeMap;

    fn result(e: f64) -> MethodResult {
        let s = ErrorSummary {
            per_finger: [e; 5],
            mean: e,
        };
        MethodResult {
            ratios: Vec::new(),
            thesis_error: s.clone(),
            frame_error: s,
        }
    }

    /// A user with one motion per entry of `motions`, each with the given methods'
    /// per-frame errors.
    fn user(name: &str, motions: &[&[(Method, f64)]]) -> UserResult {
        UserResult {
            name: name.into(),
            true_hand_size_cm: 18.0,
            estimated_hand_size_cm: 18.0,
            hand_size_error_cm: 0.0,
            inside_base_range: true,
            extrapolated: false,
            best_form_hand_size_cm: 18.0,
            best_form_hand_size_error_cm: 0.0,
            base_persons: Vec::new(),
            motions: motions
                .iter()
                .enumerate()
                .map(|(k, ms)| MotionResult {
                    motion: format!("m{k}"),
                    n_trials: 1,
                    n_frames: 1,
                    methods: ms
                        .iter()
                        .map(|(m, e)| (*m, result(*e)))
                        .collect::<BTreeMap<_, _>>(),
                })
                .collect(),
        }
    }

    fn run(name: &str, populations: Vec<(u64, Vec<UserResult>)>) -> VariantRun {
        VariantRun {
            name: name.into(),
            description: String::new(),
            simulator: name.into(),
            base_hand_sizes: vec![17.0, 18.1],
            populations,
            refused: 0,
        }
    }

    #[test]
    fn means_and_worst_users_by_hand() {
        use Method::{Fixed, ObjectShape, Personalized};
        let a = run(
            "a",
            vec![
                (
                    1,
                    vec![
                        // Personalized 4 and 6 over two motions: the user's mean is 5.
                        user(
                            "u1",
                            &[&[(Personalized, 4.0), (Fixed, 1.0)], &[(Personalized, 6.0)]],
                        ),
                        user(
                            "u2",
                            &[&[(Personalized, 9.0), (Fixed, 3.0), (ObjectShape, 2.0)]],
                        ),
                    ],
                ),
                (2, vec![user("u1", &[&[(Personalized, 1.0), (Fixed, 8.0)]])]),
            ],
        );
        let b = run(
            "b",
            vec![(1, vec![user("u1", &[&[(Personalized, 2.0), (Fixed, 2.0)]])])],
        );
        let t = tabulate(&[a, b]);
        let methods: Vec<Method> = t.rows.iter().map(|r| r.method).collect();
        assert_eq!(methods, [Personalized, Fixed, ObjectShape]);
        let p = &t.rows[0];
        let pa = p.variants[0].as_ref().unwrap();
        assert_eq!(pa.mean, 5.0); // (5 + 9 + 1) / 3
        assert_eq!(pa.worst, 9.0);
        assert_eq!(pa.worst_user, "seed 1 u2");
        assert_eq!(pa.users, 3);
        let pb = p.variants[1].as_ref().unwrap();
        assert_eq!((pb.mean, pb.worst, pb.users), (2.0, 2.0, 1));
        let across = p.across.as_ref().unwrap();
        assert_eq!(across.mean, 3.5); // mean of the variant means 5 and 2
        assert_eq!(across.worst, 9.0);
        assert_eq!(across.worst_user, "a seed 1 u2");
        assert_eq!(across.users, 4);
        // Fixed: variant a's worst is population 2's user.
        let f = t.rows[1].variants[0].as_ref().unwrap();
        assert_eq!(f.mean, 4.0); // (1 + 3 + 8) / 3
        assert_eq!(f.worst_user, "seed 2 u1");
        // Object shape applies to one user of variant a only.
        let o = &t.rows[2];
        assert_eq!(o.variants[0].as_ref().unwrap().users, 1);
        assert!(o.variants[1].is_none());
        assert_eq!(o.across.as_ref().unwrap().mean, 2.0);
        assert_eq!(t.variants[0].seeds, [1, 2]);
        assert_eq!(t.variants[0].users, 3);
        // Fixed against personalized: worse only for population 2's u1 of a (8 > 1);
        // equal is not worse (b's 2 and 2).
        let fa = t.rows[1].against_thesis.as_ref().unwrap();
        assert_eq!((fa.worse, fa.users), (1, 4));
        assert_eq!(fa.worse_by_variant, [1, 0]);
        assert_eq!(fa.largest_excess_user, "a seed 2 u1");
        // Personalized by motion: m0 is (4 + 9 + 1) / 3 on a and 2 on b, so their mean;
        // m1 only a's u1 did.
        let motions: Vec<(&str, f64)> = p
            .motions
            .iter()
            .map(|c| (c.motion.as_str(), c.mean))
            .collect();
        assert_eq!(motions.len(), 2);
        assert_eq!(motions[0].0, "m0");
        assert!((motions[0].1 - (14.0 / 3.0 + 2.0) / 2.0).abs() < 1e-12);
        assert_eq!(motions[1], ("m1", 6.0));
    }

    #[test]
    fn user_frame_error_is_over_the_motions_the_method_applies_to() {
        let u = user(
            "u",
            &[
                &[(Method::Curl, 3.0)],
                &[(Method::Curl, 5.0), (Method::Own, 1.0)],
                &[],
            ],
        );
        assert_eq!(user_frame_error(&u, Method::Curl), Some(4.0));
        assert_eq!(user_frame_error(&u, Method::Own), Some(1.0));
        assert_eq!(user_frame_error(&u, Method::Adaptive), None);
    }

    #[test]
    fn version_5_takes_the_bundled_base_persons_and_others_the_experiments() {
        let config = EvalConfig::default();
        let family = crate::sim::family();
        for v in &family {
            let c = variant_config(&config, v, 3);
            assert_eq!(c.seed, config.seed + 3);
            let Population::Simulated {
                base_hand_sizes, ..
            } = &c.population
            else {
                panic!("simulated")
            };
            if v.name == "v5" {
                assert_eq!(base_hand_sizes, &crate::sim::BUNDLED_HAND_SIZES.to_vec());
                assert_eq!(c.user_physics, Some(crate::sim::Physics::V5_USERS));
            } else {
                assert_eq!(
                    base_hand_sizes,
                    &crate::sim::THESIS_BASE_HAND_SIZES.to_vec()
                );
                assert_eq!(c.user_physics, None);
            }
            assert_eq!(c.physics, v.base);
        }
    }
}
