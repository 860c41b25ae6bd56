//! `handfit profiles`: regenerates the synthetic base persons of `profiles/` with the
//! simulator: for each, the recording (a bare recording, which `POST /v1/base-persons`
//! takes as `{"recording": ...}`) and the profile fitted from exactly that recording,
//! plus a README that says what they are.
use super::CliError;
use crate::estimation::{BasePerson, Recording, fit_base_person};
use crate::sim::eval::synthetic_base_persons;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct ProfilesArgs {
    /// Directory to write into (created if missing).
    #[arg(long, default_value = "profiles")]
    out: PathBuf,
    /// Hand sizes of the synthetic base persons (cm).
    #[arg(long, value_delimiter = ',', default_values_t = [17.0, 18.1, 20.5])]
    sizes: Vec<f64>,
    /// Trials per representative motion.
    #[arg(long, default_value_t = 10)]
    trials: usize,
    /// Seed of the simulated persons (the default is the one `handfit eval` uses).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Decimal places kept in the files: far below the simulated noise, and it keeps them small.
const DECIMALS: i32 = 4;

fn round_numbers(v: &mut serde_json::Value) {
    let scale = 10f64.powi(DECIMALS);
    match v {
        serde_json::Value::Number(n) => {
            if let Some(x) = n.as_f64().filter(|_| !n.is_i64() && !n.is_u64()) {
                let r = (x * scale).round() / scale;
                if let Some(rn) = serde_json::Number::from_f64(r) {
                    *n = rn;
                }
            }
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(round_numbers),
        serde_json::Value::Object(o) => o.values_mut().for_each(round_numbers),
        _ => {}
    }
}

/// `value` with its numbers rounded, read back as `T` (so what is written is what is used).
fn rounded<T: serde::Serialize + serde::de::DeserializeOwned>(value: &T) -> Result<T, CliError> {
    let mut json = serde_json::to_value(value)?;
    round_numbers(&mut json);
    Ok(serde_json::from_value(json)?)
}

fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), CliError> {
    let text = serde_json::to_string(value)?;
    // Written whole to a temporary file, then renamed over the old one.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text + "\n")
        .map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(())
}

fn readme(args: &ProfilesArgs, names: &[(String, f64)]) -> String {
    let sizes: Vec<String> = args.sizes.iter().map(|h| format!("{h:.1}")).collect();
    let mut list = String::new();
    for (name, h) in names {
        list.push_str(&format!(
            "- `{name}` ({h:.1} cm): `{name}.recording.json`, `{name}.profile.json`\n"
        ));
    }
    format!(
        "# Synthetic base persons\n\n\
         These base persons are **synthetic**: no person wore a glove to make them. The glove\n\
         simulator of `handfit` (`src/sim/`) generated each recording (simulated hands of the\n\
         given hand sizes, with individual variation, performing the four representative\n\
         motions of candidate 2, {trials} trials each, plus a clenched fist), and each profile is\n\
         the base person fitted from exactly that recording. They let the server and the\n\
         experiment run without hardware; replace them with real recordings for real use.\n\n\
         {list}\n\
         At start the server loads `*.profile.json` into a database that has never held a\n\
         base person (a new one), once: base persons deleted later do not come back.\n\
         Each `*.recording.json` holds a bare recording; `POST /v1/base-persons` takes it\n\
         wrapped, as `{{\"recording\": <the file's contents>}}`, and fits it again.\n\
         Numbers are rounded to {DECIMALS} decimals.\n\n\
         Regenerate with:\n\n\
         ```sh\n\
         cargo run --release -- profiles --out profiles --sizes {sizes} --trials {trials} --seed {seed}\n\
         ```\n",
        trials = args.trials,
        sizes = sizes.join(","),
        seed = args.seed,
    )
}

pub fn run(args: ProfilesArgs) -> Result<(), CliError> {
    if args.trials < 2 {
        return Err("--trials must be at least 2 (covariances need repeated trials)".into());
    }
    if let Some(h) = args
        .sizes
        .iter()
        .find(|h| !(h.is_finite() && (5.0..=40.0).contains(*h)))
    {
        return Err(format!("--sizes: hand size {h} cm is outside 5..40 cm").into());
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let mut names = Vec::new();
    for (_, rec) in synthetic_base_persons(&args.sizes, args.trials, args.seed) {
        let rec: Recording = rounded(&rec)?;
        let (profile, _) =
            fit_base_person(&rec).map_err(|e| format!("fitting {}: {e}", rec.name))?;
        let profile: BasePerson = rounded(&profile)?;
        profile
            .validate()
            .map_err(|e| format!("profile {} after rounding: {e}", profile.name))?;
        write_json(&args.out.join(format!("{}.recording.json", rec.name)), &rec)?;
        write_json(
            &args.out.join(format!("{}.profile.json", profile.name)),
            &profile,
        )?;
        eprintln!("wrote {} ({:.1} cm)", rec.name, rec.hand_size_cm);
        names.push((rec.name.clone(), rec.hand_size_cm));
    }
    std::fs::write(args.out.join("README.md"), readme(&args, &names))
        .map_err(|e| format!("cannot write README in {}: {e}", args.out.display()))?;
    Ok(())
}
