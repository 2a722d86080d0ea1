//! How far `praat_pitch`'s live track (bounded lookahead) agrees with its offline track
//! (Praat's global analysis), on every WAV of the shared data, at the lags the node offers.
//!
//! usage (repo root): cargo run --release -p ggflow-features --example pitch_lag
//! Data: `GGFLOW_DATA` (default `../shared/data` beside the repository), every `*.wav` below it.
//!
//! Both tracks come from the node itself, run by the engine's `NodeHost` on 10 ms blocks (the
//! host also checks that the live node keeps its latency). Per file and pooled over all rows:
//! - voicing agreement: % of rows both voiced or both unvoiced;
//! - GPE: % of the rows voiced in both where |f_live − f_offline| > 20 % of f_offline;
//! - MAE: mean |1200 · log2(f_live / f_offline)| cents over the rows voiced in both;
//! - peak F1: the F0 contour's maxima (prominence ≥ 12 Hz, unvoiced rows as 0, scipy
//!   `find_peaks` semantics: what `pitch_peaks` times gestures by), live against offline,
//!   matched one to one within ±20 ms.
//!
//! Two diagnostic rows separate the causes: `grid + global peak` (frames on the row grid,
//! Praat's whole-signal peak, the whole-path Viterbi) and `lag_frames 500` (the live node with
//! a 5 s Viterbi lag: grid + running peak, practically the whole path).

use std::path::Path;

use ggflow_core::{time::sample_time, AudioBlock, BuildContext, Item, Micros, NodeHost, Payload, Registry};
use ggflow_features::dsp::praat_pitch::{PathFinder, PitchFrame, PraatPitch, PraatPitchConfig};
use ggflow_features::nodes::praat_pitch::PraatPitchNode;

/// One way of running the node.
struct Setting {
    name: &'static str,
    latency: &'static str,
    params: Option<serde_json::Value>,
    per_file: bool,
}

fn settings() -> Vec<Setting> {
    use serde_json::json;
    let s = |name, latency, params, per_file| Setting { name, latency, params, per_file };
    vec![
        s("lookahead 250 ms", "40 ms (N = 2)", Some(json!({"lookahead_ms": 250})), true),
        s("lookahead 500 ms", "60 ms (N = 4)", Some(json!({"lookahead_ms": 500})), true),
        s("lookahead 1000 ms", "120 ms (N = 10)", Some(json!({"lookahead_ms": 1000})), true),
        s("lag_frames 0", "20 ms", Some(json!({"lookahead_ms": 500, "lag_frames": 0})), false),
        s("lag_frames 1", "30 ms", Some(json!({"lookahead_ms": 500, "lag_frames": 1})), false),
        s("lag_frames 20", "220 ms", Some(json!({"lookahead_ms": 500, "lag_frames": 20})), false),
        s("lag_frames 50", "520 ms", Some(json!({"lookahead_ms": 500, "lag_frames": 50})), false),
        s("lag_frames 500", "5.02 s", Some(json!({"lookahead_ms": 500, "lag_frames": 500})), false),
        s("grid + global peak", "end", None, false),
    ]
}

/// The node's rows (F0 per 10 ms) for `params`, fed in 10 ms blocks as a live source does.
fn run_node(params: &serde_json::Value, x: &[f32], rate: u32) -> Result<Vec<f32>, Box<dyn std::error::Error>> {
    let mut registry = Registry::new();
    registry.add::<PraatPitchNode>("features");
    let factory = registry.get("praat_pitch").ok_or("praat_pitch is not registered")?;
    let configured = factory.configure(params).map_err(|e| format!("{e:?}"))?;
    let mut host = NodeHost::new(configured.build(&BuildContext::default())?, &configured);
    let mut out = vec![Vec::new()];
    let block = (rate as usize / 100).max(1);
    for (k, chunk) in x.chunks(block).enumerate() {
        let first = (k * block) as u64;
        let item = Item::new(
            sample_time(first, f64::from(rate)),
            AudioBlock { sample_rate: rate, channels: 1, first_sample: first, samples: chunk.to_vec() },
        );
        host.push(0, [item], sample_time(first + chunk.len() as u64, f64::from(rate)))?;
        host.step(&mut out)?;
    }
    host.close(0);
    host.step_to_end(&mut out)?;
    let mut rows = Vec::with_capacity(out[0].len());
    for (k, item) in out[0].iter().enumerate() {
        let Payload::Features(f) = &item.payload else { return Err("not a feature row".into()) };
        if item.time != k as Micros * 10_000 {
            return Err(format!("row {k} at {} µs", item.time).into());
        }
        rows.push(f.values.first().copied().unwrap_or(0.0));
    }
    Ok(rows)
}

/// Diagnostic: frames centred on the rows (as live), Praat's whole-signal peak and the whole
/// path (as offline), rows before the first whole window and after the last unvoiced.
fn grid_global(x: &[f32], rate: u32, rows: usize) -> Result<Vec<f32>, Box<dyn std::error::Error>> {
    let mut pitch = PraatPitch::new(f64::from(rate), PraatPitchConfig::default())?;
    let ceiling = PraatPitchConfig::default().pitch_ceiling.min(0.5 * f64::from(rate));
    let gp = PraatPitch::global_peak(x);
    let mut paths = PathFinder::new(pitch.config(), ceiling, rows);
    let mut frame = PitchFrame::default();
    let mut first = None;
    for k in 0..rows {
        let t = k as f64 * 0.01;
        let (a, b) = pitch.frame_span(t);
        if a < 0 || b > x.len() as i64 {
            continue;
        }
        first.get_or_insert(k);
        pitch.analyze_frame(x, t, gp, &mut frame);
        paths.push(&frame);
    }
    let mut out = vec![0.0f32; rows];
    if let Some(first) = first {
        for (i, f) in paths.finish().into_iter().enumerate() {
            out[first + i] = f as f32;
        }
    }
    Ok(out)
}

/// Peaks of `f` (scipy `find_peaks`: local maxima, plateaus at their middle) with prominence
/// at least `min_prominence`.
fn peaks(f: &[f32], min_prominence: f32) -> Vec<usize> {
    let n = f.len();
    let mut out = Vec::new();
    let mut i = 1;
    while i + 1 < n {
        if f[i - 1] < f[i] {
            let mut ahead = i + 1;
            while ahead + 1 < n && f[ahead] == f[i] {
                ahead += 1;
            }
            if f[ahead] < f[i] {
                let peak = (i + ahead - 1) / 2;
                // Prominence: height over the higher of the two bases (lowest point between the
                // peak and the nearest higher sample on each side, or the end).
                let (mut left_min, mut j) = (f[peak], peak);
                while j > 0 && f[j - 1] <= f[peak] {
                    j -= 1;
                    left_min = left_min.min(f[j]);
                }
                let (mut right_min, mut j) = (f[peak], peak);
                while j + 1 < n && f[j + 1] <= f[peak] {
                    j += 1;
                    right_min = right_min.min(f[j]);
                }
                if f[peak] - left_min.max(right_min) >= min_prominence {
                    out.push(peak);
                }
                i = ahead;
            }
        }
        i += 1;
    }
    out
}

#[derive(Default, Clone, Copy)]
struct Counts {
    rows: usize,
    agree: usize,
    both: usize,
    gross: usize,
    cents: f64,
    peaks_ref: usize,
    peaks_live: usize,
    peaks_matched: usize,
}

impl Counts {
    fn of(live: &[f32], offline: &[f32]) -> Counts {
        let mut c = Counts { rows: offline.len(), ..Default::default() };
        for (&a, &b) in live.iter().zip(offline) {
            c.agree += usize::from((a > 0.0) == (b > 0.0));
            if a > 0.0 && b > 0.0 {
                c.both += 1;
                c.gross += usize::from((a - b).abs() > 0.2 * b);
                c.cents += (1200.0 * (f64::from(a) / f64::from(b)).log2()).abs();
            }
        }
        const PROMINENCE_HZ: f32 = 12.0;
        const TOLERANCE_ROWS: usize = 2;
        let (p_ref, p_live) = (peaks(offline, PROMINENCE_HZ), peaks(live, PROMINENCE_HZ));
        let mut used = vec![false; p_live.len()];
        for &r in &p_ref {
            // The nearest unused live peak within the tolerance.
            let best = p_live
                .iter()
                .enumerate()
                .filter(|&(k, &l)| !used[k] && l.abs_diff(r) <= TOLERANCE_ROWS)
                .min_by_key(|&(_, &l)| l.abs_diff(r))
                .map(|(k, _)| k);
            if let Some(k) = best {
                used[k] = true;
                c.peaks_matched += 1;
            }
        }
        c.peaks_ref = p_ref.len();
        c.peaks_live = p_live.len();
        c
    }

    fn add(&mut self, o: &Counts) {
        self.rows += o.rows;
        self.agree += o.agree;
        self.both += o.both;
        self.gross += o.gross;
        self.cents += o.cents;
        self.peaks_ref += o.peaks_ref;
        self.peaks_live += o.peaks_live;
        self.peaks_matched += o.peaks_matched;
    }

    fn cells(&self) -> String {
        let pct = |a: usize, b: usize| if b == 0 { f64::NAN } else { 100.0 * a as f64 / b as f64 };
        let f1 = if self.peaks_ref + self.peaks_live == 0 {
            f64::NAN
        } else {
            2.0 * self.peaks_matched as f64 / (self.peaks_ref + self.peaks_live) as f64
        };
        format!(
            "{} | {:.2} | {:.2} | {:.1} | {:.3} ({}/{})",
            self.rows,
            pct(self.agree, self.rows),
            pct(self.gross, self.both),
            if self.both == 0 { f64::NAN } else { self.cents / self.both as f64 },
            f1,
            self.peaks_matched,
            self.peaks_ref
        )
    }
}

/// The WAV as mono f32 at its own rate (ggflow-audio's reader).
fn read_mono(path: &Path) -> Result<(Vec<f32>, u32), ggflow_audio::AudioError> {
    let rate = ggflow_audio::WavReader::open(path)?.info().sample_rate;
    let (x, _, _) = ggflow_audio::decode_file_mono(path, rate)?;
    Ok((x, rate))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = ggflow_test_support::data_dir();
    let files = ggflow_test_support::wav_files(&dir);
    if files.is_empty() {
        eprintln!("no WAV under {} (set GGFLOW_DATA)", dir.display());
        std::process::exit(2);
    }
    let settings = settings();
    let mut pooled = vec![Counts::default(); settings.len()];
    let mut per_file = Vec::new();
    let mut skipped = Vec::new();
    for path in &files {
        let name = path.strip_prefix(&dir).unwrap_or(path).display().to_string();
        let (x, rate) = match read_mono(path) {
            Ok(v) => v,
            Err(e) => {
                skipped.push(format!("{name} (unreadable: {e})"));
                continue;
            }
        };
        let offline = run_node(&serde_json::json!({}), &x, rate)?;
        eprintln!("{name}: {:.1} s at {rate} Hz, {} rows", x.len() as f64 / f64::from(rate), offline.len());
        for (s, total) in settings.iter().zip(pooled.iter_mut()) {
            let live = match &s.params {
                Some(p) => run_node(p, &x, rate)?,
                None => grid_global(&x, rate, offline.len())?,
            };
            if live.len() != offline.len() {
                return Err(format!("{name}, {}: {} rows, offline {}", s.name, live.len(), offline.len()).into());
            }
            let c = Counts::of(&live, &offline);
            total.add(&c);
            if s.per_file {
                per_file.push(format!("| {name} | {} | {} |", s.name, c.cells()));
            }
        }
    }
    println!("Pooled over {} files ({} rows of 10 ms):\n", files.len() - skipped.len(), pooled[0].rows);
    println!("| setting | latency | rows | voicing agreement % | GPE % | MAE cents | peak F1 (matched/offline) |");
    println!("|---|---|---|---|---|---|---|");
    for (s, c) in settings.iter().zip(&pooled) {
        println!("| {} | {} | {} |", s.name, s.latency, c.cells());
    }
    println!("\nPer file:\n");
    println!("| file | setting | rows | voicing agreement % | GPE % | MAE cents | peak F1 (matched/offline) |");
    println!("|---|---|---|---|---|---|---|");
    for line in &per_file {
        println!("{line}");
    }
    for s in &skipped {
        println!("\nskipped {s}");
    }
    Ok(())
}
