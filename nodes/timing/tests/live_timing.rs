//! `pitch_peaks` and `gesture_slots` with a bounded lookahead (live), driven through
//! `ggflow_core::NodeHost` as the executors drive them. NodeHost stops a node that emits
//! earlier than its output frontier allows, so every run here also proves the declared latency
//! honest.

use std::sync::Arc;

use ggflow_core::{
    BuildContext, Configured, FeatureFrame, GestureBudget, GestureSlot, Item, Micros, NodeHost, Payload, PitchPeak,
    Registry, END,
};
use ggflow_timing::streaming_peaks::{
    CalibrationOptions, Prominence, StreamingOptions, StreamingPeaks, Threshold, UnboundedOptions,
};
use ggflow_timing::{calibrate_prominence_with, find_peaks, slots_from_peaks, PeakOptions, SlotOptions};
use serde_json::{json, Value};

const STEP: Micros = 10_000;

fn configure(kind: &str, params: Value) -> Configured {
    let mut registry = Registry::new();
    ggflow_timing::nodes::register(&mut registry);
    let factory = registry.get(kind).expect("kind");
    factory.configure(&params).unwrap_or_else(|e| panic!("{kind} {params}: {e:?}"))
}

fn host(kind: &str, params: Value) -> (NodeHost, Micros) {
    let c = configure(kind, params);
    let node = c.build(&BuildContext::default()).expect("build");
    (NodeHost::new(node, &c), c.latency)
}

fn problems(kind: &str, params: Value) -> Vec<String> {
    let mut registry = Registry::new();
    ggflow_timing::nodes::register(&mut registry);
    match registry.get(kind).expect("kind").configure(&params) {
        Ok(_) => Vec::new(),
        Err(ps) => ps.into_iter().map(|p| format!("{}: {}", p.param, p.message)).collect(),
    }
}

fn frames(xs: &[f64]) -> Vec<Item> {
    let columns: Arc<[String]> = Arc::from(vec!["F0_Hz".to_string()]);
    xs.iter()
        .enumerate()
        .map(|(k, &v)| {
            Item::new(k as Micros * STEP, FeatureFrame { columns: Arc::clone(&columns), values: vec![v as f32] })
        })
        .collect()
}

/// How the input arrives: batches of `size` elements, each with the frontier `frontier(last
/// time of the batch, time of the next element)`; then the port closes.
#[derive(Clone, Copy, Debug)]
enum Delivery {
    /// Everything at once, frontier END.
    AllAtOnce,
    /// Batches of n, frontier just past the batch's last element.
    Batches(usize),
    /// Batches of n, frontier at the batch's last element (the tightest promise).
    BatchesAtLast(usize),
    /// Batches of n, frontier at the next element's time (the loosest honest promise).
    BatchesToNext(usize),
}

const DELIVERIES: [Delivery; 7] = [
    Delivery::AllAtOnce,
    Delivery::Batches(1),
    Delivery::BatchesAtLast(1),
    Delivery::BatchesToNext(1),
    Delivery::Batches(10),
    Delivery::BatchesToNext(7),
    Delivery::BatchesAtLast(33),
];

/// The batches `how` cuts `items` into, each with the frontier pushed after it.
fn batches(items: &[Item], how: Delivery) -> Vec<(std::ops::Range<usize>, Micros)> {
    let size = match how {
        Delivery::AllAtOnce => items.len().max(1),
        Delivery::Batches(n) | Delivery::BatchesAtLast(n) | Delivery::BatchesToNext(n) => n,
    };
    let mut out = Vec::new();
    let mut start = 0;
    while start < items.len() {
        let end = (start + size).min(items.len());
        let last = items[end - 1].time;
        let frontier = match how {
            Delivery::AllAtOnce => END,
            // Just past the batch, unless the next element shares its time.
            Delivery::Batches(_) => items.get(end).map_or(last + 1, |i| i.time.min(last + 1)),
            Delivery::BatchesAtLast(_) => last,
            Delivery::BatchesToNext(_) => items.get(end).map_or(last + 1, |i| i.time),
        };
        out.push((start..end, frontier));
        start = end;
    }
    out
}

/// Runs a one-input node on `items` delivered as `how`; returns its output and checks after
/// every step that the output frontier keeps the declared latency.
fn drive(h: &mut NodeHost, latency: Micros, items: &[Item], how: Delivery) -> Vec<Item> {
    let mut out = vec![Vec::new()];
    for (range, frontier) in batches(items, how) {
        h.push(0, items[range].iter().cloned(), frontier).expect("push");
        let f = h.step(&mut out).unwrap_or_else(|e| panic!("{how:?}: {e}"));
        if frontier != END {
            assert!(
                f >= frontier.saturating_sub(latency),
                "{how:?}: output frontier {f} behind {frontier} − {latency}"
            );
        }
    }
    h.close(0);
    assert_eq!(h.step(&mut out).expect("final step"), END);
    out.pop().unwrap_or_default()
}

fn peaks_of(items: &[Item]) -> Vec<(Micros, f32, f32)> {
    items
        .iter()
        .map(|i| match &i.payload {
            Payload::PitchPeak(p) => (i.time, p.value, p.prominence),
            other => panic!("not a peak: {other:?}"),
        })
        .collect()
}

fn slots_of(items: &[Item]) -> Vec<(Micros, Micros, Micros, Micros)> {
    items
        .iter()
        .map(|i| match &i.payload {
            Payload::GestureSlot(s) => (i.time, s.start, s.anchor, s.end),
            other => panic!("not a slot: {other:?}"),
        })
        .collect()
}

/// A speech-like F0 contour at 100 fps: voiced stretches of a wandering F0 with jitter,
/// quantised to 0.5 Hz (so that plateaus occur), separated by unvoiced zeros.
fn contour(seconds: f64, seed: u64) -> Vec<f64> {
    let mut rng = ggflow_core::rng::SplitMix64::new(seed);
    let n = (seconds * 100.0) as usize;
    let mut out = Vec::with_capacity(n);
    let mut f0 = 150.0;
    while out.len() < n {
        let voiced = 20 + (rng.unit() * 120.0) as usize;
        for _ in 0..voiced {
            f0 = (f0 + (rng.unit() - 0.5) * 8.0).clamp(80.0, 300.0);
            out.push((f0 * 2.0).round() / 2.0);
        }
        let unvoiced = 5 + (rng.unit() * 40.0) as usize;
        out.extend(std::iter::repeat_n(0.0, unvoiced));
    }
    out.truncate(n);
    out
}

// --- Unbounded: today's output -------------------------------------------------------------

#[test]
fn unbounded_pitch_peaks_are_the_whole_file_calibration() {
    for (seed, params) in
        [(1, json!({})), (2, json!({"lookahead_ms": "unbounded"})), (3, json!({"prominence": 20.0, "wlen": 31}))]
    {
        let x = contour(30.0, seed);
        let (mut h, latency) = host("pitch_peaks", params.clone());
        assert_eq!(latency, END);
        let got = peaks_of(&drive(&mut h, latency, &frames(&x), Delivery::Batches(10)));
        let f32_x: Vec<f64> = x.iter().map(|&v| f64::from(v as f32)).collect();
        let mut opts = PeakOptions {
            prominence: params.get("prominence").and_then(Value::as_f64),
            wlen: params.get("wlen").and_then(Value::as_f64),
            ..Default::default()
        };
        if opts.prominence.is_none() {
            let fps = (x.len() - 1) as f64 / ((x.len() - 1) as f64 * STEP as f64 / 1e6);
            opts.prominence = Some(calibrate_prominence_with(&f32_x, fps, 1.0 / 1.5, &opts).unwrap());
        }
        let expected = offline_peaks(&f32_x, &opts);
        assert!(!expected.is_empty());
        assert_eq!(got, expected, "{params}");
    }
}

#[test]
fn unbounded_gesture_slots_are_slots_from_peaks() {
    let anchors: Vec<Micros> = vec![300_000, 1_000_000, 1_250_000, 4_000_000, 4_100_000, 9_000_000];
    let items: Vec<Item> = anchors.iter().map(|&t| Item::new(t, PitchPeak { value: 1.0, prominence: 1.0 })).collect();
    let (mut h, latency) = host("gesture_slots", json!({}));
    assert_eq!(latency, END);
    let got = slots_of(&drive(&mut h, latency, &items, Delivery::Batches(1)));
    let times: Vec<f64> = anchors.iter().map(|&t| t as f64 / 1e6).collect();
    let us = |s: f64| (s * 1e6).round().max(0.0) as Micros;
    let expected: Vec<_> = slots_from_peaks(&times, &SlotOptions::default())
        .unwrap()
        .iter()
        .zip(&anchors)
        .map(|(s, &a)| (a, us(s.start_s), a, us(s.end_s)))
        .collect();
    assert_eq!(got, expected);
}

// --- Bounded pitch_peaks -------------------------------------------------------------------

#[test]
fn bounded_pitch_peaks_do_not_depend_on_the_delivery() {
    for (seed, params) in [
        (11, json!({"lookahead_ms": 500})),
        (12, json!({"lookahead_ms": 250})),
        (13, json!({"lookahead_ms": 1000, "prominence": 15.0})),
        (14, json!({"lookahead_ms": 500, "wlen": 9, "height": 120.0})),
    ] {
        let x = contour(40.0, seed);
        let items = frames(&x);
        let mut reference: Option<Vec<Item>> = None;
        for how in DELIVERIES {
            let (mut h, latency) = host("pitch_peaks", params.clone());
            let b = GestureBudget::split(params["lookahead_ms"].as_u64().unwrap() * 1000);
            assert_eq!(latency, b.peaks);
            let got = drive(&mut h, latency, &items, how);
            match &reference {
                None => {
                    assert!(got.len() > 5, "{params}: only {} peaks", got.len());
                    reference = Some(got);
                }
                Some(r) => assert_eq!(peaks_of(&got), peaks_of(r), "{params} {how:?}"),
            }
        }
    }
}

#[test]
fn a_fixed_prominence_gives_scipy_with_the_window() {
    // With a given prominence and wlen, live = scipy find_peaks(wlen = 2·(peaks share in
    // frames) + 1), up to plateaus of 2·half frames (prominence 0 there, below any positive
    // threshold).
    let x = contour(60.0, 21);
    let (mut h, latency) = host("pitch_peaks", json!({"lookahead_ms": 500, "prominence": 10.0, "wlen": 21}));
    let got = peaks_of(&drive(&mut h, latency, &frames(&x), Delivery::Batches(1)));
    let f32_x: Vec<f64> = x.iter().map(|&v| f64::from(v as f32)).collect();
    let expected =
        offline_peaks(&f32_x, &PeakOptions { prominence: Some(10.0), wlen: Some(21.0), ..Default::default() });
    assert_eq!(got, expected);
}

#[test]
fn live_check_rejects_what_the_lookahead_cannot_decide() {
    let p = problems("pitch_peaks", json!({"lookahead_ms": 500, "distance": 10}));
    assert!(p.iter().any(|m| m.starts_with("distance:") && m.contains("lookahead_ms")), "{p:?}");
    // 500 ms -> 100 ms for the peaks: wlen up to 21 frames at the 10 ms hop.
    assert!(problems("pitch_peaks", json!({"lookahead_ms": 500, "wlen": 21})).is_empty());
    let p = problems("pitch_peaks", json!({"lookahead_ms": 500, "wlen": 23}));
    assert!(p.iter().any(|m| m.starts_with("wlen:") && m.contains("lookahead_ms") && m.contains("100 ms")), "{p:?}");
    // Offline keeps both.
    assert!(problems("pitch_peaks", json!({"distance": 10, "wlen": 101})).is_empty());
    // Frames slower than the check assumed: the node reports it at run time.
    let (mut h, _) = host("pitch_peaks", json!({"lookahead_ms": 500, "wlen": 21}));
    let columns: Arc<[String]> = Arc::from(vec!["F0_Hz".to_string()]);
    let slow: Vec<Item> = (0..5)
        .map(|k| Item::new(k * 20_000, FeatureFrame { columns: Arc::clone(&columns), values: vec![100.0] }))
        .collect();
    h.push(0, slow, END).unwrap();
    let mut out = vec![Vec::new()];
    let e = h.step(&mut out).expect_err("window too wide for 20 ms frames").to_string();
    assert!(e.contains("frame step"), "{e}");
}

/// Golden-ratio sequence: evenly spread values, so that quantiles of a short past are exact
/// to about one part in its length.
fn spread(k: usize) -> f64 {
    (k as f64 * 0.618_033_988_749_895).fract()
}

#[test]
fn the_running_calibration_converges_in_seconds() {
    // 60 s at 100 fps: a flat 100 Hz line with a triangular bump every 0.5 s (2 candidates/s)
    // of prominence 10..110 Hz, evenly spread. Target 0.5/s keeps the top quarter, so the
    // threshold should be the 75 % quantile, 85 Hz; the default prior (80 Hz) is near, so
    // start it 2× off (160 Hz) to see the convergence itself.
    let n = 6000;
    let mut x = vec![100.0; n];
    let mut heights = Vec::new();
    for (k, c) in (25..n - 25).step_by(50).enumerate() {
        let h = 10.0 + 100.0 * spread(k + 1);
        heights.push((c, h));
        for j in 0..8usize {
            let v = 100.0 + h * (8 - j) as f64 / 8.0;
            x[c - j] = v;
            x[c + j] = v;
        }
    }
    let opts = CalibrationOptions {
        target_rate_per_s: 0.5,
        window_s: 60.0,
        prior_prominence: 160.0,
        prior_fade_s: 2.0,
        feedback: false,
    };
    // Windowed, and unbounded: every bump's right side is back at the flat line (its left
    // base) 8 frames after its top, within the horizon, so both give the bump's height.
    for prominence in [
        Prominence::Windowed,
        Prominence::Unbounded(UnboundedOptions { memory_frames: 3000, guess: 1.0, calibrate_on_final: false }),
    ] {
        converges(&x, &heights, n, opts, prominence);
    }
}

fn converges(x: &[f64], heights: &[(usize, f64)], n: usize, opts: CalibrationOptions, prominence: Prominence) {
    let mut s = StreamingPeaks::new(StreamingOptions {
        height: None,
        half_window: 10,
        threshold: Threshold::Running(opts),
        horizon_us: Some(100_000),
        prominence,
    })
    .unwrap();
    let mut decisions = Vec::new();
    for (k, &v) in x.iter().enumerate() {
        s.push(k as Micros * STEP, v, &mut |d| decisions.push(d)).unwrap();
    }
    s.finish(&mut |d| decisions.push(d));
    assert_eq!(decisions.len(), heights.len());
    for (d, &(c, h)) in decisions.iter().zip(heights) {
        assert_eq!(d.index, c);
        assert!(d.exact);
        assert!((d.prominence - h).abs() < 1e-9);
    }
    let converged_by = decisions
        .iter()
        .rposition(|d| (d.threshold - 85.0).abs() > 0.1 * 85.0)
        .map_or(0.0, |i| decisions[i + 1].time as f64 / 1e6);
    println!("threshold within 10 % of 85 Hz from {converged_by} s");
    assert!(converged_by <= 5.0, "threshold within 10 % of 85 Hz only from {converged_by} s");
    // And the rate: after the first 5 s, one kept candidate per 2 s (±10 %).
    let kept = decisions.iter().filter(|d| d.kept && d.time >= 5_000_000).count() as f64;
    let rate = kept / (n as f64 / 100.0 - 5.0);
    println!("kept rate after 5 s: {rate:.3}/s");
    assert!((rate - 0.5).abs() <= 0.05, "rate {rate}");
}

// --- Bounded gesture_slots -----------------------------------------------------------------

fn peak_items(times: &[Micros]) -> Vec<Item> {
    times.iter().map(|&t| Item::new(t, PitchPeak { value: 1.0, prominence: 1.0 })).collect()
}

/// The slots' share of the lookahead (how long a slot waits for its next peak).
fn wait_at(lookahead_ms: u64) -> Micros {
    GestureBudget::split(lookahead_ms * 1000).slots
}

#[test]
fn bounded_slots_equal_offline_when_all_gaps_are_short() {
    // 500 ms lookahead: a slot waits W (75 ms). Gaps of 30 ms..W (a repeated time is one slot).
    let wait = wait_at(500);
    let mut rng = ggflow_core::rng::SplitMix64::new(5);
    let mut times = vec![200_000u64];
    while times.len() < 60 {
        let gap = 30_000 + (rng.unit() * (wait - 30_000) as f64) as Micros;
        let t = times[times.len() - 1] + gap;
        times.push(t);
    }
    times.push(times[times.len() - 1] + wait); // exactly at the wait: still in time
    let mut with_repeat = times.clone();
    with_repeat.insert(10, times[10]);
    let items = peak_items(&with_repeat);
    let (mut off, l) = host("gesture_slots", json!({}));
    let offline = slots_of(&drive(&mut off, l, &items, Delivery::AllAtOnce));
    assert_eq!(offline.len(), times.len());
    for how in DELIVERIES {
        let (mut live, latency) = host("gesture_slots", json!({"lookahead_ms": 500}));
        // The wait is in the stamps, not in the declared latency.
        assert_eq!(latency, 0);
        let got = slots_of(&drive(&mut live, latency, &items, how));
        // Stamped at the end of the wait; the slot itself is offline's.
        let restamped: Vec<_> = offline.iter().map(|&(t, s, a, e)| (t + wait, s, a, e)).collect();
        assert_eq!(got, restamped, "{how:?}");
    }
}

#[test]
fn a_slot_waits_its_share_for_the_next_peak() {
    // 1000 ms lookahead: wait W = 150 ms; max_slot_s 3 s, single_peak_duration_s 1.5 s.
    let w = wait_at(1000);
    assert_eq!(w, 150_000);
    let s = |t: f64| (t * 1e6).round() as Micros;
    let times = [s(1.0), s(1.08), s(2.0), s(2.15), s(6.0)];
    let (mut h, latency) = host("gesture_slots", json!({"lookahead_ms": 1000}));
    let got = slots_of(&drive(&mut h, latency, &peak_items(&times), Delivery::Batches(1)));
    let slot = |a: f64, d: f64| (s(a) + w, s(a - 0.55 * d), s(a), s(a + 0.45 * d));
    let expected = vec![
        slot(1.0, 2.0 * 0.08),  // next within the wait, no previous: 2 · next gap
        slot(1.08, 2.0 * 0.08), // next 0.92 s away > W: min(2 · 0.08, 3)
        slot(2.0, 2.0 * 0.15),  // next exactly at the wait: as offline, 2 · min(0.92, 0.15)
        slot(2.15, 2.0 * 0.15), // next 3.85 s away: min(2 · 0.15, 3)
        slot(6.0, 3.0),         // the last: min(2 · 3.85, 3) (offline: 7.7 s)
    ];
    assert_eq!(got, expected);
    // A lone peak: single_peak_duration_s.
    let (mut h, latency) = host("gesture_slots", json!({"lookahead_ms": 1000, "max_slot_s": 2.0}));
    let got = slots_of(&drive(&mut h, latency, &peak_items(&[s(3.0)]), Delivery::AllAtOnce));
    assert_eq!(got, vec![slot(3.0, 1.5)]);
    assert!(!problems("gesture_slots", json!({"max_slot_s": 0.0})).is_empty());
}

#[test]
fn the_live_chain_does_not_depend_on_the_delivery() {
    // pitch_peaks -> gesture_slots, each step's output and frontier fed on at once, as an
    // executor does; the frames arrive in different batches.
    let x = contour(40.0, 31);
    let items = frames(&x);
    let mut reference: Option<Vec<(Micros, Micros, Micros, Micros)>> = None;
    for how in DELIVERIES {
        let (mut peaks, lp) = host("pitch_peaks", json!({"lookahead_ms": 500}));
        let (mut slots, ls) = host("gesture_slots", json!({"lookahead_ms": 500}));
        let mut got = Vec::new();
        let mut feed = |peaks: &mut NodeHost, slots: &mut NodeHost, frontier: Option<Micros>| {
            let mut p_out = vec![Vec::new()];
            let pf = peaks.step(&mut p_out).expect("peaks step");
            if let Some(f) = frontier.filter(|&f| f != END) {
                assert!(pf >= f.saturating_sub(lp));
            }
            slots.push(0, p_out.pop().unwrap_or_default(), pf).expect("push slots");
            if pf == END {
                slots.close(0);
            }
            let mut s_out = vec![Vec::new()];
            let sf = slots.step(&mut s_out).expect("slots step");
            assert!(sf >= pf.saturating_sub(ls), "{how:?}: slots frontier {sf} behind {pf} − {ls}");
            got.extend(s_out.pop().unwrap_or_default());
        };
        for (range, frontier) in batches(&items, how) {
            peaks.push(0, items[range].iter().cloned(), frontier).expect("push");
            feed(&mut peaks, &mut slots, Some(frontier));
        }
        peaks.close(0);
        feed(&mut peaks, &mut slots, None);
        assert!(slots.is_finished());
        let got = slots_of(&got);
        match &reference {
            None => {
                assert!(got.len() > 10);
                reference = Some(got);
            }
            Some(r) => assert_eq!(&got, r, "{how:?}"),
        }
    }
}

#[test]
fn slots_carry_the_slot_payload() {
    // Sanity of the payload the chain test compares.
    let (mut h, latency) = host("gesture_slots", json!({"lookahead_ms": 500}));
    let out = drive(&mut h, latency, &peak_items(&[1_000_000]), Delivery::AllAtOnce);
    assert!(matches!(&out[0].payload, Payload::GestureSlot(GestureSlot { anchor: 1_000_000, .. })));
}

#[test]
fn exact_when_resolved_live_equals_offline() {
    // Voiced stretches of at most h frames (10 at 500 ms) between unvoiced zeros: every right
    // base is resolved within the horizon (the contour is back at 0, at or below any left
    // base), so live (no wlen) gives offline's peaks and prominences for the same threshold.
    let mut rng = ggflow_core::rng::SplitMix64::new(41);
    let mut x = Vec::new();
    while x.len() < 6000 {
        let voiced = 3 + (rng.unit() * 7.0) as usize;
        let mut f0 = 100.0 + rng.unit() * 150.0;
        for _ in 0..voiced {
            f0 += ((rng.unit() - 0.5) * 40.0).round();
            x.push(f0);
        }
        x.extend(std::iter::repeat_n(0.0, 2 + (rng.unit() * 30.0) as usize));
    }
    let f32_x: Vec<f64> = x.iter().map(|&v| f64::from(v as f32)).collect();
    let fps = 100.0;
    let thr = calibrate_prominence_with(&f32_x, fps, 1.0 / 1.5, &PeakOptions::default()).unwrap();
    let expected = offline_peaks(&f32_x, &PeakOptions { prominence: Some(thr), ..Default::default() });
    assert!(expected.len() > 20);
    for how in DELIVERIES {
        let (mut h, latency) = host("pitch_peaks", json!({"lookahead_ms": 500, "prominence": thr}));
        let got = peaks_of(&drive(&mut h, latency, &frames(&x), how));
        assert_eq!(got, expected, "{how:?}");
    }
    // The detector says so: every decision was exact at its horizon.
    let mut s = StreamingPeaks::new(StreamingOptions {
        height: None,
        half_window: 10,
        threshold: Threshold::Fixed(thr),
        horizon_us: Some(100_000),
        prominence: Prominence::Unbounded(UnboundedOptions {
            memory_frames: 3000,
            guess: 1.0,
            calibrate_on_final: false,
        }),
    })
    .unwrap();
    let mut all_exact = true;
    for (k, &v) in f32_x.iter().enumerate() {
        s.push(k as Micros * STEP, v, &mut |d| all_exact &= d.exact).unwrap();
    }
    assert!(all_exact);
}

#[test]
fn the_live_rate_on_a_speech_like_contour_stays_near_the_target() {
    // A stationary speech-like contour of 10 minutes. The calibration keeps the target rate of
    // what it is given (the test above), but the optimistic guess for candidates unresolved at
    // the horizon keeps the earlier maxima of a voiced stretch that later rises higher, which
    // offline drops: the node keeps about 1.3× the target here, as on the shared speech
    // (docs/live.md). The bound guards against worse.
    let x = contour(600.0, 77);
    let (mut h, latency) = host("pitch_peaks", json!({"lookahead_ms": 500}));
    let got = peaks_of(&drive(&mut h, latency, &frames(&x), Delivery::AllAtOnce));
    let late = got.iter().filter(|p| p.0 >= 60_000_000).count() as f64 / 540.0;
    println!("kept rate after 60 s: {late:.3}/s");
    assert!((0.85 / 1.5..=1.4 / 1.5).contains(&late), "rate {late}");
}

/// The running calibration alone keeps the target rate of exchangeable candidates once the past
/// is long enough (a minute of them, 18 per second as in speech).
#[test]
fn the_running_calibration_keeps_the_target_rate() {
    use ggflow_timing::streaming_peaks::RunningCalibration;
    let mut c = RunningCalibration::new(CalibrationOptions {
        target_rate_per_s: 1.0 / 1.5,
        window_s: 60.0,
        prior_prominence: 188.0,
        prior_fade_s: 2.0,
        feedback: false,
    })
    .unwrap();
    let mut rng = ggflow_core::rng::SplitMix64::new(3);
    c.start_at(0);
    let mut kept = 0;
    let n = 180_000u64; // 18 per second over 600 s
    for k in 0..n {
        let t = k * 600_000_000 / n;
        let p = rng.unit() * 300.0;
        let thr = c.threshold(t);
        c.add(t, p);
        if t >= 60_000_000 && thr <= p {
            kept += 1;
        }
    }
    let rate = kept as f64 / 540.0;
    assert!((rate - 1.0 / 1.5).abs() <= 0.05 / 1.5, "rate {rate}");
}

/// scipy's peaks of `x` (10 ms frames) as the node emits them: time, value, prominence.
fn offline_peaks(x: &[f64], opts: &PeakOptions) -> Vec<(Micros, f32, f32)> {
    find_peaks(x, opts).iter().map(|p| (p.index as Micros * STEP, x[p.index] as f32, p.prominence as f32)).collect()
}
