//! Compares `find_peaks` with `scipy.signal.find_peaks` on the real Praat F0 tracks of the shared
//! reference set. Expectations are computed at test time with scipy (nothing is stored in the
//! repository); the test is skipped, with a printed reason, when the tracks or the Python
//! environment are missing.
//!
//! Environment: `GGFLOW_REFERENCE` (default `../shared/reference` beside the workspace; the tracks are
//! `expected/*.praat_f0.csv`, column `f0_hz`) and `GGFLOW_REFENV_PYTHON` (default
//! `/tmp/ggflow-refenv/bin/python`, a Python with scipy).

use ggflow_test_support::Lcg;
use ggflow_timing::{find_peaks, PeakOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

const OPTION_SETS: &[PeakOptions] = &[
    PeakOptions { height: None, prominence: None, distance: None, wlen: None },
    PeakOptions { height: None, prominence: Some(10.0), distance: None, wlen: None },
    PeakOptions { height: None, prominence: Some(30.0), distance: None, wlen: None },
    PeakOptions { height: None, prominence: None, distance: Some(15.0), wlen: None },
    PeakOptions { height: None, prominence: None, distance: Some(2.5), wlen: None },
    PeakOptions { height: None, prominence: Some(20.0), distance: Some(30.0), wlen: None },
    PeakOptions { height: Some(150.0), prominence: Some(5.0), distance: Some(10.0), wlen: None },
    PeakOptions { height: None, prominence: Some(10.0), distance: None, wlen: Some(51.0) },
    PeakOptions { height: None, prominence: Some(0.0), distance: Some(50.0), wlen: Some(20.0) },
];

fn py_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "None".to_string(), |v| format!("{v:?}"))
}

/// One Python run per track: for each option set, a line of indices, prominences, left bases,
/// right bases (`;`-separated, each a space-separated list).
const SCRIPT: &str = r#"
import sys, csv, json
from scipy.signal import find_peaks, peak_prominences
path, col, sets = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
with open(path) as f:
    xs = [float(r[col]) for r in csv.DictReader(f)]
for s in sets:
    p, _ = find_peaks(xs, height=s[0], prominence=s[1], distance=s[2], wlen=s[3])
    pr, lb, rb = peak_prominences(xs, p, wlen=s[3]) if len(p) else ([], [], [])
    print(";".join(" ".join(repr(float(v)) if isinstance(v, float) or hasattr(v, "dtype") and v.dtype.kind == "f" else str(int(v)) for v in a) for a in (p, pr, lb, rb)))
"#;

fn read_column(path: &Path, column: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(path).expect("read track");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let c = header.iter().position(|h| h.trim() == column).expect("column");
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').nth(c).expect("field").trim().parse::<f64>().expect("number"))
        .collect()
}

fn parse_list<T: std::str::FromStr>(s: &str) -> Vec<T>
where
    T::Err: std::fmt::Debug,
{
    s.split_whitespace().map(|v| v.parse::<T>().expect("python output")).collect()
}

fn python() -> Option<PathBuf> {
    let python =
        PathBuf::from(std::env::var("GGFLOW_REFENV_PYTHON").unwrap_or_else(|_| "/tmp/ggflow-refenv/bin/python".into()));
    python.exists().then_some(python)
}

fn compare_synthetic(name: &str, signals: &[Vec<f64>], sets: &[PeakOptions]) {
    let Some(python) = python() else {
        println!("SKIP: no Python with scipy (set GGFLOW_REFENV_PYTHON)");
        return;
    };
    let sets_json = sets_json(sets);
    let dir = std::env::temp_dir().join(format!("ggflow-timing-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut total = 0;
    for (trial, x) in signals.iter().enumerate() {
        let path = dir.join(format!("t{trial}.csv"));
        let text: Vec<String> =
            std::iter::once("f0_hz".to_string()).chain(x.iter().map(|v| format!("{v:?}"))).collect();
        std::fs::write(&path, text.join("\n")).expect("write temp csv");
        total += compare_file(&python, &path, x, sets, &sets_json);
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!("{name}: {} signals x {} option sets, {total} peaks: all equal", signals.len(), sets.len());
}

/// Quantised signals: many equal values (plateaus, equal heights, equal bases) for the local
/// maxima, height, prominence and wlen (no `distance`: see [`distance_on_plateau_signals`]).
#[test]
fn matches_scipy_on_quantised_signals() {
    let mut rng = Lcg::new(0x9E37_79B9_7F4A_7C15);
    let signals: Vec<Vec<f64>> = [2.0, 3.0, 4.0, 6.0, 10.0]
        .iter()
        .map(|&levels| (0..3000).map(|_| (rng.unit() * levels).floor()).collect())
        .collect();
    let sets = [
        PeakOptions::default(),
        PeakOptions { prominence: Some(1.0), ..Default::default() },
        PeakOptions { prominence: Some(2.0), height: Some(1.0), ..Default::default() },
        PeakOptions { prominence: Some(0.0), wlen: Some(9.0), ..Default::default() },
        PeakOptions { prominence: Some(1.0), wlen: Some(4.0), height: Some(2.0), ..Default::default() },
    ];
    compare_synthetic("quantised", &signals, &sets);
}

/// Plateaus of random length with distinct heights, for `distance`. (With exactly equal peak
/// heights inside `distance`, scipy's winner depends on numpy's unstable, CPU-dispatched
/// `argsort`; we use a stable order, see `find_peaks::select_by_distance`.)
#[test]
fn distance_on_plateau_signals() {
    let mut rng = Lcg::new(0x2545_F491_4F6C_DD1D);
    let signals: Vec<Vec<f64>> = (0..5)
        .map(|_| {
            let mut x = Vec::new();
            while x.len() < 3000 {
                let v = (rng.unit() * 1000.0).round() / 4.0 + rng.unit() * 1e-6;
                let run = 1 + (rng.unit() * 3.0) as usize;
                x.resize(x.len() + run, v);
            }
            x
        })
        .collect();
    let sets: Vec<PeakOptions> = [1.0, 2.0, 3.0, 7.5, 20.0, 100.0]
        .iter()
        .map(|&d| PeakOptions { distance: Some(d), ..Default::default() })
        .chain([PeakOptions { distance: Some(5.0), prominence: Some(50.0), wlen: Some(31.0), height: Some(40.0) }])
        .collect();
    compare_synthetic("plateaus+distance", &signals, &sets);
}

fn sets_json(sets: &[PeakOptions]) -> String {
    format!(
        "[{}]",
        sets.iter()
            .map(|o| format!(
                "[{},{},{},{}]",
                py_opt(o.height),
                py_opt(o.prominence),
                py_opt(o.distance),
                py_opt(o.wlen)
            ))
            .collect::<Vec<_>>()
            .join(",")
    )
    .replace("None", "null")
}

/// Runs [`SCRIPT`] on `path` and compares every option set; returns the number of scipy peaks.
fn compare_file(python: &Path, path: &Path, x: &[f64], sets: &[PeakOptions], sets_json: &str) -> usize {
    let out =
        Command::new(python).arg("-c").arg(SCRIPT).arg(path).arg("f0_hz").arg(sets_json).output().expect("run python");
    assert!(out.status.success(), "python failed: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).expect("utf8");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), sets.len());
    let mut total = 0;
    for (opts, line) in sets.iter().zip(lines) {
        let parts: Vec<&str> = line.split(';').collect();
        let idx: Vec<usize> = parse_list(parts[0]);
        let prom: Vec<f64> = parse_list(parts[1]);
        let lb: Vec<usize> = parse_list(parts[2]);
        let rb: Vec<usize> = parse_list(parts[3]);
        let ours = find_peaks(x, opts);
        let ours_idx: Vec<usize> = ours.iter().map(|p| p.index).collect();
        assert_eq!(ours_idx, idx, "indices differ: {} {:?}", path.display(), opts);
        for (k, p) in ours.iter().enumerate() {
            assert_eq!(p.prominence, prom[k], "prominence: {} {:?}", path.display(), opts);
            assert_eq!((p.left_base, p.right_base), (lb[k], rb[k]), "bases: {} {:?}", path.display(), opts);
        }
        total += idx.len();
    }
    total
}

#[test]
fn matches_scipy_on_praat_f0_tracks() {
    let reference = PathBuf::from(
        std::env::var("GGFLOW_REFERENCE")
            .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/reference").into()),
    );
    let dir = reference.join("expected");
    if !dir.is_dir() {
        println!("SKIP: no reference tracks at {}", dir.display());
        return;
    }
    let Some(python) = python() else {
        println!("SKIP: no Python with scipy (set GGFLOW_REFENV_PYTHON)");
        return;
    };
    let mut tracks: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("list tracks")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".praat_f0.csv"))
        .collect();
    tracks.sort();
    if tracks.is_empty() {
        println!("SKIP: no *.praat_f0.csv in {}", dir.display());
        return;
    }
    let sets_json = sets_json(OPTION_SETS);
    let mut compared = 0usize;
    let mut total_peaks = 0usize;
    for track in &tracks {
        let x = read_column(track, "f0_hz");
        total_peaks += compare_file(&python, track, &x, OPTION_SETS, &sets_json);
        compared += OPTION_SETS.len();
        // And the project's reference script itself, for one setting.
        let script = reference.join("find_peaks.py");
        if script.exists() {
            let out = Command::new(&python)
                .arg(&script)
                .arg(track)
                .arg("f0_hz")
                .args(["--prominence", "20", "--distance", "30"])
                .output()
                .expect("run reference script");
            assert!(out.status.success());
            let idx: Vec<usize> = parse_list(&String::from_utf8_lossy(&out.stdout));
            let opts = PeakOptions { prominence: Some(20.0), distance: Some(30.0), ..Default::default() };
            let ours: Vec<usize> = find_peaks(&x, &opts).iter().map(|p| p.index).collect();
            assert_eq!(ours, idx, "reference script differs on {}", track.display());
            compared += 1;
        }
    }
    println!("compared {compared} (track, options) runs over {} tracks, {total_peaks} peaks: all equal", tracks.len());
}
