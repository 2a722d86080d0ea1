//! `ggflow features IN.wav --set egemaps|gemaps|mfcc|mel|f0 -o OUT.csv`: openSMILE-style LLD CSVs,
//! a thin command over the same graphs (`graphs/<set>.ron`) and nodes.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use ggflow_core::{resolve, ArgValues, GraphFile};
use ggflow_executors::inline::run_inline;

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FeatureSet {
    /// eGeMAPSv02 low-level descriptors (25 columns).
    Egemaps,
    /// GeMAPSv01b low-level descriptors (18 columns).
    Gemaps,
    /// 26 MFCCs.
    Mfcc,
    /// 27 log-mel bands.
    Mel,
    /// F0 in Hz by Praat's autocorrelation method (0 = unvoiced).
    F0,
}

impl FeatureSet {
    fn graph(self) -> (&'static str, &'static str) {
        match self {
            FeatureSet::Egemaps => ("graphs/features.ron", include_str!("../../../graphs/features.ron")),
            FeatureSet::Gemaps => ("graphs/gemaps.ron", include_str!("../../../graphs/gemaps.ron")),
            FeatureSet::Mfcc => ("graphs/mfcc.ron", include_str!("../../../graphs/mfcc.ron")),
            FeatureSet::Mel => ("graphs/mel.ron", include_str!("../../../graphs/mel.ron")),
            FeatureSet::F0 => ("graphs/f0.ron", include_str!("../../../graphs/f0.ron")),
        }
    }
}

#[derive(Args)]
pub struct FeaturesArgs {
    /// The WAV file.
    input: PathBuf,
    /// Which descriptors.
    #[arg(long, value_enum, default_value = "egemaps")]
    set: FeatureSet,
    /// The CSV to write (`frameTime` = frame start in seconds, then the columns).
    #[arg(short, long)]
    output: PathBuf,
    /// Rate in Hz of the voice analysis (F0, jitter, shimmer, HNR, harmonics, formants); the
    /// input is resampled to it. `0` analyses the voice at the file's own rate, as openSMILE
    /// does: its voice descriptors depend on the rate, while at 16 kHz every input rate gives
    /// the same features. The rate must be a multiple of 100 Hz (10 ms of whole samples):
    /// a 22,050 Hz file takes e.g. `--rate 44100`. The spectral descriptors are computed at
    /// 16 kHz either way. egemaps and gemaps only.
    #[arg(long, default_value_t = 16000)]
    rate: u32,
}

pub fn features(args: FeaturesArgs) -> ExitCode {
    if args.rate != 16000 && !matches!(args.set, FeatureSet::Egemaps | FeatureSet::Gemaps) {
        eprintln!("error: --rate applies to --set egemaps and gemaps only");
        return ExitCode::FAILURE;
    }
    let (name, text) = args.set.graph();
    let result = GraphFile::parse(name, text).and_then(|graph| {
        let mut given: BTreeMap<String, String> = [
            ("input".to_string(), args.input.display().to_string()),
            ("output".to_string(), args.output.display().to_string()),
        ]
        .into();
        if graph.args.iter().any(|a| a.name == "rate") {
            given.insert("rate".into(), args.rate.to_string());
        }
        resolve(&graph, &ggflow::registry(), &ArgValues { given, allow_missing: false })
    });
    let graph = match result {
        Ok(g) => g,
        Err(errors) => {
            for e in errors {
                eprintln!("error: {e}");
            }
            return ExitCode::FAILURE;
        }
    };
    // Ctrl-C abandons the file: an offline extraction cut short is no output (the CSV would
    // silently cover part of the audio), and its temporary file is removed.
    crate::run::install_abandon();
    crate::error::exit_code(run_inline(&graph, None).map(|_| ()))
}
