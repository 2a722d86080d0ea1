//! The engine end to end: graph validation, the two executors, determinism, failures, Ctrl-C.

use std::path::Path;
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use ggflow_core::{resolve, ArgValues, GraphFile};
use ggflow_test_support::{pcm16, shared_data, workspace_root};

fn ggflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
    c.current_dir(workspace_root());
    c
}

fn write_wav(path: &Path, seconds: f32, rate: u32, f0: f32) {
    let n = (seconds * rate as f32) as usize;
    let samples: Vec<i16> = (0..n)
        .map(|i| {
            let t = i as f32 / rate as f32;
            let envelope = 0.5 + 0.5 * (2.0 * std::f32::consts::PI * 1.5 * t).sin();
            pcm16(envelope * (2.0 * std::f32::consts::PI * f0 * t).sin() * 0.6)
        })
        .collect();
    ggflow_test_support::write_wav(path, rate, 1, &samples);
}

#[test]
fn every_graph_in_graphs_validates() {
    let mut count = 0;
    for entry in std::fs::read_dir(workspace_root().join("graphs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "ron") {
            let out = ggflow().arg("validate").arg(&path).output().unwrap();
            assert!(out.status.success(), "{}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
            count += 1;
        }
    }
    assert!(count >= 1);
}

#[test]
fn a_broken_graph_reports_every_error_with_its_position() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.ron");
    std::fs::write(
        &path,
        r#"Graph(
    args: { "input": () },
    nodes: [
        Node(id: "wav", kind: "wav_source", params: (path: "$input")),
        Node(id: "frames", kind: "framr"),
        Node(id: "a", kind: "rms_energy"),
        Node(id: "b", kind: "framer", params: (window_ms: -3.0)),
        Node(id: "csv", kind: "csv_sink", params: (path: "x.csv")),
    ],
    edges: [
        "wav.audio -> csv.features",
        "a.features -> b.audio",
    ],
)"#,
    )
    .unwrap();
    let out = ggflow().arg("validate").arg(&path).arg("--json").output().unwrap();
    assert!(!out.status.success());
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["ok"], false);
    let errors = json["errors"].as_array().unwrap();
    let find = |needle: &str| {
        errors
            .iter()
            .find(|e| e["message"].as_str().unwrap().contains(needle))
            .unwrap_or_else(|| panic!("no error containing {needle:?} in {errors:#?}"))
    };
    let unknown = find("unknown node kind `framr`");
    assert!(unknown["message"].as_str().unwrap().contains("did you mean `framer`"));
    assert_eq!(
        (unknown["line"].as_u64(), unknown["column"].as_u64(), unknown["node"].as_str()),
        (Some(5), Some(34), Some("frames"))
    );
    let range = find("out of range");
    assert_eq!((range["line"].as_u64(), range["node"].as_str()), (Some(7), Some("b")));
    let mismatch = find("type mismatch");
    assert_eq!((mismatch["line"].as_u64(), mismatch["column"].as_u64()), (Some(11), Some(9)));
    find("required input `frames`");

    // A cycle, reported with the others.
    let cyclic = dir.path().join("cycle.ron");
    std::fs::write(
        &cyclic,
        r#"Graph(
    nodes: [
        Node(id: "x", kind: "frammer"),
        Node(id: "f", kind: "rms_energy"),
        Node(id: "g", kind: "rms_energy"),
        Node(id: "s", kind: "csv_sink", params: (path: "o.csv")),
        Node(id: "w", kind: "wav_source", params: (path: "a.wav")),
    ],
    edges: ["w.audio -> s.features", "f.features -> g.frames", "g.features -> f.frames"],
)"#,
    )
    .unwrap();
    let out = ggflow().arg("validate").arg(&cyclic).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("cycle.ron:3:29: node `x`: unknown node kind `frammer`"), "{stderr}");
    assert!(stderr.contains("type mismatch"), "{stderr}");
    assert!(stderr.contains("the graph has a cycle"), "{stderr}");
    assert!(stderr.contains("5 errors"), "{stderr}");
}

#[test]
fn undeclared_arguments_and_missing_required_ones_are_errors() {
    let out = ggflow().args(["run", "graphs/features.ron", "-o", "/tmp/x.csv"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("argument `input` is required: give -i"));
    let out = ggflow().args(["validate", "graphs/features.ron", "--arg", "colour=red"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("argument `colour` is not declared"));
}

#[test]
fn live_and_batch_outputs_are_byte_identical_with_any_worker_count() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in");
    std::fs::create_dir(&inputs).unwrap();
    for (k, (secs, rate)) in [(1.3f32, 16000u32), (2.05, 44100), (0.7, 8000)].into_iter().enumerate() {
        write_wav(&inputs.join(format!("clip{k}.wav")), secs, rate, 140.0 + 30.0 * k as f32);
    }
    let mut reference = Vec::new();
    for k in 0..3 {
        let out = dir.path().join(format!("live{k}.csv"));
        let status = ggflow()
            .args(["run", "-q", "graphs/features.ron", "-i"])
            .arg(inputs.join(format!("clip{k}.wav")))
            .arg("-o")
            .arg(&out)
            .status()
            .unwrap();
        assert!(status.success());
        reference.push(std::fs::read(&out).unwrap());
    }
    assert!(reference.iter().all(|r| r.len() > 100));
    for workers in ["1", "2", "3"] {
        let out_dir = dir.path().join(format!("batch{workers}"));
        let status = ggflow()
            .args(["run", "graphs/features.ron", "--workers", workers, "-i"])
            .arg(&inputs)
            .arg("-o")
            .arg(&out_dir)
            .status()
            .unwrap();
        assert!(status.success());
        for (k, expected) in reference.iter().enumerate() {
            let got = std::fs::read(out_dir.join(format!("clip{k}.csv"))).unwrap();
            assert!(got == *expected, "clip{k} differs with {workers} workers");
        }
    }
}

#[test]
fn a_bad_file_is_reported_and_the_others_complete() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in");
    std::fs::create_dir(&inputs).unwrap();
    write_wav(&inputs.join("good.wav"), 0.5, 16000, 200.0);
    std::fs::write(inputs.join("bad.wav"), b"ID3\x04\x00\x00\x00\x00\x00\x00 not audio").unwrap();
    std::fs::write(inputs.join("notes.txt"), b"hello").unwrap();
    let out = ggflow()
        .args(["run", "graphs/features.ron", "-w", "2", "-i"])
        .arg(&inputs)
        .arg("-o")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("bad.wav") && stderr.contains("MP3"), "{stderr}");
    assert!(stderr.contains("1 done, 1 failed, 1 skipped"), "{stderr}");
    assert!(dir.path().join("out/good.csv").exists());
    assert!(!dir.path().join("out/bad.csv").exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path().join("out"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != ".ggflow-manifest.json")
        .collect();
    assert_eq!(leftovers.len(), 1, "no temporary files are left: {leftovers:?}");
}

#[test]
fn an_interrupted_live_run_still_writes_a_complete_file() {
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("long.wav");
    write_wav(&wav, 3.0, 16000, 150.0);
    let out = dir.path().join("out.csv");
    let registry = ggflow::registry();
    let graph = GraphFile::load(&workspace_root().join("graphs/energy.ron")).unwrap();
    let given =
        [("input".to_string(), wav.display().to_string()), ("output".to_string(), out.display().to_string())].into();
    let resolved = resolve(&graph, &registry, &ArgValues { given, allow_missing: false }).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let timer = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(600));
        flag.store(true, std::sync::atomic::Ordering::SeqCst);
    });
    let report = ggflow_executors::live::run_live(
        &resolved,
        &ggflow_executors::live::LiveOptions { realtime: true, commit_on_interrupt: true },
        stop,
    )
    .unwrap();
    timer.join().unwrap();
    assert!(report.interrupted);
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows[0], "frameTime,pcm_RMSenergy,pcm_RMSenergy_dB");
    assert!(rows.len() > 20 && rows.len() < 250, "{} rows after ~0.6 s of a 3 s file", rows.len());
    assert!(rows[1..].iter().all(|r| r.split(',').count() == 3), "every row complete");
    assert!(report.media_seconds < 2.0);
}

#[test]
fn features_graph_on_real_speech_and_the_librivox_corpus() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a0007.csv");
    let status = ggflow()
        .args(["run", "-q", "graphs/features.ron", "-i"])
        .arg(data.join("speech/arctic/arctic_a0007.wav"))
        .arg("-o")
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let text = std::fs::read_to_string(&out).unwrap();
    // 4.0 s at a 10 ms step: 396 rows, as openSMILE writes.
    assert_eq!(text.lines().count() - 1, 396);
    assert!(text.starts_with("frameTime,Loudness_sma3,alphaRatio_sma3,"));

    let corpus = data.join("speech/librivox");
    let batch = dir.path().join("batch");
    let status = ggflow()
        .args(["run", "graphs/features.ron", "--workers", "2", "-i"])
        .arg(&corpus)
        .arg("-o")
        .arg(&batch)
        .status()
        .unwrap();
    assert!(status.success());
    let mut n = 0;
    for entry in std::fs::read_dir(&corpus).unwrap() {
        let wav = entry.unwrap().path();
        if wav.extension().is_none_or(|e| e != "wav") {
            continue;
        }
        let stem = wav.file_stem().unwrap().to_string_lossy().into_owned();
        let alone = dir.path().join(format!("{stem}.live.csv"));
        assert!(ggflow()
            .args(["run", "-q", "graphs/features.ron", "-i"])
            .arg(&wav)
            .arg("-o")
            .arg(&alone)
            .status()
            .unwrap()
            .success());
        assert_eq!(std::fs::read(&alone).unwrap(), std::fs::read(batch.join(format!("{stem}.csv"))).unwrap(), "{stem}");
        n += 1;
    }
    assert_eq!(n, 5);
}

#[test]
fn nodes_lists_every_kind_with_ports_params_and_latency() {
    let out = ggflow().args(["nodes", "--json"]).output().unwrap();
    assert!(out.status.success());
    let list: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let framer = list.as_array().unwrap().iter().find(|n| n["kind"] == "framer").unwrap();
    assert_eq!(framer["latency_ms"], 25.0);
    assert_eq!(framer["outputs"][0]["type"], "audio_frames");
    let window = framer["params"].as_array().unwrap().iter().find(|p| p["name"] == "window_ms").unwrap();
    assert_eq!(window["default"], 25.0);
    assert!(window["doc"].as_str().unwrap().contains("milliseconds"));
    let out = ggflow().args(["nodes", "framr"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("did you mean `framer`"));
}

#[test]
fn db_build_add_and_info_on_real_takes() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db.safetensors");
    let out = ggflow().args(["db", "build"]).arg(data.join("motion")).arg("-o").arg(&db).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ggflow()
        .args(["db", "add"])
        .arg(&db)
        .arg(data.join("paired/zeggs-067/067_Speech_2_x_1_0.bvh"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ggflow().args(["db", "info", "--json"]).arg(&db).output().unwrap();
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["takes"], 4);
    for key in ["strokes", "minutes", "strokes_per_minute", "skeletons"] {
        assert!(!info[key].is_null(), "{key}");
    }
    assert_eq!(info["skeletons"]["zeggs"], 1);
    let zeggs = info["per_take"].as_array().unwrap().iter().find(|t| t["skeleton"] == "zeggs").unwrap();
    let rate = zeggs["strokes_per_minute"].as_f64().unwrap();
    assert!((25.0..45.0).contains(&rate), "ZeroEGGS stroke rate {rate}/min");
    for p in ["velocity", "initial_acceleration", "path_length", "major_axis_length", "arm_swivel", "hand_opening"] {
        assert!(info["params"][p]["left"]["mean"].is_number(), "{p}");
    }

    // A corrupted database is a clear error, not a panic.
    let mut bytes = std::fs::read(&db).unwrap();
    let n = bytes.len();
    bytes[n - 10] ^= 0xff;
    let bad = dir.path().join("bad.safetensors");
    std::fs::write(&bad, &bytes).unwrap();
    let out = ggflow().args(["db", "info"]).arg(&bad).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.safetensors"));
}

#[test]
fn db_build_takes_strokes_from_label_files_or_a_phase_model() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("speaker");
    std::fs::create_dir_all(&corpus).unwrap();
    std::fs::copy(data.join("paired/zeggs-067/067_Speech_2_x_1_0.bvh"), corpus.join("take.bvh")).unwrap();
    std::fs::copy(data.join("motion/genea2023/sample1.bvh"), corpus.join("unlabelled.bvh")).unwrap();
    // three strokes, spelled as annotators do; the hold is not one
    std::fs::write(
        corpus.join("take.phases.csv"),
        "start,end,label\n1.0,1.6,Stroke\n1.6,2.0,hold\n3.0,3.5,stroke\n10,11.2,S\n",
    )
    .unwrap();
    let strokes = |db: &Path| -> Vec<(String, u64)> {
        let out = ggflow().args(["db", "info", "--json"]).arg(db).output().unwrap();
        let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        info["per_take"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["name"].as_str().unwrap().to_string(), t["strokes"].as_u64().unwrap()))
            .collect()
    };
    // the take without a label file is reported and the other one built
    let db = dir.path().join("labelled.safetensors");
    let out =
        ggflow().args(["db", "build", "--labels", "--time-warp", "2", "-o"]).arg(&db).arg(&corpus).output().unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("unlabelled.bvh") && stderr.contains("no label file"), "{stderr}");
    assert_eq!(strokes(&db), [("take".to_string(), 3), ("take+warp2".to_string(), 3)]);
    // an ELAN file whose phase tier cannot be told is an error naming its tiers
    std::fs::copy(data.join("phases/elan/Test_Video.eaf"), corpus.join("unlabelled.eaf")).unwrap();
    let out =
        ggflow().args(["db", "build", "--labels", "-o"]).arg(&db).arg(corpus.join("unlabelled.bvh")).output().unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("unlabelled.eaf") && stderr.contains("gesture_id"), "{stderr}");

    // strokes from a learned model: the intervals `segment` reports as strokes
    let model = dir.path().join("phases.safetensors");
    let out = ggflow()
        .args(["train-phases", "--task", "stroke", "--epochs", "2", "--ensemble", "1", "-o"])
        .arg(&model)
        .arg(corpus.join("take.bvh"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ggflow().args(["segment", "--model"]).arg(&model).arg(corpus.join("take.bvh")).output().unwrap();
    let bvh = std::fs::read_to_string(corpus.join("take.bvh")).unwrap();
    let frame_time: f64 =
        bvh.lines().find_map(|l| l.trim().strip_prefix("Frame Time:")).unwrap().trim().parse().unwrap();
    let predicted = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.ends_with(",stroke"))
        .filter(|l| {
            let f: Vec<f64> = l.split(',').take(2).map(|v| v.parse().unwrap()).collect();
            ((f[1] - f[0]) / frame_time).round() >= 2.0
        })
        .count() as u64;
    let db = dir.path().join("learned.safetensors");
    let out = ggflow()
        .args(["db", "build", "--phase-model"])
        .arg(&model)
        .arg("-o")
        .arg(&db)
        .arg(corpus.join("take.bvh"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // (strokes of a single frame are left out)
    assert!(predicted >= 1, "the model labels no stroke");
    assert_eq!(strokes(&db), [("take".to_string(), predicted)]);
}

#[test]
fn a_skeleton_map_of_ones_own_serves_db_build_segment_and_eval() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let dir = tempfile::tempdir().unwrap();
    let original = data.join("paired/zeggs-067/067_Speech_2_x_1_0.bvh");
    // the ZeroEGGS take with every joint renamed, which no built-in map knows
    let text = std::fs::read_to_string(&original).unwrap();
    let renamed: String = text
        .lines()
        .map(|l| {
            let t = l.trim_start();
            let indent = &l[..l.len() - t.len()];
            match t.split_once(' ') {
                Some((kw @ ("ROOT" | "JOINT"), name)) => format!("{indent}{kw} rig_{name}\n"),
                _ => format!("{l}\n"),
            }
        })
        .collect();
    let take = dir.path().join("rig.bvh");
    std::fs::write(&take, renamed).unwrap();
    // and a map for it: the built-in ZeroEGGS map with the names renamed alike
    let zeggs = std::fs::read_to_string(workspace_root().join("nodes/motion/skeletons/zeggs.ron")).unwrap();
    let map: String = zeggs
        .lines()
        .map(|l| {
            if l.contains(": [") {
                l.replace("[\"", "[\"rig_").replace(", \"", ", \"rig_")
            } else {
                l.replace("name: \"zeggs\"", "name: \"myrig\"")
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let map_file = dir.path().join("myrig.ron");
    std::fs::write(&map_file, map).unwrap();

    let db = dir.path().join("db.safetensors");
    let out = ggflow().args(["db", "build", "-o"]).arg(&db).arg(&take).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--skeleton-map"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = ggflow()
        .args(["db", "build", "--skeleton-map"])
        .arg(&map_file)
        .arg("-o")
        .arg(&db)
        .arg(&take)
        .arg(data.join("motion/genea2023/sample1.bvh"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ggflow().args(["db", "info", "--json"]).arg(&db).output().unwrap();
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["skeletons"]["myrig"], 1);
    assert_eq!(info["skeletons"]["genea2023"], 1);
    // the same strokes as the original take gives with the built-in map
    let out = ggflow().arg("segment").arg("--skeleton-map").arg(&map_file).arg(&take).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let theirs = ggflow().arg("segment").arg(&original).output().unwrap();
    assert_eq!(out.stdout, theirs.stdout);
    let out = ggflow()
        .args(["eval", "--json", "--skeleton-map"])
        .arg(&map_file)
        .arg(&take)
        .arg("--reference")
        .arg(&original)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["velocity_median"], report["reference_velocity_median"]);
    // ground-truth timing from the renamed take: the original take's gesture slots
    let wav = data.join("paired/zeggs-067/067_Speech_2_x_1_0.wav");
    let slots = |reference: &Path, map: Option<&Path>, stem: &str| -> Vec<serde_json::Value> {
        let bvh = dir.path().join(format!("{stem}.bvh"));
        let mut cmd = ggflow();
        cmd.args(["run", "graphs/groundtruth-timing.ron", "-i"])
            .arg(&wav)
            .arg("-o")
            .arg(&bvh)
            .arg("--arg")
            .arg(format!("reference={}", reference.display()));
        if let Some(m) = map {
            cmd.arg("--arg").arg(format!("skeleton_map={}", m.display()));
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let timeline: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(format!("{stem}.timeline.json"))).unwrap())
                .unwrap();
        timeline["gestures"].as_array().unwrap().iter().map(|g| g["slot"].clone()).collect()
    };
    let theirs = slots(&original, None, "gt-original");
    assert!(!theirs.is_empty());
    assert_eq!(slots(&take, Some(&map_file), "gt-renamed"), theirs);
}

#[test]
fn train_phases_and_segment_score_against_the_uci_labels() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let uci = data.join("phases/uci/raw");
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("phases.safetensors");
    let out = ggflow()
        .args(["train-phases", "--task", "stroke", "--epochs", "1", "-o"])
        .arg(&model)
        .arg(uci.join("a1_raw.csv"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ggflow().args(["segment", "--json", "--model"]).arg(&model).arg(uci.join("b1_raw.csv")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let scores: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(scores["f_scores"]["stroke"].is_number());
    assert!(scores["weighted_f"].as_f64().unwrap() >= 0.0);
    assert!(scores["frames"].as_u64().unwrap() > 1000);

    // Several files: per-file scores and the pooled ones, phases into a directory.
    let phases_dir = dir.path().join("phases");
    let out = ggflow()
        .args(["segment", "--json", "-o"])
        .arg(&phases_dir)
        .arg("--model")
        .arg(&model)
        .arg(uci.join("b1_raw.csv"))
        .arg(uci.join("b3_raw.csv"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let pooled: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let files = pooled["files"].as_array().unwrap();
    assert_eq!(files.len(), 2);
    assert_eq!(files[0]["frames"], scores["frames"]);
    assert_eq!(files[0]["f_scores"], scores["f_scores"]);
    let per_file: u64 = files.iter().map(|f| f["frames"].as_u64().unwrap()).sum();
    assert_eq!(pooled["frames"].as_u64().unwrap(), per_file);
    for stem in ["b1_raw", "b3_raw"] {
        let text = std::fs::read_to_string(phases_dir.join(format!("{stem}.phases.csv"))).unwrap();
        assert!(text.starts_with("start,end,label\n"), "{text}");
    }
    // a bad file among several is reported, the others are scored, and the run fails
    let empty = dir.path().join("empty.bvh");
    std::fs::write(&empty, "").unwrap();
    let out = ggflow()
        .args(["segment", "--json", "--model"])
        .arg(&model)
        .arg(uci.join("b1_raw.csv"))
        .arg(&empty)
        .arg(uci.join("b3_raw.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("1 of 3 files failed"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rest: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(rest["frames"], pooled["frames"]);
    let out = ggflow()
        .args(["segment", "--model"])
        .arg(&model)
        .arg(uci.join("b1_raw.csv"))
        .arg(uci.join("b3_raw.csv"))
        .args(["--labels", "x.csv"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("one per motion file"));

    // The default is an ensemble of three in one file; a single model is one option away.
    let bytes = std::fs::read(&model).unwrap();
    assert!(String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]).contains("ggflow_phases_ensemble"));
    let single = dir.path().join("single.safetensors");
    let out = ggflow()
        .args(["train-phases", "--task", "stroke", "--epochs", "1", "--ensemble", "1", "-o"])
        .arg(&single)
        .arg(uci.join("a1_raw.csv"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::metadata(&single).unwrap().len() * 2 < bytes.len() as u64);
    let out = ggflow()
        .args(["train-phases", "--ensemble", "0", "-o"])
        .arg(&single)
        .arg(uci.join("a1_raw.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    // any training setting from the command line, stored with the model; a misspelt one is an error
    let config = r#"(decode: "hsmm", features: (accelerations: true))"#;
    let out = ggflow()
        .args(["train-phases", "--epochs", "1", "--ensemble", "1", "--config", config, "-o"])
        .arg(&single)
        .arg(uci.join("a1_raw.csv"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&single).unwrap();
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + header_len]).unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(header["__metadata__"]["ggflow_phases"].as_str().unwrap()).unwrap();
    assert_eq!(meta["config"]["decode"], "hsmm");
    assert_eq!(meta["config"]["features"]["accelerations"], true);
    assert_eq!(meta["config"]["epochs"], 1);
    let out = ggflow()
        .args(["train-phases", "--config", "(features: (accel: true))", "-o"])
        .arg(&single)
        .arg(uci.join("a1_raw.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("features.accel"));

    // The kinematic segmenter on a BVH take writes start,end,label intervals.
    let out = ggflow().arg("segment").arg(data.join("paired/zeggs-067/067_Speech_2_x_1_0.bvh")).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("start,end,label"), "{text}");
    let strokes = text.lines().filter(|l| l.ends_with(",stroke")).count();
    assert!(strokes >= 20);
    // its settings from the command line: a higher minimum peak speed keeps fewer strokes
    let bvh = data.join("paired/zeggs-067/067_Speech_2_x_1_0.bvh");
    let out = ggflow().args(["segment", "--segmenter", "(min_peak_speed: 1.0)"]).arg(&bvh).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let fewer = String::from_utf8_lossy(&out.stdout).lines().filter(|l| l.ends_with(",stroke")).count();
    assert!(fewer < strokes, "{fewer} vs {strokes}");
    let out = ggflow().args(["segment", "--segmenter", "(min_peak_sped: 1.0)"]).arg(&bvh).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("min_peak_sped"));
    // the same settings for a database: the same strokes
    let tuned = dir.path().join("tuned.safetensors");
    let out = ggflow()
        .args(["db", "build", "--segmenter", "(min_peak_speed: 1.0)", "-o"])
        .arg(&tuned)
        .arg(&bvh)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ggflow().args(["db", "info", "--json"]).arg(&tuned).output().unwrap();
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["strokes"].as_u64().unwrap(), fewer as u64);
    let out = ggflow()
        .args(["db", "build", "--segmenter", "(min_peak_sped: 1.0)", "-o"])
        .arg(&tuned)
        .arg(&bvh)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("min_peak_sped"));
    // A UCI file without a model is a clear error.
    let out = ggflow().arg("segment").arg(uci.join("b1_raw.csv")).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--model"));
}
