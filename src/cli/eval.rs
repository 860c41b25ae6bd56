//! `handfit eval`: the thesis's chapter 4 experiment on simulated people or on recordings,
//! printed as the thesis's tables (or as JSON), with an optional SVG plot of one trial.
//! The numbers come from [`crate::eval::run_experiment_with`]; this file only reads
//! inputs and prints.
use super::CliError;
use crate::estimation::{EstimatorKind, FINGERS, JointAngles, Recording};
use crate::eval::{
    CaptureRequest, Curves, EvalConfig, EvalReport, FamilyTable, Method, MethodResult,
    MethodTotals, MotionResult, Population, Replication, UserResult, replicate,
    run_experiment_with, run_family, steps,
};
use crate::sim::SimVersion;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// `--sim`: one simulator version, or the whole family.
#[derive(Debug, Clone, Copy)]
pub enum SimArg {
    One(SimVersion),
    All,
}

impl FromStr for SimArg {
    type Err = String;
    fn from_str(s: &str) -> Result<SimArg, String> {
        if s == "all" {
            return Ok(SimArg::All);
        }
        s.parse()
            .map(SimArg::One)
            .map_err(|e: String| format!("{e}, or all"))
    }
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum EstimatorArg {
    Likelihood,
    Euclidean,
}

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Base-person recordings (JSON, the form `POST /v1/base-persons` accepts); with
    /// `--user`, replaces the simulated population.
    #[arg(long, num_args = 1.., value_name = "FILE", requires = "user")]
    base: Vec<PathBuf>,
    /// Test-user recordings (JSON): each is calibrated from its fist only and tested on
    /// all its trials.
    #[arg(long, num_args = 1.., value_name = "FILE", requires = "base")]
    user: Vec<PathBuf>,
    /// Hand sizes of the simulated base persons (cm): by default the thesis's three,
    /// 17.0,18.1,20.5 (with `--sim v5`, and for v5 under `--sim all` always, the bundled
    /// profiles' 15.5,16.3,17.1,17.9,18.7,19.5,20.3,21.1,21.9).
    #[arg(long, value_delimiter = ',')]
    base_sizes: Vec<f64>,
    /// Hand sizes of the simulated test users (cm).
    #[arg(long, value_delimiter = ',', default_values_t = [16.0, 17.6, 19.1, 20.0, 21.5])]
    user_sizes: Vec<f64>,
    /// Trials per representative motion of each simulated base person.
    #[arg(long, default_value_t = 10)]
    base_trials: usize,
    /// Held-out trials per test motion of each simulated user.
    #[arg(long, default_value_t = 10)]
    test_trials: usize,
    /// Seed of the simulated population.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulator version: `v2` (the default); `v1`, the first simulator, for results
    /// comparable with earlier runs; `v3` (size-dominant), `v4` (placement and gain),
    /// `v5` (users wear another glove); or `all`: every method on every version, over
    /// `--populations` populations each, in one table.
    #[arg(long, default_value = "v2")]
    sim: SimArg,
    /// Switch these pieces of the simulator off (strip_geometry, mimicked_shapes,
    /// joint_coupling, motion_habits, glove_fit, hysteresis, glove_shift, short_strip,
    /// wrapped_objects, uniform_style, loose_donning, joint_gain, other_glove), to
    /// measure what each changes.
    #[arg(long, value_delimiter = ',', value_name = "PIECE")]
    sim_without: Vec<String>,
    /// Also repeat the simulated experiment on this many independent populations
    /// (seeds `seed`, `seed + 1`, ...) and print how its claims hold across them.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    populations: u64,
    #[arg(long, value_enum, default_value_t = EstimatorArg::Likelihood)]
    estimator: EstimatorArg,
    /// Points on normalized time for the thesis's error.
    #[arg(long, default_value_t = 50)]
    time_points: usize,
    /// Print the report as JSON instead of tables.
    #[arg(long)]
    json: bool,
    /// Draw true and estimated angle curves of one trial to this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
    /// User to plot, by position (0 = first).
    #[arg(long, default_value_t = 0)]
    plot_user: usize,
    /// Motion to plot.
    #[arg(long, default_value = "standard")]
    plot_motion: String,
    /// Trial to plot, by position.
    #[arg(long, default_value_t = 0)]
    plot_trial: usize,
}

fn read_recording(path: &Path) -> Result<Recording, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read recording {}: {e}", path.display()))?;
    let rec: Recording = serde_json::from_str(&text)
        .map_err(|e| format!("{} is not a recording: {e}", path.display()))?;
    Ok(rec)
}

fn check_sizes(what: &str, sizes: &[f64]) -> Result<(), CliError> {
    match sizes
        .iter()
        .find(|h| !(h.is_finite() && (5.0..=40.0).contains(*h)))
    {
        Some(h) => Err(format!("{what}: hand size {h} cm is outside 5..40 cm").into()),
        None => Ok(()),
    }
}

pub fn run(args: EvalArgs) -> Result<(), CliError> {
    let version = match args.sim {
        SimArg::One(v) => v,
        SimArg::All => SimVersion::V2,
    };
    let base_sizes = if !args.base_sizes.is_empty() {
        args.base_sizes.clone()
    } else if version == SimVersion::V5 {
        crate::sim::BUNDLED_HAND_SIZES.to_vec()
    } else {
        crate::sim::THESIS_BASE_HAND_SIZES.to_vec()
    };
    let mut config = EvalConfig::default();
    if !args.base.is_empty() {
        config.population = Population::Recordings {
            bases: args
                .base
                .iter()
                .map(|p| read_recording(p))
                .collect::<Result<_, _>>()?,
            users: args
                .user
                .iter()
                .map(|p| read_recording(p))
                .collect::<Result<_, _>>()?,
        };
    } else if let Population::Simulated {
        base_hand_sizes,
        user_hand_sizes,
        base_trials,
        test_trials,
        ..
    } = &mut config.population
    {
        check_sizes("--base-sizes", &base_sizes)?;
        check_sizes("--user-sizes", &args.user_sizes)?;
        if args.base_trials < 2 || args.test_trials < 1 {
            return Err("--base-trials must be at least 2 and --test-trials at least 1".into());
        }
        *base_hand_sizes = base_sizes;
        *user_hand_sizes = args.user_sizes.clone();
        *base_trials = args.base_trials;
        *test_trials = args.test_trials;
    }
    config.seed = args.seed;
    config.physics = version.physics().without(&args.sim_without)?;
    config.user_physics = version
        .user_physics()
        .map(|p| p.without(&args.sim_without))
        .transpose()?;
    config.time_points = args.time_points;
    config.estimator = match args.estimator {
        EstimatorArg::Likelihood => EstimatorKind::Likelihood,
        EstimatorArg::Euclidean => EstimatorKind::Euclidean,
    };
    if matches!(args.sim, SimArg::All) {
        return run_all(&args, &config);
    }
    if args.plot.is_some() {
        config.capture = Some(CaptureRequest {
            user: args.plot_user,
            motion: args.plot_motion.clone(),
            trial: args.plot_trial,
        });
    }

    let started = std::time::Instant::now();
    // Hidden at first: shown on stderr only once the run has taken more than a second.
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(steps(&config)),
        indicatif::ProgressDrawTarget::hidden(),
    );
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} ({elapsed})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let report = run_experiment_with(&config, &mut |name| {
        if bar.is_hidden() && started.elapsed() > std::time::Duration::from_secs(1) {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        bar.set_message(name.to_string());
        bar.inc(1);
    });
    bar.finish_and_clear();
    let report = report?;

    if let (Some(path), Some(curves)) = (&args.plot, &report.curves) {
        plot(path, curves)?;
        eprintln!("plot written to {}", path.display());
    }
    let replication = if args.populations > 1 {
        if !args.base.is_empty() {
            return Err(
                "--populations repeats the simulated experiment; it cannot be used with recordings"
                    .into(),
            );
        }
        let bar = indicatif::ProgressBar::new(args.populations);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} populations ({elapsed})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        let r = replicate(&config, args.populations as usize, &mut |_| bar.inc(1));
        bar.finish_and_clear();
        Some(r?)
    } else {
        None
    };
    if args.json {
        match &replication {
            Some(r) => println!(
                "{}",
                serde_json::to_string_pretty(
                    &serde_json::json!({ "report": report, "replication": r })
                )?
            ),
            None => println!("{}", serde_json::to_string_pretty(&report)?),
        }
    } else {
        print!("{}", render(&report));
        if let Some(r) = &replication {
            print!("{}", render_replication(r));
        }
        eprintln!("experiment took {:.2} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}

/// `--sim all`: every method on every member of the simulator family.
fn run_all(args: &EvalArgs, config: &EvalConfig) -> Result<(), CliError> {
    if !args.base.is_empty() {
        return Err(
            "--sim all runs the simulated family; it cannot be used with recordings".into(),
        );
    }
    if args.plot.is_some() || !args.sim_without.is_empty() {
        return Err("--sim all takes neither --plot nor --sim-without".into());
    }
    let started = std::time::Instant::now();
    let family = crate::sim::family();
    let populations = args.populations as usize;
    let bar = indicatif::ProgressBar::new((family.len() * populations) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} populations ({elapsed})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let out = run_family(config, &family, populations, &|| bar.inc(1));
    bar.finish_and_clear();
    let (_, table) = out?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "populations": populations,
                "family": table,
            }))?
        );
    } else {
        print!("{}", render_family(&table, populations));
        eprintln!("experiment took {:.2} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}

fn render_family(t: &FamilyTable, populations: usize) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Simulator family, {populations} population(s) per variant: per-frame error [deg], mean over every user / worst user's mean"
    );
    for v in &t.variants {
        let sizes: Vec<String> = v
            .base_hand_sizes
            .iter()
            .map(|h| format!("{h:.1}"))
            .collect();
        let _ = writeln!(
            out,
            "  {:<4} {} (simulator {}; base persons {} cm; {} users{})",
            v.name,
            v.description,
            v.simulator,
            sizes.join(","),
            v.users,
            if v.refused > 0 {
                format!(", {} refused", v.refused)
            } else {
                String::new()
            }
        );
    }
    let _ = write!(out, "{:<14}", "method");
    for v in &t.variants {
        let _ = write!(out, " {:>13}", v.name);
    }
    let _ = writeln!(out, " {:>13}", "across family");
    let _ = write!(out, "{:<14}", "");
    for _ in 0..=t.variants.len() {
        let _ = write!(out, " {:>6} {:>6}", "mean", "worst");
    }
    out.push('\n');
    let cell = |out: &mut String, c: &Option<crate::eval::FamilyCell>| match c {
        Some(c) => {
            let _ = write!(out, " {:>6.2} {:>6.2}", c.mean, c.worst);
        }
        None => {
            let _ = write!(out, " {:>6} {:>6}", "-", "-");
        }
    };
    for r in &t.rows {
        let _ = write!(out, "{:<14}", r.method.label());
        for c in &r.variants {
            cell(&mut out, c);
        }
        cell(&mut out, &r.across);
        out.push('\n');
    }
    let _ = writeln!(
        out,
        "user by user against personalized (the thesis), and the mean over own's:"
    );
    for r in &t.rows {
        if let Some(a) = &r.against_thesis {
            let _ = write!(
                out,
                "  {:<24} worse for {:>3} of {:>3} users",
                r.method.label(),
                a.worse,
                a.users
            );
            if a.worse > 0 {
                let _ = write!(
                    out,
                    " (at most +{:.2}, {})",
                    a.largest_excess, a.largest_excess_user
                );
            }
            if let Some(o) = r.over_own {
                let _ = write!(out, "; {o:.2} x own");
            }
            if a.worse > 0 {
                let by: Vec<String> = t
                    .variants
                    .iter()
                    .zip(&a.worse_by_variant)
                    .map(|(v, n)| format!("{} {n}", v.name))
                    .collect();
                let _ = write!(out, "; worse on {}", by.join(", "));
            }
            let _ = writeln!(out);
        }
    }
    let motions: Vec<&str> = t
        .rows
        .iter()
        .flat_map(|r| r.motions.iter().map(|c| c.motion.as_str()))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let _ = writeln!(
        out,
        "per motion, across the family (mean of the variant means):"
    );
    let _ = write!(out, "  {:<24}", "method");
    for m in &motions {
        let _ = write!(out, " {:>18}", m);
    }
    out.push('\n');
    for r in &t.rows {
        let _ = write!(out, "  {:<24}", r.method.label());
        for m in &motions {
            match r.motions.iter().find(|c| c.motion == *m) {
                Some(c) => {
                    let _ = write!(out, " {:>18.2}", c.mean);
                }
                None => {
                    let _ = write!(out, " {:>18}", "-");
                }
            }
        }
        out.push('\n');
    }
    let _ = writeln!(out, "worst users:");
    for r in &t.rows {
        if let Some(c) = &r.across {
            let _ = writeln!(
                out,
                "  {:<14} {} ({:.2})",
                r.method.label(),
                c.worst_user,
                c.worst
            );
        }
    }
    out
}

fn render_replication(r: &Replication) -> String {
    let mut out = String::new();
    let n = r.populations.len();
    let first = r.populations.first().map_or(0, |p| p.seed);
    let methods: Vec<Method> = r.methods.keys().copied().collect();
    let _ = writeln!(
        out,
        "\nReplication over {n} simulated populations (seeds {first}..{}): per-frame error [deg]",
        first + n as u64 - 1
    );
    let _ = write!(out, "{:>6} {:>12}", "seed", "max h err");
    for m in &methods {
        let _ = write!(out, " {:>8}", short_label(*m));
    }
    let _ = writeln!(out, " {:>10}", "pers-fixed");
    for p in &r.populations {
        let max = p
            .inside_hand_size_errors_cm
            .iter()
            .copied()
            .fold(0.0, f64::max);
        let s = &p.summary;
        let _ = write!(out, "{:>6} {:>9.2} cm", p.seed, max);
        for m in &methods {
            match s.methods.get(m) {
                Some(t) => {
                    let _ = write!(out, " {:>8.2}", t.frame_error);
                }
                None => {
                    let _ = write!(out, " {:>8}", "-");
                }
            }
        }
        let _ = writeln!(
            out,
            " {:>+10.2}{}",
            s.personalized_minus_fixed.frame_error,
            if p.refused > 0 {
                format!("  ({} refused)", p.refused)
            } else {
                String::new()
            }
        );
    }
    let _ = writeln!(
        out,
        "hand size, users inside the base range: {} of {} below 1.0 cm; median {:.2}, mean {:.2}, 90th percentile {:.2}, max {:.2} cm; every inside user below 1.0 cm in {} of {n} populations",
        r.inside_below_1cm,
        r.inside_users,
        r.median_inside_error_cm,
        r.mean_inside_error_cm,
        r.p90_inside_error_cm,
        r.max_inside_error_cm,
        r.populations_all_inside_below_1cm
    );
    let _ = writeln!(
        out,
        "hand size from the form of least leave-one-out error (eq 10.11), users inside the base range: median {:.2}, mean {:.2} cm",
        r.best_form_median_inside_error_cm, r.best_form_mean_inside_error_cm
    );
    let totals: Vec<String> = r
        .methods
        .iter()
        .map(|(m, f)| format!("{} {:.2}", m.label(), f.frame_error))
        .collect();
    let _ = writeln!(
        out,
        "per-frame error, mean over populations: {} deg; personalized beats fixed in {} of {n} populations",
        totals.join(", "),
        r.populations_personalized_better
    );
    render_replicated_totals(&mut out, r);
    render_replicated_motions(&mut out, r);
    out
}

/// Each method's mean errors over the populations, all users and inside users.
fn render_replicated_totals(out: &mut String, r: &Replication) {
    let _ = writeln!(
        out,
        "mean over populations [deg]:  {:>12} {:>12} {:>14} {:>14}",
        "thesis form", "per frame", "inside thesis", "inside frame"
    );
    for (m, f) in &r.methods {
        let _ = writeln!(
            out,
            "  {:<27} {:>12.2} {:>12.2} {:>14.2} {:>14.2}",
            m.description(),
            f.thesis_error,
            f.frame_error,
            f.inside_thesis_error,
            f.inside_frame_error
        );
    }
    let (a, i) = (
        &r.personalized_minus_fixed,
        &r.personalized_minus_fixed_inside,
    );
    let _ = writeln!(
        out,
        "  {:<27} {:>+12.2} {:>+12.2} {:>+14.2} {:>+14.2}",
        "personalized - fixed", a.thesis_error, a.frame_error, i.thesis_error, i.frame_error
    );
}

/// Per motion, each method's per-frame error averaged over the populations.
fn render_replicated_motions(out: &mut String, r: &Replication) {
    let methods: Vec<Method> = r.methods.keys().copied().collect();
    let mut motions: Vec<&String> = r
        .methods
        .values()
        .flat_map(|f| f.per_motion_frame_error.keys())
        .collect();
    motions.sort();
    motions.dedup();
    let _ = writeln!(
        out,
        "per-frame error per motion, mean over populations [deg]:"
    );
    let _ = write!(out, "{:<20}", "motion");
    for m in &methods {
        let _ = write!(out, " {:>8}", short_label(*m));
    }
    out.push('\n');
    for motion in motions {
        let _ = write!(out, "{:<20}", short(motion));
        for m in &methods {
            match r.methods[m].per_motion_frame_error.get(motion) {
                Some(v) => {
                    let _ = write!(out, " {v:>8.2}");
                }
                None => {
                    let _ = write!(out, " {:>8}", "-");
                }
            }
        }
        out.push('\n');
    }
}

const FINGER_NAMES: [&str; FINGERS] = ["thumb", "index", "middle", "ring", "little"];

fn short(name: &str) -> String {
    name.chars().take(18).collect()
}

/// A method's name cut to a table column.
fn short_label(m: Method) -> String {
    m.label().chars().take(8).collect()
}

/// The methods that appear anywhere in a user's results, in table order.
fn methods_of(user: &UserResult) -> Vec<Method> {
    let mut v: Vec<Method> = user
        .motions
        .iter()
        .flat_map(|m| m.methods.keys().copied())
        .collect();
    v.sort();
    v.dedup();
    v
}

fn ratio_table(out: &mut String, report: &EvalReport, user: &UserResult, method: Method) {
    let _ = write!(out, "{:<20}", "performed \\ ratio");
    for r in &report.representative_motions {
        let _ = write!(out, " {:>18}", short(r));
    }
    out.push('\n');
    for m in &user.motions {
        let Some(r) = m.get(method) else { continue };
        let _ = write!(out, "{:<20}", short(&m.motion));
        for r in &r.ratios {
            let _ = write!(out, " {r:>18.2}");
        }
        out.push('\n');
    }
}

fn error_table(
    out: &mut String,
    user: &UserResult,
    pick: &dyn Fn(&MethodResult) -> [f64; FINGERS + 1],
) {
    let _ = write!(out, "{:<20}", "motion");
    for f in FINGER_NAMES {
        let _ = write!(out, " {f:>7}");
    }
    let _ = writeln!(out, " {:>7}", "mean");
    for method in methods_of(user) {
        let _ = writeln!(out, "  [{}]", method.label());
        for m in &user.motions {
            let Some(r) = m.get(method) else { continue };
            let _ = write!(out, "{:<20}", short(&m.motion));
            for v in pick(r) {
                let _ = write!(out, " {v:>7.2}");
            }
            out.push('\n');
        }
    }
}

fn render_header(out: &mut String, report: &EvalReport) {
    let _ = writeln!(
        out,
        "Base persons: {}",
        report
            .bases
            .iter()
            .map(|b| format!(
                "{} ({:.1} cm, fist total {:.1})",
                b.name, b.hand_size_cm, b.fist_total
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let h = &report.hand_size_model;
    let _ = writeln!(
        out,
        "Hand-size model (eq 3.1): h = {:.5} * S_total + {:.3} (R² {:.3}); fixed model: {}; estimator: {}; simulator: {}\n",
        h.a,
        h.b,
        h.r2,
        report.fixed_base,
        report.estimator.name(),
        report.simulator
    );
}

fn render_hand_sizes(out: &mut String, report: &EvalReport) {
    let _ = writeln!(out, "Table 4.1: estimated vs true hand size [cm]");
    let _ = writeln!(
        out,
        "{:<12} {:>6} {:>9} {:>6}  {:<8} base persons (weight)",
        "user", "true", "estimated", "error", "range"
    );
    for u in &report.users {
        let bases = u
            .base_persons
            .iter()
            .map(|b| format!("{} ({:.2})", b.name, b.weight))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(
            out,
            "{:<12} {:>6.2} {:>9.2} {:>6.2}  {:<8} {}{}",
            u.name,
            u.true_hand_size_cm,
            u.estimated_hand_size_cm,
            u.hand_size_error_cm,
            if u.inside_base_range {
                "inside"
            } else {
                "outside"
            },
            bases,
            if u.extrapolated {
                " [extrapolated]"
            } else {
                ""
            }
        );
    }
    for r in &report.refused {
        let _ = writeln!(
            out,
            "{:<12} {:>6.2}  calibration refused: {}",
            r.name, r.true_hand_size_cm, r.reason
        );
    }
}

fn render_ratios(out: &mut String, report: &EvalReport) {
    for u in &report.users {
        let _ = writeln!(
            out,
            "\nTables 4.2-4.5 ({}): mean ratio r_p of each representative motion, personalized",
            u.name
        );
        ratio_table(out, report, u, Method::Personalized);
        let _ = writeln!(out, "  ... fixed model ({})", report.fixed_base);
        ratio_table(out, report, u, Method::Fixed);
    }
}

fn render_errors(out: &mut String, report: &EvalReport) {
    for u in &report.users {
        let _ = writeln!(
            out,
            "\nTables 4.6-4.9 ({}): joint-angle error [deg], thesis form (trial means, difference, mean over time)",
            u.name
        );
        error_table(out, u, &|r| r.thesis_error.row());
        let _ = writeln!(out, "  per-frame mean absolute error [deg]");
        error_table(out, u, &|r| r.frame_error.row());
    }
}

/// Table 4.10 in both error forms.
fn render_differences(out: &mut String, report: &EvalReport) {
    for (title, thesis) in [("thesis form", true), ("per-frame form", false)] {
        let _ = writeln!(
            out,
            "\nTable 4.10: personalized minus fixed [deg], mean of 15 joints, {title} (negative = personalized better)"
        );
        let _ = write!(out, "{:<20}", "motion");
        for u in &report.users {
            let _ = write!(out, " {:>10}", u.name);
        }
        out.push('\n');
        let pick = |r: &MethodResult| {
            if thesis {
                r.thesis_error.mean
            } else {
                r.frame_error.mean
            }
        };
        let diff = |m: &MotionResult| -> Option<f64> {
            Some(pick(m.get(Method::Personalized)?) - pick(m.get(Method::Fixed)?))
        };
        for motion in &report.test_motions {
            let _ = write!(out, "{:<20}", short(motion));
            for u in &report.users {
                match u
                    .motions
                    .iter()
                    .find(|m| &m.motion == motion)
                    .and_then(diff)
                {
                    Some(d) => {
                        let _ = write!(out, " {d:>+10.2}");
                    }
                    None => {
                        let _ = write!(out, " {:>10}", "-");
                    }
                }
            }
            out.push('\n');
        }
        let _ = write!(out, "{:<20}", "mean");
        for u in &report.users {
            let n = u.motions.len().max(1) as f64;
            let d: f64 = u.motions.iter().filter_map(diff).sum::<f64>() / n;
            let _ = write!(out, " {d:>+10.2}");
        }
        out.push('\n');
    }
}

fn render_summary(out: &mut String, report: &EvalReport) {
    let s = &report.summary;
    let _ = writeln!(
        out,
        "\nAll users and motions, mean joint-angle error [deg]:"
    );
    let _ = writeln!(
        out,
        "{:<24} {:>12} {:>12}",
        "method", "thesis form", "per frame"
    );
    let mut rows: Vec<(&str, MethodTotals)> = s
        .methods
        .iter()
        .map(|(m, t)| (m.description(), *t))
        .collect();
    rows.push(("personalized - fixed", s.personalized_minus_fixed));
    for (name, t) in rows {
        let _ = writeln!(
            out,
            "{name:<24} {:>12.2} {:>12.2}",
            t.thesis_error, t.frame_error
        );
    }
    if let Some(e) = s.max_hand_size_error_inside_cm {
        let _ = writeln!(
            out,
            "largest hand-size error of a user inside the base range: {e:.2} cm"
        );
    }
}

/// The report as the thesis's tables.
pub fn render(report: &EvalReport) -> String {
    let mut out = String::new();
    render_header(&mut out, report);
    render_hand_sizes(&mut out, report);
    render_ratios(&mut out, report);
    render_errors(&mut out, report);
    render_differences(&mut out, report);
    render_summary(&mut out, report);
    out
}

/// Each method's colour in a plot, by name and value.
fn color(m: Method) -> (&'static str, plotters::style::RGBColor) {
    use plotters::style::RGBColor;
    match m {
        Method::Personalized => ("blue", RGBColor(0, 0, 255)),
        Method::Fixed => ("red", RGBColor(255, 0, 0)),
        Method::Curl => ("grey", RGBColor(150, 150, 150)),
        Method::Own => ("green", RGBColor(0, 150, 0)),
        Method::Correlation => ("orange", RGBColor(230, 140, 0)),
        Method::ObjectShape => ("purple", RGBColor(140, 0, 170)),
        Method::Adaptive => ("cyan", RGBColor(0, 170, 200)),
        Method::Blend => ("brown", RGBColor(140, 90, 40)),
        Method::BlendFistRatio => ("black", RGBColor(0, 0, 0)),
        Method::BlendOpenFist => ("olive", RGBColor(120, 120, 0)),
        Method::BlendMixed => ("sienna", RGBColor(160, 82, 45)),
        Method::BlendMixedFistRatio => ("darkgreen", RGBColor(0, 100, 0)),
        Method::BlendMixedOpenFist => ("gold", RGBColor(200, 160, 0)),
        Method::BlendMeasured => ("navy", RGBColor(0, 0, 120)),
        Method::Enrolled => ("magenta", RGBColor(220, 0, 160)),
        Method::EnrolledRefit => ("pink", RGBColor(240, 120, 180)),
        Method::EnrolledGain => ("violet", RGBColor(150, 90, 220)),
        Method::EnrolledShrunk => ("crimson", RGBColor(200, 20, 60)),
        Method::EnrolledGainShrunk => ("indigo", RGBColor(75, 0, 130)),
        Method::Online => ("teal", RGBColor(0, 128, 128)),
        Method::MotionKnown => ("slate", RGBColor(112, 128, 144)),
    }
}

fn legend(c: &Curves) -> String {
    c.methods
        .keys()
        .map(|m| format!("{} ({})", m.label(), color(*m).0))
        .collect::<Vec<_>>()
        .join(", ")
}

fn plot(path: &Path, c: &Curves) -> Result<(), CliError> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (1500, 1500)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!(
            "{} performing {}: true (black), {}",
            c.user,
            c.motion,
            legend(c)
        ),
        ("sans-serif", 22),
    )?;
    let panels = root.split_evenly((FINGERS, 3));
    let joint_names = ["j1 DIP/IP", "j2 PIP/MCP", "j3 MCP/CMC"];
    let mut series: Vec<(&Vec<JointAngles>, RGBColor)> = vec![(&c.truth, BLACK)];
    series.extend(c.methods.iter().map(|(m, s)| (s, color(*m).1)));
    let n = c.truth.len().max(2);
    let y_max = series
        .iter()
        .flat_map(|(s, _)| s.iter().flat_map(|a| a.iter().copied()))
        .filter(|v| v.is_finite())
        .fold(10.0_f64, f64::max)
        * 1.1;
    for (k, panel) in panels.iter().enumerate() {
        let (i, j) = (k / 3, k % 3);
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{} {}", FINGER_NAMES[i], joint_names[j]),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(36)
            .build_cartesian_2d(0.0..(n - 1) as f64 / 75.0, 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc("s")
            .y_desc("deg")
            .max_light_lines(0)
            .draw()?;
        for (s, color) in &series {
            chart.draw_series(LineSeries::new(
                s.iter()
                    .enumerate()
                    .map(|(t, a)| (t as f64 / 75.0, a[(i, j)])),
                color.stroke_width(2),
            ))?;
        }
    }
    root.present()?;
    Ok(())
}
