//! `ggflow train`: the learned parameter predictor (thesis Fig. 6.1) from paired takes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use ggflow_motion::db::Database;
use ggflow_param_model::{train, training_set_from_db, LldSet, Split, TrainConfig, WindowOptions};

use crate::error::CliError;

#[derive(Args)]
pub struct TrainArgs {
    /// The speech of the database's takes: WAV files or folders holding them, matched to the
    /// takes by name (`take.wav` for take `take`, as `ggflow db build` names takes). Without
    /// it, the WAV recorded beside each take's BVH when the database was built.
    pub corpus: Vec<PathBuf>,
    /// The gesture database whose stroke timings and parameters are the targets.
    #[arg(long)]
    pub db: PathBuf,
    /// Where to write the model (safetensors).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Training epochs.
    #[arg(long, default_value_t = 70)]
    pub epochs: usize,
    /// Fraction of the strokes held out for the report (thesis: 5 %).
    #[arg(long, default_value_t = 0.05)]
    pub heldout: f64,
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Train on the 25 eGeMAPS columns instead of the 18 GeMAPS ones.
    #[arg(long)]
    pub egemaps: bool,
    /// Print the held-out report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Print the loss per epoch.
    #[arg(short, long)]
    pub verbose: bool,
}

/// WAV files under `paths` by file stem.
fn wavs_by_stem(paths: &[PathBuf]) -> Result<BTreeMap<String, PathBuf>, CliError> {
    let mut found = BTreeMap::new();
    let mut add = |p: &Path| {
        if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("wav")) {
            if let Some(stem) = p.file_stem() {
                found.entry(stem.to_string_lossy().into_owned()).or_insert_with(|| p.to_path_buf());
            }
        }
    };
    for path in paths {
        if path.is_dir() {
            let entries = std::fs::read_dir(path).map_err(CliError::io(path))?;
            let mut files: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
            files.sort();
            files.iter().for_each(|f| add(f));
        } else if path.exists() {
            add(path);
        } else {
            return Err(CliError::Usage(format!("{}: no such file or folder", path.display())));
        }
    }
    Ok(found)
}

pub fn train_command(args: TrainArgs) -> ExitCode {
    crate::error::exit_code(run(&args))
}

fn run(args: &TrainArgs) -> Result<(), CliError> {
    let db = Database::load(&args.db)?;
    let wavs = wavs_by_stem(&args.corpus)?;
    let mut pairs = Vec::new();
    let mut unpaired = Vec::new();
    for (i, take) in db.takes().iter().enumerate() {
        let recorded = take.audio.as_ref().map(PathBuf::from).filter(|p| p.is_file());
        match wavs.get(&take.name).cloned().or(recorded) {
            Some(wav) => pairs.push((i, wav)),
            None => unpaired.push(take.name.clone()),
        }
    }
    if pairs.is_empty() {
        let takes = db.takes().iter().map(|t| t.name.clone()).collect();
        return Err(CliError::NoSpeech { db: args.db.clone(), takes });
    }
    if !unpaired.is_empty() {
        eprintln!("note: no speech for {} take(s), left out: {}", unpaired.len(), unpaired.join(", "));
    }
    let options =
        WindowOptions { set: if args.egemaps { LldSet::Egemaps } else { LldSet::Gemaps }, ..WindowOptions::default() };
    let set = training_set_from_db(&db, &pairs, &options)?;
    let config = TrainConfig {
        epochs: args.epochs,
        batch_size: args.batch,
        seed: args.seed,
        split: Split::Random { fraction: args.heldout },
        verbose: args.verbose,
        ..TrainConfig::default()
    };
    let (model, report) = train(&set, &config)?;
    model.save(&args.output)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report).map_err(CliError::json("the training report"))?);
    } else {
        print!("{report}");
        eprintln!("wrote {}", args.output.display());
    }
    Ok(())
}
