//! Speech to gesture end to end (issue 5): the offline graph and its one-node variants, the
//! BVH and timeline they write, the seam speed limit, and the objective evaluation.

use std::path::{Path, PathBuf};
use std::process::Command;

use ggflow_motion::skeleton::{detect, SkeletonMap};
use ggflow_motion::Bvh;
use ggflow_test_support::{shared_data, workspace_root, write_wav};

fn ggflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
    c.current_dir(workspace_root());
    c
}

fn fixture() -> PathBuf {
    workspace_root().join("tests/fixtures/arctic_a0007.wav")
}

fn run_graph(graph: &str, input: &Path, output: &Path, args: &[&str]) {
    let out = ggflow().args(["run", "-q", graph, "-i"]).arg(input).arg("-o").arg(output).args(args).output().unwrap();
    assert!(out.status.success(), "{graph} on {}: {}", input.display(), String::from_utf8_lossy(&out.stderr));
}

fn timeline(bvh: &Path) -> serde_json::Value {
    let path = bvh.with_file_name(format!("{}.timeline.json", bvh.file_stem().unwrap().to_string_lossy()));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn audio_seconds(wav: &Path) -> f64 {
    ggflow_audio::WavReader::open(wav).unwrap().info().duration
}

/// The BVH is complete, as long as the audio at 30 fps, on the library's skeleton, and its
/// timeline lists placed strokes in order with their parameters.
fn check_output(bvh_path: &Path, wav: &Path) -> Bvh {
    let bvh = Bvh::read(bvh_path).unwrap();
    assert!((bvh.fps() - 30.0).abs() < 1e-3);
    let frames = (audio_seconds(wav) * 30.0).ceil() as usize;
    assert_eq!(bvh.num_frames, frames, "{}", bvh_path.display());
    assert!(bvh.motion.iter().all(|v| v.is_finite()));
    let t = timeline(bvh_path);
    assert_eq!(t["format"], "ggflow-timeline");
    let gestures = t["gestures"].as_array().unwrap();
    let mut last = -1.0;
    for g in gestures {
        let (start, end) = (g["start_s"].as_f64().unwrap(), g["end_s"].as_f64().unwrap());
        assert!(start >= last && end > start && end <= frames as f64 / 30.0 + 1e-6, "{g}");
        last = start;
        assert!(g["stroke_id"].is_u64() && g["take"].is_string());
        for key in ["velocity", "path_length", "arm_swivel", "hand_opening"] {
            assert!(g["matched"]["left"][key].is_number() || g["matched"]["left"][key].is_null(), "{g}");
        }
    }
    bvh
}

#[test]
fn the_offline_graph_turns_speech_into_bvh_and_a_timeline() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a0007.bvh");
    run_graph("graphs/offline.ron", &fixture(), &out, &[]);
    let bvh = check_output(&out, &fixture());
    let maps = SkeletonMap::builtin();
    assert_eq!(detect(&bvh, &maps).unwrap().0.name, "ggflow");
    let t = timeline(&out);
    let gestures = t["gestures"].as_array().unwrap();
    // 4 s of speech at about one gesture per 1.5 s.
    assert!((1..=5).contains(&gestures.len()), "{} gestures", gestures.len());
    for g in gestures {
        assert!(g["predicted"]["left"]["velocity"].is_number(), "{g}");
    }
    // --arg timeline=PATH puts it elsewhere; the same input gives the same output.
    let elsewhere = dir.path().join("events.json");
    let again = dir.path().join("again.bvh");
    run_graph("graphs/offline.ron", &fixture(), &again, &["--arg", &format!("timeline={}", elsewhere.display())]);
    assert!(elsewhere.exists() && !dir.path().join("again.timeline.json").exists());
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap());
}

#[test]
fn no_seam_turns_a_joint_faster_than_the_source_motion() {
    let dir = tempfile::tempdir().unwrap();
    let db = ggflow_matching::database::open("default").unwrap();
    let rig = ggflow_synthesis::rig::Rig::new(&db, &db.takes()[0].hierarchy).unwrap();
    // Crowded slots (short pauses) and sparse ones: the fixture, and the librivox clips.
    let mut inputs = vec![fixture()];
    for entry in std::fs::read_dir(workspace_root().join("tests/fixtures")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "wav") && !inputs.contains(&p) {
            inputs.push(p);
        }
    }
    for (k, wav) in inputs.iter().enumerate() {
        for graph in ["graphs/offline.ron", "graphs/baseline-random.ron"] {
            let out = dir.path().join(format!("{k}.bvh"));
            run_graph(graph, wav, &out, &[]);
            let bvh = Bvh::read(&out).unwrap();
            let speeds = ggflow_synthesis::plan::joint_speeds(&rig, &bvh.motion, bvh.fps());
            for (j, (&speed, &limit)) in speeds.iter().zip(&rig.limits).enumerate() {
                assert!(
                    speed <= limit * 1.001 + 1e-6,
                    "{graph} on {}: joint {} turns at {speed:.1}°/s, the source at most {limit:.1}°/s",
                    wav.display(),
                    bvh.joints[j].name
                );
            }
        }
    }
}

#[test]
fn the_baselines_and_the_ground_truth_timing_graph_run() {
    let dir = tempfile::tempdir().unwrap();
    let offline = dir.path().join("offline.bvh");
    run_graph("graphs/offline.ron", &fixture(), &offline, &[]);
    for graph in ["baseline-random", "baseline-unmatched"] {
        let out = dir.path().join(format!("{graph}.bvh"));
        run_graph(&format!("graphs/{graph}.ron"), &fixture(), &out, &[]);
        check_output(&out, &fixture());
        for g in timeline(&out)["gestures"].as_array().unwrap() {
            assert!(g["predicted"].is_null(), "{graph} is parameter-agnostic: {g}");
        }
    }
    // Ground-truth timing from a reference take: the generated motion itself, re-segmented.
    let out = dir.path().join("gt.bvh");
    run_graph(
        "graphs/groundtruth-timing.ron",
        &fixture(),
        &out,
        &["--arg", &format!("reference={}", offline.display())],
    );
    check_output(&out, &fixture());
    // And from a label file.
    let labels = dir.path().join("labels.csv");
    std::fs::write(&labels, "start,end,label\n0.5,1.1,stroke\n2.0,2.6,stroke\n").unwrap();
    let out = dir.path().join("labels.bvh");
    run_graph(
        "graphs/groundtruth-timing.ron",
        &fixture(),
        &out,
        &["--arg", &format!("reference={}", labels.display())],
    );
    check_output(&out, &fixture());
    let starts: Vec<f64> = timeline(&out)["gestures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["slot"]["anchor_s"].as_f64().unwrap())
        .collect();
    assert_eq!(starts.len(), 2);
    assert!(
        (starts[0] - (0.5 + 0.55 * 0.6)).abs() < 1e-6 && (starts[1] - (2.0 + 0.55 * 0.6)).abs() < 1e-6,
        "{starts:?}"
    );
}

#[test]
fn a_missing_database_or_reference_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = ggflow()
        .args(["run", "-q", "graphs/offline.ron", "-i"])
        .arg(fixture())
        .arg("-o")
        .arg(dir.path().join("x.bvh"))
        .args(["--arg", "db=/no/such.safetensors"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/no/such.safetensors"), "{err}");
    assert!(!dir.path().join("x.bvh").exists());
}

#[test]
fn the_offline_graph_runs_on_every_wav_in_the_data() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut wavs = Vec::new();
    for sub in ["speech/arctic", "speech/librivox", "speech/alsa", "speech/beat-scott", "paired/zeggs-067"] {
        for entry in std::fs::read_dir(data.join(sub)).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "wav") {
                wavs.push(p);
            }
        }
    }
    assert!(wavs.len() >= 12, "{wavs:?}");
    for (k, wav) in wavs.iter().enumerate() {
        let out = dir.path().join(format!("{k}.bvh"));
        run_graph("graphs/offline.ron", wav, &out, &[]);
        check_output(&out, wav);
    }
}

fn eval(generated: &Path, reference: &Path, audio: &Path) -> serde_json::Value {
    let out = ggflow()
        .arg("eval")
        .arg(generated)
        .arg("--reference")
        .arg(reference)
        .arg("--audio")
        .arg(audio)
        .arg("--json")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn on_the_zeroeggs_take_the_system_beats_random_on_beat_alignment_and_is_not_damped() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let take = data.join("paired/zeggs-067");
    let (wav, reference) = (take.join("067_Speech_2_x_1_0.wav"), take.join("067_Speech_2_x_1_0.bvh"));
    let dir = tempfile::tempdir().unwrap();
    // The embedded library: built from other material than the take.
    let full = dir.path().join("full.bvh");
    run_graph("graphs/offline.ron", &wav, &full, &[]);
    let random = dir.path().join("random.bvh");
    run_graph("graphs/baseline-random.ron", &wav, &random, &[]);
    let (f, r) = (eval(&full, &reference, &wav), eval(&random, &reference, &wav));
    for key in ["velocity_median", "reference_velocity_median", "velocity_hellinger", "gesture_rate", "beat_alignment"]
    {
        assert!(f[key].is_number(), "{key}: {f}");
    }
    let (fb, rb) = (f["beat_alignment"].as_f64().unwrap(), r["beat_alignment"].as_f64().unwrap());
    eprintln!(
        "beat alignment: full {fb:.3}, random {rb:.3}; velocity median {} vs real {}",
        f["velocity_median"], f["reference_velocity_median"]
    );
    assert!(fb > rb + 0.1, "full {fb:.3} vs random {rb:.3}");
    // And the timing's share: how far each stands above its own chance level (the same motion
    // shifted in time).
    let chance = |r: &serde_json::Value| r["beat_alignment_chance"].as_f64().unwrap();
    assert!(
        fb - chance(&f) > rb - chance(&r) + 0.05,
        "above chance: full {:.3} vs random {:.3}",
        fb - chance(&f),
        rb - chance(&r)
    );
    // Not damped: the median wrist velocity within ±30 % of the real take's.
    let (v, real) = (f["velocity_median"].as_f64().unwrap(), f["reference_velocity_median"].as_f64().unwrap());
    assert!((v / real - 1.0).abs() <= 0.3, "velocity median {v:.3} m/s vs the real take's {real:.3} m/s");
}

#[test]
fn on_the_zeroeggs_take_the_arms_never_freeze_and_beat_like_the_real_take() {
    let Some(data) = shared_data(&["paired/zeggs-067", "motion/genea2023"]) else { return };
    let take = data.join("paired/zeggs-067");
    let (wav, reference) = (take.join("067_Speech_2_x_1_0.wav"), take.join("067_Speech_2_x_1_0.bvh"));
    let dir = tempfile::tempdir().unwrap();
    // A database that does not contain the take: the GENEA 2023 sample (real mocap).
    let genea = dir.path().join("genea.safetensors");
    let out = ggflow().args(["db", "build"]).arg(data.join("motion/genea2023")).arg("-o").arg(&genea).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The motion with the idle layer and the accents set (0 or 1 each): the whole `eval --json`.
    let run = |db: &str, idle: &str, accents: &str| {
        let bvh = dir.path().join(format!("{}-{idle}-{accents}.bvh", db.len()));
        let args =
            ["--arg", &format!("db={db}"), "--arg", &format!("idle={idle}"), "--arg", &format!("accents={accents}")];
        run_graph("graphs/offline.ron", &wav, &bvh, &args);
        eval(&bvh, &reference, &wav)
    };
    for db in ["default", genea.to_str().unwrap()] {
        let (before, idle, after) = (run(db, "0", "0"), run(db, "1", "0"), run(db, "1", "1"));
        let (real, arms) = (&after["reference_arms"], |r: &serde_json::Value| r["arms"].clone());
        let (before, idle_only, after_arms) = (arms(&before), arms(&idle), arms(&after));
        let frozen = |g: &serde_json::Value| g["frozen_share"].as_f64().unwrap();
        let beats = |g: &serde_json::Value| g["beat_rate"].as_f64().unwrap();
        eprintln!(
            "{db}: arms frozen {:.3} without the idle layer, {:.3} with; beats {:.3} idle only, {:.3} with accents",
            frozen(&before),
            frozen(&after_arms),
            beats(&idle_only),
            beats(&after_arms)
        );
        assert!(frozen(&before) > 0.1, "without the idle layer the arms freeze between strokes");
        assert!(
            frozen(&after_arms) <= 0.03,
            "{db}: arms frozen {:.3} of the frames (real take {:.3})",
            frozen(&after_arms),
            frozen(real)
        );
        // The accents beat on syllables: more kinematic beats, and nearer the speech onsets, with
        // the procedural library. (With the GENEA database few fit: its strokes' carried edges
        // leave the holds little room, and its seams already beat.)
        if db == "default" {
            assert!(beats(&after_arms) > beats(&idle_only) + 0.02, "{db}: {after_arms} against {idle_only}");
            assert!(after_arms["bc"].as_f64().unwrap() > idle_only["bc"].as_f64().unwrap(), "{db}: BC");
        }
        // Issue 19's targets, every one with both databases: kinematic beat rate, mean speed,
        // acceleration and jerk of the arms within ±30 % of the real take's; Beat Consistency
        // above chance at least the real take's margin; the wrist velocity median within ±30 %
        // and beat alignment above the random baseline's, which still hold.
        let (rate, real_rate) = (beats(&after_arms), beats(real));
        assert!(
            (rate / real_rate - 1.0).abs() <= 0.3,
            "{db}: {rate:.3} beats per joint per second against {real_rate:.3}"
        );
        for key in ["mean_speed", "mean_acceleration", "mean_jerk"] {
            let (g, r) = (after_arms[key].as_f64().unwrap(), real[key].as_f64().unwrap());
            assert!((g / r - 1.0).abs() <= 0.3, "{db}: {key}: {g:.3} against the real take's {r:.3}");
        }
        let (margin, real_margin) =
            (after_arms["bc_above_chance"].as_f64().unwrap(), real["bc_above_chance"].as_f64().unwrap());
        assert!(margin >= real_margin, "{db}: BC {margin:.3} above chance against the real take's {real_margin:.3}");
        let (v, r) = (after["velocity_median"].as_f64().unwrap(), after["reference_velocity_median"].as_f64().unwrap());
        assert!((v / r - 1.0).abs() <= 0.3, "{db}: wrist velocity median {v:.3} against {r:.3}");
        let random = dir.path().join(format!("random-{}.bvh", db.len()));
        run_graph("graphs/baseline-random.ron", &wav, &random, &["--arg", &format!("db={db}")]);
        let (fb, rb) = (
            after["beat_alignment"].as_f64().unwrap(),
            eval(&random, &reference, &wav)["beat_alignment"].as_f64().unwrap(),
        );
        assert!(fb > rb, "{db}: beat alignment {fb:.3} against the random baseline's {rb:.3}");
    }
}

#[test]
fn a_batch_run_over_a_folder_writes_the_same_files_as_single_runs() {
    let dir = tempfile::tempdir().unwrap();
    let batch = dir.path().join("batch");
    let out = ggflow()
        .args(["run", "graphs/offline.ron", "--workers", "2", "-i"])
        .arg(workspace_root().join("tests/fixtures"))
        .arg("-o")
        .arg(&batch)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for stem in ["arctic_a0007", "librivox_0870"] {
        let alone = dir.path().join(format!("{stem}.bvh"));
        run_graph("graphs/offline.ron", &workspace_root().join(format!("tests/fixtures/{stem}.wav")), &alone, &[]);
        assert_eq!(std::fs::read(&alone).unwrap(), std::fs::read(batch.join(format!("{stem}.bvh"))).unwrap(), "{stem}");
        assert!(batch.join(format!("{stem}.timeline.json")).exists());
    }
}

#[test]
fn train_then_run_the_learned_graph_on_the_paired_take() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let take = data.join("paired/zeggs-067");
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("zeggs.safetensors");
    let out =
        ggflow().args(["db", "build"]).arg(take.join("067_Speech_2_x_1_0.bvh")).arg("-o").arg(&db).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let model = dir.path().join("predictor.safetensors");
    let out = ggflow()
        .arg("train")
        .arg(&take)
        .arg("--db")
        .arg(&db)
        .arg("-o")
        .arg(&model)
        .args(["--epochs", "3", "--heldout", "0.2", "--batch", "8", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let params = report["params"].as_array().unwrap();
    assert_eq!(params.len(), 12);
    assert!(params.iter().all(|p| p["random_mae"].is_number()), "{report}");
    let bvh = dir.path().join("learned.bvh");
    let wav = take.join("067_Speech_2_x_1_0.wav");
    run_graph(
        "graphs/learned.ron",
        &wav,
        &bvh,
        &["--arg", &format!("model={}", model.display()), "--arg", &format!("db={}", db.display())],
    );
    check_output(&bvh, &wav);
    // Without a corpus, the WAV recorded beside the take's BVH at build time.
    let out = ggflow()
        .arg("train")
        .arg("--db")
        .arg(&db)
        .arg("-o")
        .arg(dir.path().join("m1"))
        .args(["--epochs", "1", "--heldout", "0.2"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Takes without speech are a clear error that names them.
    let silent = dir.path().join("genea.safetensors");
    let out = ggflow()
        .args(["db", "build"])
        .arg(data.join("motion/genea2023/sample1.bvh"))
        .arg("-o")
        .arg(&silent)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ggflow()
        .arg("train")
        .arg(workspace_root().join("tests/fixtures"))
        .arg("--db")
        .arg(&silent)
        .arg("-o")
        .arg(dir.path().join("m2"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("sample1"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn the_style_scale_picks_larger_faster_strokes() {
    let dir = tempfile::tempdir().unwrap();
    let mean_matched = |scale: &str| {
        let mut sum = 0.0;
        let mut n = 0;
        for stem in ["arctic_a0007", "librivox_0870"] {
            let out = dir.path().join(format!("{stem}-{scale}.bvh"));
            run_graph(
                "graphs/offline.ron",
                &workspace_root().join(format!("tests/fixtures/{stem}.wav")),
                &out,
                &["--arg", &format!("scale={scale}")],
            );
            for g in timeline(&out)["gestures"].as_array().unwrap() {
                for hand in ["left", "right"] {
                    for key in ["velocity", "path_length"] {
                        sum += g["matched"][hand][key].as_f64().unwrap();
                        n += 1;
                    }
                }
            }
        }
        sum / n as f64
    };
    let (calm, lively) = (mean_matched("0.4"), mean_matched("1.8"));
    assert!(lively > calm + 0.15, "matched velocity and path length: {calm:.3} at scale 0.4, {lively:.3} at 1.8");
}

#[test]
fn silence_gives_a_resting_body_and_an_empty_timeline() {
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("silence.wav");
    write_wav(&wav, 16000, 1, &[0i16; 16000 * 2]);
    // Without the idle layer and accents every frame is the rest pose.
    let still = dir.path().join("still.bvh");
    run_graph("graphs/offline.ron", &wav, &still, &["--arg", "idle=0", "--arg", "accents=0"]);
    let rest = check_output(&still, &wav);
    assert!(timeline(&still)["gestures"].as_array().unwrap().is_empty());
    let nc = rest.num_channels;
    assert!(rest.motion.chunks_exact(nc).all(|f| f == &rest.motion[..nc]));
    // With it (the default) the body breathes and sways around the rest pose, within bounds:
    // the root within 1.5 cm and 1°, every other channel within 8°, and no two frames alike.
    let out = dir.path().join("silence.bvh");
    run_graph("graphs/offline.ron", &wav, &out, &[]);
    let bvh = check_output(&out, &wav);
    assert!(timeline(&out)["gestures"].as_array().unwrap().is_empty());
    let pose = &rest.motion[..nc];
    for frame in bvh.motion.chunks_exact(nc) {
        for (c, (&v, &r)) in frame.iter().zip(pose).enumerate() {
            let bound = if c < 3 {
                1.5
            } else if c < 6 {
                1.0
            } else {
                8.0
            };
            assert!((v - r).abs() <= bound, "channel {c}: {v} against the rest pose's {r}");
        }
    }
    assert!(bvh.motion.chunks_exact(nc).zip(bvh.motion.chunks_exact(nc).skip(1)).all(|(a, b)| a != b), "never still");
}
