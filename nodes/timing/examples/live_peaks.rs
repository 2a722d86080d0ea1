//! Live (bounded-lookahead) pitch peaks against the offline ones, on every WAV of the shared
//! data (`GGFLOW_DATA`, default `../shared/data` beside the repository):
//!
//! ```sh
//! cargo run --release -p ggflow-timing --example live_peaks [-- LOOKAHEAD_MS]   # default 500
//! ```
//!
//! Per file: the offline Praat F0 (10 ms rows, as the `praat_pitch` node), the thesis peaks
//! (`pitch_peaks` offline: prominence over the whole track, calibrated on the whole file), the
//! same calibration with the live window (`wlen`), and the live node's peaks (driven through
//! `NodeHost`). Prints a Markdown table (docs/live.md).

use std::error::Error;
use std::path::Path;

use ggflow_audio::ANALYSIS_RATE;
use ggflow_core::{
    BuildContext, FeatureFrame, GestureBudget, Item, Lookahead, Micros, NodeHost, Payload, Registry, END,
};
use ggflow_features::dsp::praat_pitch::{PraatPitch, PraatPitchConfig};
use ggflow_timing::nodes::pitch_peaks::{live_detector, live_detector_with, live_prominence, PitchPeaksParams};
use ggflow_timing::slots::DEFAULT_GESTURE_RATE_PER_S;
use ggflow_timing::streaming_peaks::{Prominence, UnboundedOptions};
use ggflow_timing::{calibrate_prominence_with, find_peaks, slots_from_peaks, PeakOptions, SlotOptions};

const STEP_US: Micros = 10_000;
const CHECKPOINTS_S: [f64; 6] = [2.0, 5.0, 10.0, 20.0, 40.0, 60.0];

/// 16 kHz mono, as `wav_source` with `sample_rate: 16000`.
fn read_16k(path: &Path) -> Result<Vec<f32>, Box<dyn Error>> {
    Ok(ggflow_audio::decode_file_mono(path, ANALYSIS_RATE)?.0)
}

/// Praat F0 in 10 ms rows, as the offline `praat_pitch` node.
fn f0_rows(samples: &[f32]) -> Result<Vec<f64>, Box<dyn Error>> {
    let mut pitch = PraatPitch::new(f64::from(ANALYSIS_RATE), PraatPitchConfig::default())?;
    let track = pitch.compute(samples);
    let rows = (samples.len() as f64 / f64::from(ANALYSIS_RATE) / 0.01).floor() as usize;
    Ok(track.on_10ms_grid(rows).into_iter().map(f64::from).collect())
}

/// The live node's peaks (times), all frames in one batch.
fn live_node_peaks(f0: &[f64], params: &PitchPeaksParams) -> Result<Vec<Micros>, Box<dyn Error>> {
    let mut registry = Registry::new();
    ggflow_timing::nodes::register(&mut registry);
    let factory = registry.get("pitch_peaks").ok_or("no pitch_peaks")?;
    let configured = factory.configure(&serde_json::to_value(params)?).map_err(|e| format!("{e:?}"))?;
    let mut host = NodeHost::new(configured.build(&BuildContext::default())?, &configured);
    let columns: std::sync::Arc<[String]> = std::sync::Arc::from(vec!["F0_Hz".to_string()]);
    let items = f0.iter().enumerate().map(|(k, &v)| {
        Item::new(k as Micros * STEP_US, FeatureFrame { columns: columns.clone(), values: vec![v as f32] })
    });
    host.push(0, items, END)?;
    host.close(0);
    let mut out = vec![Vec::new()];
    host.step_to_end(&mut out)?;
    Ok(out[0].iter().filter(|i| matches!(i.payload, Payload::PitchPeak(_))).map(|i| i.time).collect())
}

/// Share of `reference` times with one of `got` within `tol`.
fn recall(reference: &[Micros], got: &[Micros], tol: Micros) -> f64 {
    if reference.is_empty() {
        return f64::NAN;
    }
    let hit = reference.iter().filter(|&&r| got.iter().any(|&g| g.abs_diff(r) <= tol)).count();
    hit as f64 / reference.len() as f64
}

struct Row {
    dur: f64,
    thr_off: f64,
    thr_win: f64,
    thr_end: f64,
    t10: Option<f64>,
    t10_past: Option<f64>,
    t10_rate: Option<f64>,
    checkpoints: Vec<(f64, f64, f64)>,
    early_rate: f64,
    rate_off: f64,
    rate_win: f64,
    rate_live: f64,
    recall_off: f64,
    win_recall_off: f64,
    precision_off: f64,
    slots_exact: [(usize, usize); 2],
    /// Per decision rule ([`variants`]): peaks/s, offline peaks found, live peaks near an
    /// offline one, share of candidates exact at their horizon.
    variants: Vec<[f64; 4]>,
}

/// The decision rules compared (name, prominence, threshold: running or the oracle).
fn variants(step: Micros) -> Vec<(String, Prominence, Oracle)> {
    let mut v = vec![
        ("windowed (wlen 2h+1), running".to_string(), Prominence::Windowed, Oracle::No),
        ("windowed, whole-file wlen thr".to_string(), Prominence::Windowed, Oracle::Window),
    ];
    let memory_frames = (30_000_000 / step) as usize;
    for guess in [0.0, 0.5, 1.0] {
        for (name, on_final, oracle) in [
            ("running on decided", false, Oracle::No),
            ("running on decided, rate feedback", false, Oracle::Feedback),
            ("running on final", true, Oracle::No),
            ("running on final, rate feedback", true, Oracle::Feedback),
            ("oracle: offline whole-file thr", false, Oracle::Offline),
        ] {
            v.push((
                format!("unbounded, guess {guess}, {name}"),
                Prominence::Unbounded(UnboundedOptions { memory_frames, guess, calibrate_on_final: on_final }),
                oracle,
            ));
        }
    }
    v
}

#[derive(Clone, Copy, PartialEq)]
enum Oracle {
    No,
    /// Running, with `rate_feedback`.
    Feedback,
    /// The whole-file threshold with the window.
    Window,
    /// The offline whole-file threshold.
    Offline,
}

fn measure(path: &Path, lookahead_ms: f64) -> Result<Option<Row>, Box<dyn Error>> {
    let samples = read_16k(path)?;
    let f0 = f0_rows(&samples)?;
    if f0.iter().filter(|&&v| v > 0.0).count() < 50 {
        return Ok(None);
    }
    let dur = f0.len() as f64 * 0.01;
    let budget = GestureBudget::split((lookahead_ms * 1000.0).round() as Micros);
    let half = (budget.peaks / STEP_US) as usize;
    let rate = DEFAULT_GESTURE_RATE_PER_S;
    let to_times = |idx: Vec<usize>| idx.into_iter().map(|i| i as Micros * STEP_US).collect::<Vec<_>>();

    // Offline, the thesis: prominence over the whole track, calibrated on the whole file (the
    // node's fps is (n − 1) / span, exactly 100 here).
    let fps = 100.0;
    let thr_off = calibrate_prominence_with(&f0, fps, rate, &PeakOptions::default())?;
    let off = to_times(
        find_peaks(&f0, &PeakOptions { prominence: Some(thr_off), ..Default::default() })
            .iter()
            .map(|p| p.index)
            .collect(),
    );
    // The live window, calibrated on the whole file: what the running threshold estimates.
    let wlen = PeakOptions { wlen: Some((2 * half + 1) as f64), ..Default::default() };
    let thr_win = calibrate_prominence_with(&f0, fps, rate, &wlen)?;
    let win =
        to_times(find_peaks(&f0, &PeakOptions { prominence: Some(thr_win), ..wlen }).iter().map(|p| p.index).collect());

    // Live: the node's own detector, for the thresholds over time.
    let params = PitchPeaksParams { lookahead_ms: Lookahead::from_ms(lookahead_ms), ..Default::default() };
    let mut det = live_detector(&params, budget.peaks, STEP_US)?;
    let mut decisions = Vec::new();
    for (k, &v) in f0.iter().enumerate() {
        det.push(k as Micros * STEP_US, v, &mut |d| decisions.push(d))?;
    }
    det.finish(&mut |d| decisions.push(d));
    let live: Vec<Micros> = decisions.iter().filter(|d| d.kept).map(|d| d.time).collect();
    let node = live_node_peaks(&f0, &params)?;
    if node != live {
        return Err(format!("the node's peaks differ from its detector's ({} vs {})", node.len(), live.len()).into());
    }
    // The live node's prominence (no `wlen`): offline's, so its calibration estimates the
    // offline whole-file threshold.
    let live_def = PeakOptions::default();
    let within = |t: f64| (t - thr_off).abs() <= 0.1 * thr_off;
    // The first time from which every later threshold is within 10 % of the whole-file one.
    let t10 = match decisions.iter().rposition(|d| !within(d.threshold)) {
        None => Some(0.0),
        Some(i) if i + 1 < decisions.len() => Some(decisions[i + 1].time as f64 / 1e6),
        Some(_) => None,
    };
    // The same, against what the past alone gives: the whole-file calibration run on the
    // frames before each candidate (the running threshold's own estimation error).
    let within_past = |d: &ggflow_timing::streaming_peaks::Decision| {
        let upto = (d.time / STEP_US) as usize;
        match calibrate_prominence_with(&f0[..upto.max(3)], fps, rate, &live_def) {
            Ok(p) if p > 0.0 => (d.threshold - p).abs() <= 0.1 * p,
            _ => false,
        }
    };
    let past_ok: Vec<bool> = decisions.iter().map(within_past).collect();
    // Checkpoints: the live threshold and the past-only one at the first candidate after t.
    let checkpoints: Vec<(f64, f64, f64)> = CHECKPOINTS_S
        .iter()
        .filter_map(|&c| {
            let d = decisions.iter().find(|d| d.time as f64 / 1e6 >= c)?;
            let upto = (d.time / STEP_US) as usize;
            let past = calibrate_prominence_with(&f0[..upto.max(3)], fps, rate, &live_def).ok()?;
            Some((c, d.threshold, past))
        })
        .collect();
    let t10_past = match past_ok.iter().rposition(|ok| !ok) {
        None => Some(0.0),
        Some(i) if i + 1 < decisions.len() => Some(decisions[i + 1].time as f64 / 1e6),
        Some(_) => None,
    };
    // In rate terms: the rate the live threshold would give over the whole file, against the
    // rate of the whole-file threshold (well conditioned where few candidates lie near the
    // threshold and its value jumps).
    let mut pool: Vec<f64> = find_peaks(&f0, &live_def).iter().map(|p| p.prominence).collect();
    pool.sort_by(f64::total_cmp);
    let above = |thr: f64| (pool.len() - pool.partition_point(|&p| p < thr)) as f64;
    let reference = above(thr_off);
    let rate_ok =
        |d: &ggflow_timing::streaming_peaks::Decision| (above(d.threshold) - reference).abs() <= 0.1 * reference;
    let t10_rate = match decisions.iter().rposition(|d| !rate_ok(d)) {
        None => Some(0.0),
        Some(i) if i + 1 < decisions.len() => Some(decisions[i + 1].time as f64 / 1e6),
        Some(_) => None,
    };
    let thr_end = decisions.last().map_or(f64::NAN, |d| d.threshold);

    // Slots on the live peaks: live rule against offline on the same peaks.
    let mut slots_exact = [(0, 0); 2];
    for (n, max_slot_s) in [1.5, 3.0].into_iter().enumerate() {
        let times: Vec<f64> = live.iter().map(|&t| t as f64 / 1e6).collect();
        let offline = slots_from_peaks(&times, &SlotOptions::default())?;
        let live_slots = live_slots(&live, budget.slots, max_slot_s)?;
        let same =
            offline.iter().zip(&live_slots).filter(|(o, l)| to_us(o.start_s) == l.0 && to_us(o.end_s) == l.1).count();
        slots_exact[n] = (same, offline.len());
    }

    // The decision rules side by side, the peaks share possibly overridden (PEAKS_MS).
    let peaks_share = std::env::var("PEAKS_MS")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .map_or(budget.peaks, |ms| (ms * 1000.0).round() as Micros);
    let mut rows = Vec::new();
    for (_, prominence, oracle) in variants(STEP_US) {
        let mut p = params.clone();
        p.prominence = match oracle {
            Oracle::No | Oracle::Feedback => None,
            Oracle::Window => Some(thr_win),
            Oracle::Offline => Some(thr_off),
        };
        p.rate_feedback = oracle == Oracle::Feedback;
        if let Ok(prior) = std::env::var("PRIOR") {
            p.prior_prominence = prior.parse()?;
        }
        let mut det = live_detector_with(&p, peaks_share, STEP_US, prominence)?;
        let mut ds = Vec::new();
        for (k, &v) in f0.iter().enumerate() {
            det.push(k as Micros * STEP_US, v, &mut |d| ds.push(d))?;
        }
        det.finish(&mut |d| ds.push(d));
        let got: Vec<Micros> = ds.iter().filter(|d| d.kept).map(|d| d.time).collect();
        let exact = ds.iter().filter(|d| d.exact).count() as f64 / ds.len().max(1) as f64;
        let prec = recall(&got, &off, 100_000);
        rows.push([got.len() as f64 / dur, recall(&off, &got, 100_000), if prec.is_nan() { 0.0 } else { prec }, exact]);
    }
    debug_assert!(matches!(live_prominence(&params, STEP_US), Prominence::Unbounded(_)));

    Ok(Some(Row {
        variants: rows,
        dur,
        thr_off,
        thr_win,
        thr_end,
        t10,
        t10_past,
        t10_rate,
        checkpoints,
        early_rate: live.iter().filter(|&&t| t < 10_000_000).count() as f64 / dur.min(10.0),
        rate_off: off.len() as f64 / dur,
        rate_win: win.len() as f64 / dur,
        rate_live: live.len() as f64 / dur,
        recall_off: recall(&off, &live, 100_000),
        win_recall_off: recall(&off, &win, 100_000),
        precision_off: recall(&live, &off, 100_000),
        slots_exact,
    }))
}

fn to_us(s: f64) -> Micros {
    (s * 1e6).round().max(0.0) as Micros
}

/// The live gesture_slots node on these peak times: (start, end) per slot.
fn live_slots(peaks: &[Micros], wait: Micros, max_slot_s: f64) -> Result<Vec<(Micros, Micros)>, Box<dyn Error>> {
    let mut slots = ggflow_timing::nodes::gesture_slots::LiveSlots::new(SlotOptions::default(), wait, max_slot_s)?;
    let mut out = Vec::new();
    for &t in peaks {
        slots.peak(t, &mut |_, s| out.push((s.start, s.end)));
    }
    slots.finish(&mut |_, s| out.push((s.start, s.end)));
    Ok(out)
}

fn main() -> Result<(), Box<dyn Error>> {
    let lookahead_ms: f64 = std::env::args().nth(1).map(|a| a.parse()).transpose()?.unwrap_or(500.0);
    let dir = ggflow_test_support::data_dir();
    let files = ggflow_test_support::wav_files(&dir);
    if files.is_empty() {
        println!("SKIP: no WAV under {} (set GGFLOW_DATA)", dir.display());
        return Ok(());
    }
    let b = GestureBudget::split((lookahead_ms * 1000.0).round() as Micros);
    println!(
        "lookahead {lookahead_ms} ms: peaks share {} ms (wlen {}), slots share {} ms; target {:.3} peaks/s\n",
        b.peaks / 1000,
        2 * b.peaks / STEP_US + 1,
        b.slots / 1000,
        DEFAULT_GESTURE_RATE_PER_S
    );
    let mut all = Vec::new();
    let mut skipped = Vec::new();
    for f in &files {
        let name = f.strip_prefix(&dir).unwrap_or(f).display().to_string();
        match measure(f, lookahead_ms) {
            Ok(Some(r)) => all.push((name, r)),
            Ok(None) => skipped.push(format!("{name}: fewer than 50 voiced frames")),
            Err(e) => skipped.push(format!("{name}: {}", e.to_string().lines().next().unwrap_or(""))),
        }
    }
    let secs = |t: Option<f64>| t.map_or("never".to_string(), |t| format!("{t:.1} s"));
    let pct = |x: f64| {
        if x.is_nan() {
            "–".to_string()
        } else {
            format!("{:.0} %", 100.0 * x)
        }
    };
    println!("Calibration (thresholds in Hz of F0; \"within 10 % from\": the time from which every later live threshold is within 10 %):\n");
    println!("| file | s | offline thr | wlen thr, whole file | live thr at end | live within 10 % of the whole-file thr | of the past-only thr | in whole-file rate terms |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, r) in &all {
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} | {} | {} | {} |",
            r.dur,
            r.thr_off,
            r.thr_win,
            r.thr_end,
            secs(r.t10),
            secs(r.t10_past),
            secs(r.t10_rate)
        );
    }
    println!("\nThe live threshold over time, against the calibration on the frames before it (\"past only\") and on the whole file (live / past only / whole file, Hz):\n");
    println!("| file | 2 s | 5 s | 10 s | 20 s | 40 s | 60 s |");
    println!("|---|---|---|---|---|---|---|");
    for (name, r) in &all {
        let cells: Vec<String> = CHECKPOINTS_S
            .iter()
            .map(|&c| match r.checkpoints.iter().find(|x| x.0 == c) {
                Some(&(_, live, past)) => format!("{live:.0} / {past:.0} / {:.0}", r.thr_off),
                None => String::new(),
            })
            .collect();
        println!("| {name} | {} |", cells.join(" | "));
    }
    println!("\nPeaks and slots (\"found\": within ±100 ms):\n");
    println!("| file | peaks/s offline | wlen, whole file | live | live, first 10 s | offline peaks found by wlen | offline peaks found live | live peaks near an offline one | live slots = offline slots on the same peaks, max_slot_s 1.5 / 3 |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, r) in &all {
        println!(
            "| {name} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {}/{} / {}/{} |",
            r.rate_off,
            r.rate_win,
            r.rate_live,
            r.early_rate,
            pct(r.win_recall_off),
            pct(r.recall_off),
            pct(r.precision_off),
            r.slots_exact[0].0,
            r.slots_exact[0].1,
            r.slots_exact[1].0,
            r.slots_exact[1].1,
        );
    }
    for s in &skipped {
        println!("\nskipped: {s}");
    }
    let all: Vec<Row> = all.into_iter().map(|(_, r)| r).collect();
    let total: f64 = all.iter().map(|r| r.dur).sum();
    let w = |f: &dyn Fn(&Row) -> f64| all.iter().map(|r| f(r) * r.dur).sum::<f64>() / total;
    let (same, n) = all.iter().fold((0, 0), |(a, b), r| (a + r.slots_exact[1].0, b + r.slots_exact[1].1));
    let (same15, _) = all.iter().fold((0, 0), |(a, b), r| (a + r.slots_exact[0].0, b + r.slots_exact[0].1));
    println!(
        "\nall {} files ({:.1} s), duration-weighted: peaks/s offline {:.3}, wlen {:.3}, live {:.3}; offline peaks found by wlen {:.0} %, live {:.0} %; live peaks near an offline one {:.0} %; live slots = offline on the same peaks {same15}/{n} (max_slot_s 1.5), {same}/{n} (3)",
        all.len(),
        total,
        w(&|r| r.rate_off),
        w(&|r| r.rate_win),
        w(&|r| r.rate_live),
        100.0 * w(&|r| r.win_recall_off),
        100.0 * w(&|r| r.recall_off),
        100.0 * w(&|r| if r.precision_off.is_nan() { 0.0 } else { r.precision_off }),
    );
    let peaks_ms = std::env::var("PEAKS_MS").unwrap_or_else(|_| format!("{}", b.peaks / 1000));
    println!("\nDecision rules (peaks share {peaks_ms} ms), all files, duration-weighted:\n");
    println!("| rule | peaks/s (offline {:.3}) | offline peaks found live | live peaks near an offline one | candidates exact at the horizon |", w(&|r| r.rate_off));
    println!("|---|---|---|---|---|");
    for (n, (name, _, _)) in variants(STEP_US).iter().enumerate() {
        println!(
            "| {name} | {:.3} | {:.0} % | {:.0} % | {:.0} % |",
            w(&|r| r.variants[n][0]),
            100.0 * w(&|r| r.variants[n][1]),
            100.0 * w(&|r| r.variants[n][2]),
            100.0 * w(&|r| r.variants[n][3]),
        );
    }
    let mut thr: Vec<f64> = all.iter().map(|r| r.thr_off).collect();
    thr.sort_by(f64::total_cmp);
    if let Some(m) = thr.get(thr.len() / 2) {
        println!("median whole-file threshold with the live window: {m:.2}");
    }
    Ok(())
}
