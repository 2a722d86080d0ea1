//! Unit tests on synthetic data, plus data tests that read `$GGFLOW_DATA` when present.

use crate::labels::*;
use crate::*;
use ggflow_core::rng::SplitMix64 as Rng;
use std::path::PathBuf;

fn data_dir() -> Option<PathBuf> {
    let root = std::env::var("GGFLOW_DATA")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data").into());
    let p = PathBuf::from(root);
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("skipping: data folder {} not present (set GGFLOW_DATA)", p.display());
        None
    }
}

// ------------------------------------------------------------------ labels

#[test]
fn phase_aliases() {
    assert_eq!(Phase::parse("Rest"), Some(Phase::None));
    assert_eq!(Phase::parse("Retraction"), Some(Phase::Retract));
    assert_eq!(Phase::parse("Preparação"), Some(Phase::Preparation));
    assert_eq!(Phase::parse("pre-hold"), Some(Phase::Hold));
    assert_eq!(Phase::parse("Partial Retract"), Some(Phase::PartialRetract));
    assert_eq!(Phase::parse("S"), Some(Phase::Stroke));
    assert_eq!(Phase::parse("wave"), None);
    for p in Phase::ALL {
        assert_eq!(Phase::parse(p.name()), Some(p));
    }
    assert_eq!(Task::FourClass.label(Phase::Retract), "other");
    assert_eq!(Task::FourClass.label(Phase::None), "other");
    assert_eq!(Task::Stroke.label(Phase::Hold), "no_stroke");
}

#[test]
fn interval_csv_round_trip() {
    let ivs = vec![
        Interval { start: 0.5, end: 1.25, label: "stroke".into() },
        Interval { start: 1.25, end: 2.0, label: "hold".into() },
    ];
    let text = write_interval_csv(&ivs);
    let back = parse_interval_csv(&text, "mem.csv").expect("parse");
    assert_eq!(back, ivs);
    // headerless, comments, tabs
    let back = parse_interval_csv("# c\n0.5\t1.25\tstroke\n1.25,2,hold\n", "mem").expect("parse");
    assert_eq!(back, ivs);
    let e = parse_interval_csv("start,end,label\n1,x,stroke\n", "bad.csv").expect_err("bad");
    assert!(e.to_string().starts_with("bad.csv:2:"), "{e}");
    let e = parse_interval_csv("1,0.5,stroke\n", "bad.csv").expect_err("bad");
    assert!(e.to_string().contains("bad.csv:1:"), "{e}");
    assert!(parse_interval_csv("1,2\n", "bad.csv").is_err());
}

#[test]
fn frames_round_trip() {
    let ivs = vec![
        Interval { start: 0.0, end: 0.5, label: "a".into() },
        Interval { start: 0.5, end: 0.75, label: "b".into() },
        Interval { start: 1.0, end: 1.5, label: "a".into() },
    ];
    let fr = intervals_to_frames(&ivs, 20.0, 30, "none");
    assert_eq!(fr.len(), 30);
    assert_eq!(fr[9], "a");
    assert_eq!(fr[10], "b");
    assert_eq!(fr[14], "b");
    assert_eq!(fr[15], "none");
    assert_eq!(fr[20], "a");
    assert_eq!(fr[29], "a");
    let back = frames_to_intervals(&fr, 20.0);
    let again = intervals_to_frames(&back, 20.0, 30, "none");
    assert_eq!(fr, again);
    assert_eq!(back.len(), 4);
    assert!((back[1].start - 0.5).abs() < 1e-12 && (back[1].end - 0.75).abs() < 1e-12);
}

const EAF: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ANNOTATION_DOCUMENT FORMAT="3.0" VERSION="3.0">
  <HEADER MEDIA_FILE="" TIME_UNITS="milliseconds"/>
  <!-- a comment with <TIER> inside -->
  <TIME_ORDER>
    <TIME_SLOT TIME_SLOT_ID="ts1" TIME_VALUE="1000"/>
    <TIME_SLOT TIME_SLOT_ID="ts2"/>
    <TIME_SLOT TIME_SLOT_ID="ts3" TIME_VALUE="3000"/>
    <TIME_SLOT TIME_SLOT_ID="ts4" TIME_VALUE="3500"/>
  </TIME_ORDER>
  <TIER LINGUISTIC_TYPE_REF="lt" TIER_ID="phases">
    <ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a1" TIME_SLOT_REF1="ts1" TIME_SLOT_REF2="ts2">
      <ANNOTATION_VALUE>Preparation</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION>
    <ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a2" TIME_SLOT_REF1="ts2" TIME_SLOT_REF2="ts3">
      <ANNOTATION_VALUE>stroke &amp; beat</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION>
  </TIER>
  <TIER LINGUISTIC_TYPE_REF="sym" PARENT_REF="phases" TIER_ID="notes">
    <ANNOTATION><REF_ANNOTATION ANNOTATION_ID="a3" ANNOTATION_REF="a2"><ANNOTATION_VALUE>big</ANNOTATION_VALUE></REF_ANNOTATION></ANNOTATION>
  </TIER>
  <TIER TIER_ID="empty"/>
</ANNOTATION_DOCUMENT>
"#;

#[test]
fn elan_parse() {
    let d = parse_elan(EAF, "mem.eaf").expect("parse");
    assert_eq!(d.tiers.len(), 3);
    let p = d.tier("phases").expect("tier");
    assert_eq!(p.intervals.len(), 2);
    assert_eq!(p.intervals[0], Interval { start: 1.0, end: 2.0, label: "Preparation".into() });
    assert_eq!(p.intervals[1], Interval { start: 2.0, end: 3.0, label: "stroke & beat".into() });
    let n = d.tier("notes").expect("tier");
    assert_eq!(n.intervals, vec![Interval { start: 2.0, end: 3.0, label: "big".into() }]);
    assert!(d.tier("empty").expect("tier").intervals.is_empty());
    // errors name the file and line
    let bad = EAF.replace("TIME_SLOT_REF2=\"ts3\"", "TIME_SLOT_REF2=\"ts9\"");
    let e = parse_elan(&bad, "bad.eaf").expect_err("bad");
    assert!(e.to_string().starts_with("bad.eaf:14:"), "{e}");
    let bad = EAF.replace("TIME_VALUE=\"3000\"", "TIME_VALUE=\"3x\"");
    let e = parse_elan(&bad, "bad.eaf").expect_err("bad");
    assert!(e.to_string().starts_with("bad.eaf:8:"), "{e}");
    assert!(parse_elan("<foo/>", "x").is_err());
    assert!(parse_elan("<ANNOTATION_DOCUMENT><TIER TIER_ID=\"a\"", "x").is_err());
}

#[test]
fn elan_real_file() {
    let Some(d) = data_dir() else { return };
    let p = d.join("phases/elan/Test_Video.eaf");
    if !p.is_file() {
        eprintln!("skipping: {} absent", p.display());
        return;
    }
    let doc = read_elan(&p).expect("eaf");
    let g = doc.tier("gesture_id").expect("gesture_id tier");
    // agrees with the authors' CSV export
    let csv = read_interval_csv(d.join("phases/elan/TEST_VIDEO_gestures_found_elan_gesture_id.csv")).expect("csv");
    assert_eq!(g.intervals.len(), csv.len());
    for (a, b) in g.intervals.iter().zip(&csv) {
        // the export rounds some times by up to 10 ms
        assert!((a.start - b.start).abs() < 0.011 && (a.end - b.end).abs() < 0.011, "{a:?} {b:?}");
        assert_eq!(a.label, b.label);
    }
    assert!(doc.tier("min").is_some());
    assert_eq!(read_intervals(&p, Some("gesture_id")).expect("tier").len(), csv.len());
    assert!(read_intervals(&p, None).is_err()); // two tiers with annotations
    assert!(read_intervals(&p, Some("nope")).is_err());
}

#[test]
fn uci_parse_and_errors() {
    let text = "\u{feff}lhx,lhy,lhz,rhx,rhy,rhz,hx,hy,hz,sx,sy,sz,lwx,lwy,lwz,rwx,rwy,rwz,timestamp,phase\n\
        1,1,1,2,2,2,0,0,0,0,2,0,1,1,1,2,2,2,1000,Rest\n\
        1,1,1,2,2,2,0,0,0,0,2,0,1,1,1,2,2,2,1000,Rest\n\
        1,1.5,1,2,2,2,0,0,0,0,2,0,1,1,1,2,2,2,1033,Stroke\n";
    let ls = parse_uci_raw(text, "t.csv", "t").expect("parse");
    assert_eq!(ls.seq.num_frames(), 2); // duplicate timestamp dropped
    assert_eq!(ls.labels, vec![Phase::None, Phase::Stroke]);
    assert!((ls.seq.times[1] - 0.033).abs() < 1e-9);
    assert!((uci_timestamp_seconds(5800012) - uci_timestamp_seconds(5759980) - 0.032).abs() < 1e-9);
    // relative to spine (0,2,0), scaled by head–spine distance 2
    assert_eq!(ls.seq.get(0, 0), [0.5, -0.5, 0.5]);
    let bad = text.replace("1033,Stroke", "1033,Wave");
    let e = parse_uci_raw(&bad, "t.csv", "t").expect_err("bad");
    assert!(e.to_string().starts_with("t.csv:4:"), "{e}");
    let bad = text.replace("1,1.5,1", "1,x,1");
    let e = parse_uci_raw(&bad, "t.csv", "t").expect_err("bad");
    assert!(e.to_string().starts_with("t.csv:4:"), "{e}");
}

#[test]
fn uci_real_files() {
    let Some(d) = data_dir() else { return };
    let dir = d.join("phases/uci/raw");
    if !dir.is_dir() {
        eprintln!("skipping: {} absent", dir.display());
        return;
    }
    for (n, frames) in [("a1", 1747), ("b1", 1073), ("b3", 1423)] {
        let ls = read_uci_raw(dir.join(format!("{n}_raw.csv"))).expect("read");
        assert!(ls.seq.num_frames() + 2 >= frames && ls.seq.num_frames() <= frames + 1, "{n}: {}", ls.seq.num_frames());
        let fps = ls.seq.num_frames() as f64 / ls.seq.duration();
        assert!((20.0..40.0).contains(&fps), "{n}: {fps}");
        let max_dt = ls.seq.times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        assert!(max_dt < 0.5, "{n}: gap of {max_dt} s");
        assert!(ls.labels.contains(&Phase::Stroke) && ls.labels.contains(&Phase::Hold));
    }
}

// ------------------------------------------------------------------ sequences

#[test]
fn resample_linear() {
    let s = Sequence {
        name: "s".into(),
        times: vec![0.0, 0.1, 0.3],
        joint_names: vec!["j".into()],
        positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0]],
    };
    let r = s.resample(20.0);
    assert_eq!(r.num_frames(), 7);
    for (i, p) in r.positions.iter().enumerate() {
        assert!((p[0] - i as f32 * 0.5).abs() < 1e-5, "{i}: {p:?}");
    }
    assert!(Sequence { times: vec![0.0, 0.0, 0.1], ..s.clone() }.validate().is_err());
    assert!(LabelledSequence::new(s, vec![Phase::None]).is_err());
}

/// Synthetic take at 30 fps: rest segments (still, tiny noise) alternate with strokes (fast
/// oscillation), preparations (slow drift up) and holds (still, raised).
fn synthetic(seed: u64, seconds: f64) -> LabelledSequence {
    let mut rng = Rng::seeded(seed);
    let fps = 30.0;
    let mut pos = Vec::new();
    let mut labels = Vec::new();
    let mut t = 0usize;
    let n = (seconds * fps) as usize;
    let mut y = 0f32;
    while t < n {
        let seg = [Phase::None, Phase::Preparation, Phase::Stroke, Phase::Hold][rng.below(4)];
        let len = 15 + rng.below(30);
        let amp = 0.2 + 0.2 * rng.uniform_f32();
        for k in 0..len {
            let ph = k as f32 / fps as f32;
            let (dx, dy) = match seg {
                Phase::Stroke => ((ph * 12.0).sin() * amp, (ph * 9.0).cos() * amp),
                Phase::Preparation => (0.0, 0.0),
                _ => (0.0, 0.0),
            };
            match seg {
                Phase::Preparation => y = (y + 0.01).min(0.5),
                Phase::None => y = 0.0,
                _ => {}
            }
            let noise = || 0.002 * (rng_noise(seed, t as u64) - 0.5);
            pos.push([dx + noise(), y + dy, 0.0]);
            pos.push([-dx, y - dy + noise(), 0.1]);
            labels.push(seg);
            t += 1;
        }
    }
    let seq = Sequence::uniform("syn", fps, vec!["l".into(), "r".into()], pos).expect("seq");
    LabelledSequence::new(seq, labels).expect("labelled")
}

fn rng_noise(seed: u64, t: u64) -> f32 {
    Rng::seeded(seed.wrapping_mul(1_000_003).wrapping_add(t)).uniform_f32()
}

/// Saves `model` as `<file>.safetensors` in a fresh per-process temporary directory
/// `ggflow-phases-<tag>-<pid>`; returns (directory, file).
fn saved_in_temp(model: &PhaseModel, tag: &str, file: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("ggflow-phases-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let path = dir.join(format!("{file}.safetensors"));
    model.save(&path).expect("save");
    (dir, path)
}

fn tiny(task: Task) -> TrainConfig {
    TrainConfig {
        task,
        window: 40,
        train_hop: 10,
        dense: 16,
        hidden: 16,
        dropout: 0.0,
        epochs: 12,
        batch_size: 8,
        learning_rate: 1e-2,
        seed: 7,
        ..TrainConfig::default()
    }
}

#[test]
fn stroke_model_learns_velocity() {
    let train_set = vec![synthetic(1, 60.0)];
    let test = synthetic(2, 30.0);
    let model = train(&train_set, &tiny(Task::Stroke)).expect("train");
    let rep = model.train_report.clone().expect("report");
    assert!(rep.epoch_loss.last() < rep.epoch_loss.first(), "{:?}", rep.epoch_loss);
    let pred = model.predict(&test.seq).expect("predict");
    assert_eq!(pred.len(), test.seq.num_frames());
    let f = FScores::compute(&Task::Stroke.labels(&test.labels), &pred).expect("f");
    eprintln!("synthetic stroke: {}", serde_json::to_string(&f).unwrap_or_default());
    assert!(f.f_scores["stroke"] > 0.9, "{f:?}");

    // save / load round trip gives identical probabilities
    let (dir, path) = saved_in_temp(&model, "test", "stroke");
    let back = PhaseModel::load(&path).expect("load");
    assert_eq!(back.config(), model.config());
    assert_eq!(back.predict_proba(&test.seq).expect("p"), model.predict_proba(&test.seq).expect("p"));
    assert_eq!(model.config().decode, Decode::Viterbi);
    assert!(model.label_stats().is_some());
    assert_eq!(back.label_stats(), model.label_stats());
    assert_eq!(back.predict(&test.seq).expect("p"), model.predict(&test.seq).expect("p"));
    // not a model
    std::fs::write(dir.join("junk.safetensors"), b"junk").expect("write");
    assert!(matches!(PhaseModel::load(dir.join("junk.safetensors")), Err(PhasesError::ModelFile { .. })));
    let _ = std::fs::remove_dir_all(&dir);

    // wrong joints
    let mut other = test.seq.clone();
    other.joint_names = vec!["x".into(), "y".into()];
    assert!(model.predict(&other).is_err());
}

#[test]
fn four_class_deterministic() {
    let train_set = vec![synthetic(3, 40.0)];
    let test = synthetic(4, 20.0);
    let mut cfg = tiny(Task::FourClass);
    cfg.epochs = 3;
    cfg.dropout = 0.1;
    cfg.features.positions = true;
    let m1 = train(&train_set, &cfg).expect("train");
    let m2 = train(&train_set, &cfg).expect("train");
    let p1 = m1.predict_proba(&test.seq).expect("p");
    assert_eq!(p1, m2.predict_proba(&test.seq).expect("p"));
    assert!(p1.iter().all(|r| r.len() == 4 && (r.iter().sum::<f32>() - 1.0).abs() < 1e-4));
    let labels = m1.predict(&test.seq).expect("predict");
    assert!(labels.iter().all(|l| Task::FourClass.classes().contains(&l.as_str())));
    // a short sequence (shorter than a window) still predicts
    let short = Sequence {
        times: test.seq.times[..20].to_vec(),
        positions: test.seq.positions[..40].to_vec(),
        ..test.seq.clone()
    };
    assert_eq!(m1.predict(&short).expect("short").len(), 20);
}

#[test]
fn train_rejects_mixed_joints() {
    let a = synthetic(1, 5.0);
    let mut b = synthetic(2, 5.0);
    b.seq.joint_names = vec!["x".into(), "y".into()];
    assert!(train(&[a, b], &tiny(Task::Stroke)).is_err());
    assert!(train(&[], &tiny(Task::Stroke)).is_err());
}

#[test]
fn bvh_arm_joints() {
    let Some(d) = data_dir() else { return };
    let p = d.join("motion/genea2023/sample1.bvh");
    if !p.is_file() {
        eprintln!("skipping: {} absent", p.display());
        return;
    }
    let s = Sequence::from_bvh(&p).expect("bvh");
    eprintln!("{}: {} frames, joints {:?}", s.name, s.num_frames(), s.joint_names);
    assert!(s.num_frames() > 100);
    assert!(s.joint_names.iter().any(|n| n == "left_wrist") && s.joint_names.iter().any(|n| n == "right_elbow"));
    // an untrained-shape check: labels from an interval CSV line up with the frames
    let ivs = vec![Interval { start: 1.0, end: 2.0, label: "stroke".into() }];
    let ls = label_sequence(s, &ivs, "mem.csv").expect("label");
    assert_eq!(ls.labels.iter().filter(|p| **p == Phase::Stroke).count(), 30);
}

#[test]
fn viterbi_smooths_flicker() {
    // sticky 2-state chain: a one-step dip of the posterior does not switch the state
    let st = LabelStats::count(&[vec![0; 50].into_iter().chain(vec![1; 50]).collect()], 2);
    assert!((st.prior.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    assert!(st.trans.iter().all(|r| (r.iter().sum::<f32>() - 1.0).abs() < 1e-6));
    assert!(st.trans[0][0] > 0.9 && st.trans[1][1] > 0.9);
    let mut probs: Vec<Vec<f32>> = (0..40).map(|t| if t < 20 { vec![0.8, 0.2] } else { vec![0.2, 0.8] }).collect();
    probs[10] = vec![0.4, 0.6];
    let path = st.viterbi(&probs, 1.0);
    let want: Vec<usize> = (0..40).map(|t| usize::from(t >= 20)).collect();
    assert_eq!(path, want);
    assert!(st.viterbi(&[], 1.0).is_empty());
}

#[test]
fn old_config_json_decodes_by_argmax() {
    // model files written before `decode` existed hold no label statistics: they must read
    // as argmax decoding, not as the current default (Viterbi)
    let mut v = serde_json::to_value(TrainConfig::default()).expect("json");
    let o = v.as_object_mut().expect("object");
    o.remove("decode");
    o.remove("prior_power");
    let c: TrainConfig = serde_json::from_value(v).expect("config");
    assert_eq!(c.decode, Decode::Argmax);
    assert_eq!(c.prior_power, 1.0);
}

#[test]
fn viterbi_minimum_duration() {
    // weakly sticky chain: a 2-step excursion survives plain decoding, not a minimum of 4
    let st = LabelStats { trans: vec![vec![0.7, 0.3], vec![0.3, 0.7]], prior: vec![0.5, 0.5] };
    let mut probs: Vec<Vec<f32>> = vec![vec![0.97, 0.03]; 30];
    for p in &mut probs[10..12] {
        *p = vec![0.05, 0.95];
    }
    let plain = st.viterbi(&probs, 1.0);
    assert_eq!(plain[10..12], [1, 1]);
    assert_eq!(st.viterbi_min_duration(&probs, 1.0, 1), plain);
    assert_eq!(st.viterbi_min_duration(&probs, 1.0, 0), plain);
    let min4 = st.viterbi_min_duration(&probs, 1.0, 4);
    assert!(min4.iter().all(|&c| c == 0), "{min4:?}");
    // a long excursion is kept, and every inner segment lasts at least 4 steps
    for p in &mut probs[12..20] {
        *p = vec![0.05, 0.95];
    }
    let min4 = st.viterbi_min_duration(&probs, 1.0, 4);
    assert_eq!(min4[10..20], [1; 10]);
    assert!(st.viterbi_min_duration(&[], 1.0, 4).is_empty());
}

#[test]
fn old_config_json_keeps_architecture() {
    // files written before the convolution / layer / smoothing / duration fields existed
    // read as the architecture they were trained with
    let mut v = serde_json::to_value(TrainConfig::default()).expect("json");
    let o = v.as_object_mut().expect("object");
    for k in ["conv_kernel", "lstm_layers", "label_smoothing", "min_duration"] {
        o.remove(k);
    }
    let c: TrainConfig = serde_json::from_value(v).expect("config");
    assert_eq!((c.conv_kernel, c.lstm_layers), (1, 1));
    assert_eq!((c.label_smoothing, c.min_duration), (0.0, 0));
}

#[test]
fn conv_front_and_stacked_lstm_round_trip() {
    let train_set = vec![synthetic(5, 20.0)];
    let test = synthetic(6, 10.0);
    let mut cfg = tiny(Task::FourClass);
    cfg.epochs = 2;
    cfg.conv_kernel = 5;
    cfg.lstm_layers = 2;
    cfg.label_smoothing = 0.1;
    cfg.min_duration = 3;
    let model = train(&train_set, &cfg).expect("train");
    let (dir, path) = saved_in_temp(&model, "conv", "conv");
    let back = PhaseModel::load(&path).expect("load");
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(back.config(), model.config());
    assert_eq!(back.predict_proba(&test.seq).expect("p"), model.predict_proba(&test.seq).expect("p"));
    assert_eq!(model.predict(&test.seq).expect("p").len(), test.seq.num_frames());
    // invalid shapes are typed errors
    for bad in [
        TrainConfig { conv_kernel: 4, ..cfg.clone() },
        TrainConfig { lstm_layers: 0, ..cfg.clone() },
        TrainConfig { label_smoothing: 1.0, ..cfg.clone() },
    ] {
        assert!(matches!(train(&train_set, &bad), Err(PhasesError::Invalid(_))));
    }
}

// ------------------------------------------------------------------ explicit durations

/// Alternating segments of class 0 and 1, each `len` steps, `segments` of them.
fn alternating(len: usize, segments: usize) -> Vec<usize> {
    (0..segments).flat_map(|s| std::iter::repeat_n(s % 2, len)).collect()
}

#[test]
fn duration_stats_count_complete_segments() {
    // complete segments: class 0 lasts 10, class 1 lasts 30; the cut first and last
    // segments (4 and 2 steps) must not count
    let mut s = vec![1; 4];
    for _ in 0..6 {
        s.extend(std::iter::repeat_n(0, 10));
        s.extend(std::iter::repeat_n(1, 30));
    }
    s.extend(std::iter::repeat_n(0, 2));
    let hmm = LabelStats::count(std::slice::from_ref(&s), 3);
    let du = DurationStats::count(&[s], 3, 200, &hmm);
    assert_eq!(du.max(), 200);
    du.check(3).expect("valid");
    let mode = |r: &[f32]| r.iter().enumerate().fold(0, |b, (i, &p)| if p > r[b] { i } else { b }) + 1;
    assert_eq!(mode(&du.pmf[0]), 10);
    assert_eq!(mode(&du.pmf[1]), 30);
    assert!(du.pmf[0][1] < 0.01 * du.pmf[0][9], "a cut 2-step segment must not count");
    // class 2 never occurs: the geometric distribution of its (smoothed) self-transition
    assert!(du.pmf[2].windows(2).take(198).all(|w| w[1] <= w[0]));
    // malformed stats are rejected
    assert!(du.check(2).is_err());
    let mut bad = du.clone();
    bad.pmf[1][0] += 0.5;
    assert!(bad.check(3).is_err());
    bad.pmf[1][0] = f32::NAN;
    assert!(bad.check(3).is_err());
    bad.pmf[1] = vec![1.0];
    assert!(bad.check(3).is_err());
}

#[test]
fn hsmm_keeps_segments_the_hmm_breaks_up() {
    // truth: segments of 20 steps; the posteriors point strongly the wrong way for 3 steps
    // in the middle of every segment. The HMM's geometric durations make two short extra
    // segments cheap; the learnt durations (all 20) make them very unlikely.
    let truth = alternating(20, 12);
    let hmm = LabelStats::count(std::slice::from_ref(&truth), 2);
    let du = DurationStats::count(std::slice::from_ref(&truth), 2, 200, &hmm);
    let probs: Vec<Vec<f32>> = truth
        .iter()
        .enumerate()
        .map(|(t, &c)| {
            // the true class at 0.85, or during the excursion the other class at 0.95
            let p0 = match ((9..12).contains(&(t % 20)), c == 0) {
                (false, true) => 0.85,
                (false, false) => 0.15,
                (true, true) => 0.05,
                (true, false) => 0.95,
            };
            vec![p0, 1.0 - p0]
        })
        .collect();
    let plain = hmm.viterbi(&probs, 1.0);
    assert_ne!(plain, truth, "the HMM should break the segments up");
    assert_eq!(du.decode(&hmm, &probs, 1.0), truth);
    // a genuinely long segment is not cut into 20-step pieces: the tail state continues it
    let long: Vec<Vec<f32>> = vec![vec![0.9, 0.1]; 500];
    assert!(du.decode(&hmm, &long, 1.0).iter().all(|&c| c == 0));
    assert!(du.decode(&hmm, &[], 1.0).is_empty());
}

#[test]
fn hsmm_with_one_duration_state_is_the_hmm() {
    // max 1: every step is the tail state, which loops with the self-transition and leaves
    // with the others, so the chain is exactly the HMM
    let hmm = LabelStats {
        trans: vec![vec![0.8, 0.15, 0.05], vec![0.1, 0.7, 0.2], vec![0.3, 0.1, 0.6]],
        prior: vec![0.5, 0.3, 0.2],
    };
    let du = DurationStats { pmf: vec![vec![1.0]; 3] };
    let mut rng = Rng::seeded(3);
    let probs: Vec<Vec<f32>> = (0..300)
        .map(|_| {
            let v: Vec<f32> = (0..3).map(|_| 0.05 + rng.uniform_f32()).collect();
            let z: f32 = v.iter().sum();
            v.iter().map(|x| x / z).collect()
        })
        .collect();
    assert_eq!(du.decode(&hmm, &probs, 1.0), hmm.viterbi(&probs, 1.0));
}

/// Rewrites a safetensors model file: tensors in `drop` left out, `set` tensors added or
/// replaced, `edit` applied to the configuration JSON.
fn rewrite_model(
    src: &std::path::Path,
    dst: &std::path::Path,
    drop: &[&str],
    set: &[(&str, Vec<usize>, Vec<f32>)],
    edit: impl Fn(&mut serde_json::Value),
) {
    let bytes = std::fs::read(src).expect("read");
    let st = safetensors::SafeTensors::deserialize(&bytes).expect("safetensors");
    let (_, md) = safetensors::SafeTensors::read_metadata(&bytes).expect("metadata");
    let mut md = md.metadata().clone().expect("has metadata");
    let mut meta: serde_json::Value = serde_json::from_str(&md["ggflow_phases"]).expect("json");
    edit(&mut meta);
    md.insert("ggflow_phases".into(), meta.to_string());
    let mut blobs: Vec<(String, Vec<usize>, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .filter(|(k, _)| !drop.contains(&k.as_str()) && !set.iter().any(|s| s.0 == k))
        .map(|(k, v)| (k, v.shape().to_vec(), v.data().to_vec()))
        .collect();
    for (k, shape, v) in set {
        blobs.push((k.to_string(), shape.clone(), v.iter().flat_map(|x| x.to_le_bytes()).collect()));
    }
    let views: Vec<(String, safetensors::tensor::TensorView)> = blobs
        .iter()
        .map(|(k, s, b)| {
            let v = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, s.clone(), b);
            (k.clone(), v.expect("view"))
        })
        .collect();
    safetensors::serialize_to_file(views, Some(md), dst).expect("write");
}

#[test]
fn hsmm_model_file_round_trip_and_old_files() {
    let train_set = vec![synthetic(8, 30.0)];
    let test = synthetic(9, 15.0);
    let mut cfg = tiny(Task::FourClass);
    cfg.epochs = 1;
    let model = train(&train_set, &cfg).expect("train");
    let du = model.duration_stats().expect("durations").clone();
    du.check(4).expect("valid");
    assert_eq!(du.max(), DurationStats::max_steps(cfg.fps));
    let (dir, path) = saved_in_temp(&model, "hsmm", "m");
    let back = PhaseModel::load(&path).expect("load");
    assert_eq!(back.duration_stats(), Some(&du));

    // HSMM decoding through the configuration, after a round trip
    let set_decode = |d: &'static str| move |v: &mut serde_json::Value| v["config"]["decode"] = d.into();
    let hsmm_path = dir.join("hsmm.safetensors");
    rewrite_model(&path, &hsmm_path, &[], &[], set_decode("hsmm"));
    let hs = PhaseModel::load(&hsmm_path).expect("load hsmm");
    assert_eq!(hs.config().decode, Decode::Hsmm);
    let (probs, at) = hs.step_proba(&test.seq).expect("p");
    let want = du.decode(model.label_stats().expect("stats"), &probs, 1.0);
    let got = hs.predict_indices(&test.seq).expect("predict");
    assert_eq!(got, at.iter().map(|&i| want[i]).collect::<Vec<_>>());

    // a file written before the durations were stored loads and decodes as before
    let old = dir.join("old.safetensors");
    rewrite_model(&path, &old, &["hsmm.dur"], &[], |_| {});
    let o = PhaseModel::load(&old).expect("old file loads");
    assert!(o.duration_stats().is_none());
    assert_eq!(o.config().decode, Decode::Viterbi);
    assert_eq!(o.predict(&test.seq).expect("p"), model.predict(&test.seq).expect("p"));
    // ... but cannot be decoded by HSMM
    let old_hsmm = dir.join("old-hsmm.safetensors");
    rewrite_model(&path, &old_hsmm, &["hsmm.dur"], &[], set_decode("hsmm"));
    assert!(matches!(PhaseModel::load(&old_hsmm), Err(PhasesError::ModelFile { .. })));

    // malformed or inconsistent duration tables are typed errors
    let d = du.max();
    let mut unnormalised: Vec<f32> = du.pmf.iter().flatten().copied().collect();
    unnormalised[0] += 0.5;
    let mut nan = unnormalised.clone();
    nan[0] = f32::NAN;
    let bad: Vec<(&str, Vec<usize>, Vec<f32>)> = vec![
        ("hsmm.dur", vec![3, d], vec![1.0 / d as f32; 3 * d]),
        ("hsmm.dur", vec![4 * d], vec![0.25 / d as f32; 4 * d]),
        ("hsmm.dur", vec![4, 0], vec![]),
        ("hsmm.dur", vec![4, d], unnormalised),
        ("hsmm.dur", vec![4, d], nan),
        ("hmm.prior", vec![4], vec![0.5, 0.5, 0.5, 0.5]),
    ];
    for (k, shape, v) in bad {
        let p = dir.join("bad.safetensors");
        rewrite_model(&path, &p, &[], &[(k, shape.clone(), v)], |_| {});
        assert!(matches!(PhaseModel::load(&p), Err(PhasesError::ModelFile { .. })), "{k} {shape:?} accepted");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

// ------------------------------------------------------------------ per-user standardisation

#[test]
fn grouped_standardisation() {
    let takes = vec![synthetic(10, 12.0), synthetic(11, 12.0)];
    let mut cfg = tiny(Task::Stroke);
    cfg.epochs = 1;
    // one group per take is the per-take standardisation of `train`
    let per_take = train(&takes, &cfg).expect("train");
    let same = train_grouped(&takes, &[0, 1], &cfg).expect("train");
    let test = synthetic(12, 8.0);
    assert_eq!(same.predict_proba(&test.seq).expect("p"), per_take.predict_proba(&test.seq).expect("p"));
    // a group of one take is that take standardised on its own
    let one = PhaseModel::predict_ensemble_grouped(std::slice::from_ref(&per_take), std::slice::from_ref(&test.seq))
        .expect("grouped");
    assert_eq!(one, vec![per_take.predict_indices(&test.seq).expect("p")]);
    // standardising the two takes together changes the model
    let user = train_grouped(&takes, &[0, 0], &cfg).expect("train");
    assert_ne!(user.predict_proba(&test.seq).expect("p"), per_take.predict_proba(&test.seq).expect("p"));
    // a takes' group: one label sequence per take, of its length
    let mut quiet = synthetic(13, 8.0);
    quiet.seq.positions.iter_mut().for_each(|p| p.iter_mut().for_each(|x| *x *= 0.2));
    let seqs = vec![test.seq.clone(), quiet.seq.clone()];
    let both = PhaseModel::predict_ensemble_grouped(std::slice::from_ref(&user), &seqs).expect("grouped");
    assert_eq!(both.len(), 2);
    assert!(both.iter().zip(&seqs).all(|(l, s)| l.len() == s.num_frames()));
    // errors: wrong group count, no models, wrong joints
    assert!(matches!(train_grouped(&takes, &[0], &cfg), Err(PhasesError::Invalid(_))));
    assert!(PhaseModel::predict_ensemble_grouped(&[], &seqs).is_err());
    let mut other = test.seq.clone();
    other.joint_names = vec!["x".into(), "y".into()];
    assert!(PhaseModel::predict_ensemble_grouped(std::slice::from_ref(&user), &[other]).is_err());
}

// ------------------------------------------------------------------ test-time tempo, hand swap

#[test]
fn tempo_steps_back_maps_by_time() {
    // the copy played k times as fast has its step j at original time j·k/fps: rows holding
    // that time map back to the original steps' own times i/fps
    let fps = 20.0;
    for k in [0.8f64, 1.2] {
        let m = (100.0 / k).floor() as usize + 1;
        let p: Vec<Vec<f32>> = (0..m).map(|j| vec![(j as f64 * k / fps) as f32, 1.0]).collect();
        let back = crate::model::tempo_steps_back(&p, 100, k);
        assert_eq!(back.len(), 100);
        for (i, r) in back.iter().enumerate() {
            let want = i as f32 / fps as f32;
            assert!((r[0] - want).abs() < 1e-5, "k {k} step {i}: {} vs {want}", r[0]);
            assert!((r[1] - 1.0).abs() < 1e-6);
        }
    }
    assert!(crate::model::tempo_steps_back(&[], 10, 0.8).is_empty());
}

#[test]
fn tta_with_tempo_independent_model_keeps_labels() {
    let train_set = vec![synthetic(14, 20.0)];
    let test = synthetic(15, 12.0);
    let mut cfg = tiny(Task::FourClass);
    cfg.epochs = 1;
    let model = train(&train_set, &cfg).expect("train");
    let (dir, path) = saved_in_temp(&model, "tta", "m");
    // output weights 0: the output is the bias whatever the input, so also at any tempo
    let c = 2 * cfg.hidden;
    let flat = dir.join("flat.safetensors");
    let bias = vec![0.4, -0.3, 0.2, 0.1];
    rewrite_model(&path, &flat, &[], &[("out.w", vec![c, 4], vec![0.0; c * 4]), ("out.b", vec![4], bias)], |_| {});
    let mut m = PhaseModel::load(&flat).expect("load");
    let (p1, at1) = m.step_proba(&test.seq).expect("p");
    let l1 = m.predict_indices(&test.seq).expect("labels");
    assert_eq!(m.prediction_tempos(), vec![1.0]);
    m.set_test_tempo(0.2).expect("set");
    assert_eq!(m.prediction_tempos().len(), 3);
    let (p2, at2) = m.step_proba(&test.seq).expect("p");
    assert_eq!(at1, at2);
    assert_eq!(p1.len(), p2.len());
    for (a, b) in p1.iter().zip(&p2) {
        assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6), "{a:?} {b:?}");
    }
    assert_eq!(m.predict_indices(&test.seq).expect("labels"), l1);
    // ensembles and groups take the setting too
    let two = vec![m.clone(), m.clone()];
    assert_eq!(PhaseModel::predict_ensemble(&two, &test.seq).expect("ens"), l1);
    let g = PhaseModel::predict_ensemble_grouped(&two, std::slice::from_ref(&test.seq)).expect("grouped");
    assert_eq!(g, vec![l1]);

    // a trained model: TTA changes the probabilities, keeps shapes and row sums
    let mut t = model.clone();
    let (q1, _) = t.step_proba(&test.seq).expect("p");
    t.set_test_tempo(0.2).expect("set");
    let (q2, _) = t.step_proba(&test.seq).expect("p");
    assert_eq!(q1.len(), q2.len());
    assert_ne!(q1, q2);
    assert!(q2.iter().all(|r| (r.iter().sum::<f32>() - 1.0).abs() < 1e-4));
    assert_eq!(t.predict(&test.seq).expect("p").len(), test.seq.num_frames());
    // the setting is stored
    let tp = dir.join("tta.safetensors");
    t.save(&tp).expect("save");
    assert_eq!(PhaseModel::load(&tp).expect("load").config().test_tempo, 0.2);
    // out of range: typed errors, in memory and in files
    assert!(matches!(t.set_test_tempo(1.0), Err(PhasesError::Invalid(_))));
    assert!(matches!(t.set_test_tempo(-0.1), Err(PhasesError::Invalid(_))));
    assert!(matches!(t.set_test_tempo(f32::NAN), Err(PhasesError::Invalid(_))));
    let mut bad_cfg = cfg.clone();
    bad_cfg.test_tempo = 1.5;
    assert!(matches!(train(&train_set, &bad_cfg), Err(PhasesError::Invalid(_))));
    for (k, v) in [("test_tempo", serde_json::json!(1.5)), ("test_tempo", serde_json::json!(-0.5))] {
        let bad = dir.join("bad.safetensors");
        rewrite_model(&path, &bad, &[], &[], |m| m["config"][k] = v.clone());
        assert!(matches!(PhaseModel::load(&bad), Err(PhasesError::ModelFile { .. })));
    }
    let bad = dir.join("bad-axis.safetensors");
    rewrite_model(&path, &bad, &[], &[], |m| m["config"]["features"]["lateral_axis"] = 3.into());
    assert!(matches!(PhaseModel::load(&bad), Err(PhasesError::ModelFile { .. })));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `ls` with joints named as two hands and an unpaired joint (the hands' tracks of
/// [`synthetic`], a head that drifts).
fn two_handed(ls: &LabelledSequence) -> LabelledSequence {
    let mut pos = Vec::new();
    for (f, p) in ls.seq.positions.chunks(2).enumerate() {
        pos.extend_from_slice(p);
        pos.push([0.01 * (f as f32 * 0.1).sin(), 0.5, 0.02]);
    }
    let seq = Sequence {
        joint_names: vec!["left_hand".into(), "right_hand".into(), "head".into()],
        positions: pos,
        ..ls.seq.clone()
    };
    LabelledSequence::new(seq, ls.labels.clone()).expect("labelled")
}

/// `seq` with its left/right tracks swapped (joint names kept), the lateral x negated too
/// when `mirror`.
fn swapped(seq: &Sequence, mirror: bool) -> Sequence {
    let mut s = seq.clone();
    for row in s.positions.chunks_mut(3) {
        row.swap(0, 1);
        if mirror {
            row.iter_mut().for_each(|p| p[0] = -p[0]);
        }
    }
    s
}

#[test]
fn hand_invariant_features_ignore_which_hand() {
    let train_set = vec![two_handed(&synthetic(16, 20.0))];
    let test = two_handed(&synthetic(17, 12.0)).seq;
    let mut cfg = tiny(Task::FourClass);
    cfg.epochs = 1;
    cfg.features.speeds = true;
    cfg.features.accelerations = true;
    let plain = train(&train_set, &cfg).expect("train");
    cfg.features.hand_invariant = true;
    let inv = train(&train_set, &cfg).expect("train");
    let p = inv.predict_proba(&test).expect("p");
    // exactly the same when the hands' tracks swap, and for the mirror image
    assert_eq!(inv.predict_proba(&swapped(&test, false)).expect("p"), p);
    assert_eq!(inv.predict_proba(&swapped(&test, true)).expect("p"), p);
    assert_eq!(inv.predict(&swapped(&test, true)).expect("p"), inv.predict(&test).expect("p"));
    // training on the swapped take gives the same model
    let sw = LabelledSequence::new(swapped(&train_set[0].seq, false), train_set[0].labels.clone()).expect("labelled");
    let inv_sw = train(&[sw], &cfg).expect("train");
    assert_eq!(inv_sw.predict_proba(&test).expect("p"), p);
    // ... which the per-hand features are not
    assert_ne!(plain.predict_proba(&swapped(&test, false)).expect("p"), plain.predict_proba(&test).expect("p"));
    // the setting is stored; without pairs (other joint names) only the lateral coordinates
    // become absolute values: nothing changes where they are never negative (z here)
    let (dir, path) = saved_in_temp(&inv, "hand", "inv");
    let back = PhaseModel::load(&path).expect("load");
    assert!(back.config().features.hand_invariant);
    assert_eq!(back.predict_proba(&test).expect("p"), p);
    let unpaired = vec![synthetic(16, 20.0)];
    let mut c2 = tiny(Task::FourClass);
    c2.epochs = 1;
    let a = train(&unpaired, &c2).expect("train");
    c2.features.hand_invariant = true;
    c2.features.lateral_axis = 2;
    let b = train(&unpaired, &c2).expect("train");
    let t = synthetic(17, 12.0).seq;
    assert_eq!(a.predict_proba(&t).expect("p"), b.predict_proba(&t).expect("p"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn old_files_without_tta_and_hand_fields_load_as_before() {
    // configuration JSON of files written before the fields existed
    let mut v = serde_json::to_value(TrainConfig::default()).expect("json");
    let o = v.as_object_mut().expect("object");
    o.remove("test_tempo");
    let f = o.get_mut("features").and_then(|f| f.as_object_mut()).expect("features");
    f.remove("hand_invariant");
    f.remove("lateral_axis");
    let c: TrainConfig = serde_json::from_value(v).expect("config");
    assert_eq!(c.test_tempo, 0.0);
    assert!(!c.features.hand_invariant);
    assert_eq!(c.features.lateral_axis, 0);
    // a model file without them loads and predicts as the file it was made from
    let train_set = vec![synthetic(18, 20.0)];
    let test = synthetic(19, 10.0);
    let mut cfg = tiny(Task::Stroke);
    cfg.epochs = 1;
    let model = train(&train_set, &cfg).expect("train");
    let (dir, path) = saved_in_temp(&model, "oldtta", "m");
    let old = dir.join("old.safetensors");
    rewrite_model(&path, &old, &[], &[], |m| {
        let c = m["config"].as_object_mut().expect("config");
        c.remove("test_tempo");
        let f = c.get_mut("features").and_then(|f| f.as_object_mut()).expect("features");
        f.remove("hand_invariant");
        f.remove("lateral_axis");
    });
    let o = PhaseModel::load(&old).expect("old file loads");
    assert_eq!(o.config(), model.config());
    assert_eq!(o.prediction_tempos(), vec![1.0]);
    assert_eq!(o.predict_proba(&test.seq).expect("p"), model.predict_proba(&test.seq).expect("p"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ensemble_file_round_trip_and_plain_files() {
    let train_set = vec![synthetic(11, 30.0)];
    let test = synthetic(12, 15.0);
    let mut cfg = tiny(Task::FourClass);
    cfg.epochs = 2;
    let ens = train_ensemble(&train_set, &cfg, 2).expect("train");
    assert_eq!(ens.members().len(), 2);
    assert_eq!(ens.members()[1].config().seed, cfg.seed + ensemble::SEED_STEP);
    // the members differ (different seeds), and the ensemble is their averaged decoding
    let (p0, p1) =
        (ens.members()[0].predict_proba(&test.seq).expect("p"), ens.members()[1].predict_proba(&test.seq).expect("p"));
    assert_ne!(p0, p1);
    let labels = ens.predict_indices(&test.seq).expect("predict");
    assert_eq!(labels, PhaseModel::predict_ensemble(ens.members(), &test.seq).expect("predict"));

    let (dir, plain) = saved_in_temp(&ens.members()[0], "ensemble", "one");
    let path = dir.join("two.safetensors");
    ens.save(&path).expect("save");
    let back = PhaseEnsemble::load(&path).expect("load");
    assert_eq!(back.members().len(), 2);
    for (a, b) in back.members().iter().zip(ens.members()) {
        assert_eq!(a.config(), b.config());
        assert_eq!(a.predict_proba(&test.seq).expect("p"), b.predict_proba(&test.seq).expect("p"));
    }
    assert_eq!(back.predict(&test.seq).expect("p"), ens.predict(&test.seq).expect("p"));
    // nothing but the file itself is left in the directory (the write is atomic)
    let names: Vec<String> = std::fs::read_dir(&dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");

    // a plain model file reads as an ensemble of one; an ensemble of one is written as one
    let one = PhaseEnsemble::load(&plain).expect("load plain");
    assert_eq!(one.members().len(), 1);
    assert_eq!(one.predict(&test.seq).expect("p"), ens.members()[0].predict(&test.seq).expect("p"));
    let single = dir.join("single.safetensors");
    PhaseEnsemble::new(vec![ens.members()[0].clone()]).expect("one").save(&single).expect("save");
    assert!(PhaseModel::load(&single).is_ok());
    // an ensemble file is not a single model, and says so
    match PhaseModel::load(&path) {
        Err(PhasesError::ModelFile { msg, .. }) => assert!(msg.contains("ensemble"), "{msg}"),
        other => panic!("expected a model-file error, got {other:?}"),
    }
    // a member whose tensors are missing is an error naming the tensor
    let bytes = std::fs::read(&path).expect("read");
    let st = safetensors::SafeTensors::deserialize(&bytes).expect("safetensors");
    let (_, md) = safetensors::SafeTensors::read_metadata(&bytes).expect("metadata");
    let kept: Vec<(String, safetensors::tensor::TensorView)> =
        st.tensors().into_iter().filter(|(k, _)| !k.starts_with("m1.norm.std")).collect();
    let cut = dir.join("cut.safetensors");
    safetensors::serialize_to_file(kept, md.metadata().clone(), &cut).expect("write");
    match PhaseEnsemble::load(&cut) {
        Err(PhasesError::ModelFile { msg, .. }) => assert!(msg.contains("m1.norm.std"), "{msg}"),
        other => panic!("expected a model-file error, got {other:?}"),
    }
    assert!(train_ensemble(&train_set, &cfg, 0).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}
