//! Reproduces the real-take figures of the crate docs: a database from the ZeroEGGS take
//! `paired/zeggs-067`, GeMAPS from its WAV, training, and the held-out report.
//!
//! ```text
//! cargo run --release -p ggflow-param-model --example real_take -- \
//!     [--data DIR] [--epochs 70] [--pool 5] [--batch 8] [--heldout 0.2] \
//!     [--seed 1] [--egemaps] [--out model.safetensors] [--json report.json]
//! ```
//!
//! `--data` defaults to the shared data folder (`$GGFLOW_DATA`, else `../shared/data` beside
//! the workspace).
use ggflow_motion::db::{build_take_file, BuildConfig, Database, TakeInfo};
use ggflow_motion::skeleton::SkeletonMap;
use ggflow_param_model::{train, training_set_from_db, LldSet, Split, TrainConfig, WindowOptions};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut data = ggflow_test_support::data_dir();
    let mut cfg =
        TrainConfig { batch_size: 8, split: Split::Random { fraction: 0.2 }, verbose: true, ..TrainConfig::default() };
    let mut opts = WindowOptions::default();
    let (mut out, mut json) = (None, None);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--data" => data = PathBuf::from(val()?),
            "--epochs" => cfg.epochs = val()?.parse()?,
            "--pool" => cfg.frame_pool = val()?.parse()?,
            "--batch" => cfg.batch_size = val()?.parse()?,
            "--heldout" => cfg.split = Split::Random { fraction: val()?.parse()? },
            "--seed" => cfg.seed = val()?.parse()?,
            "--egemaps" => opts.set = LldSet::Egemaps,
            "--out" => out = Some(PathBuf::from(val()?)),
            "--json" => json = Some(PathBuf::from(val()?)),
            _ => return Err(format!("unknown argument {a}").into()),
        }
    }
    let dir = data.join("paired/zeggs-067");
    let info = TakeInfo { name: "067_Speech_2_x_1_0".into(), speaker: "zeggs".into() };
    let take =
        build_take_file(dir.join("067_Speech_2_x_1_0.bvh"), &info, &SkeletonMap::builtin(), &BuildConfig::default())?;
    let db = Database::from_takes([take]);
    let t0 = std::time::Instant::now();
    let set = training_set_from_db(&db, &[(0, dir.join("067_Speech_2_x_1_0.wav"))], &opts)?;
    eprintln!("{} strokes; LLDs and windows in {:.2} s", set.len(), t0.elapsed().as_secs_f64());
    let (model, rep) = train(&set, &cfg)?;
    print!("{rep}");
    if let Some(o) = out {
        model.save(&o)?;
        eprintln!("wrote {}", o.display());
    }
    if let Some(j) = json {
        std::fs::write(&j, serde_json::to_string_pretty(&rep)?)?;
    }
    Ok(())
}
