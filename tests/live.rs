//! Live speech to gesture (issue 14): `graphs/live.ron` is `graphs/offline.ron` with a live
//! source and live sinks; bounded lookahead gives the same output under every executor and
//! pacing, and the unbounded offline graph keeps its output byte for byte.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use ggflow_core::GraphFile;
use ggflow_test_support::{shared_data, workspace_root, write_wav};

fn ggflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
    c.current_dir(workspace_root());
    c
}

fn fixture(name: &str) -> PathBuf {
    workspace_root().join("tests/fixtures").join(name)
}

fn run_ok(args: &[&str]) -> std::process::Output {
    let out = ggflow().args(args).output().unwrap();
    assert!(out.status.success(), "ggflow {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
    out
}

fn timeline_of(bvh: &Path) -> PathBuf {
    bvh.with_file_name(format!("{}.timeline.json", bvh.file_stem().unwrap().to_string_lossy()))
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Nodes with no input (sources) and no output (sinks) of a graph.
fn ends(g: &GraphFile) -> BTreeSet<String> {
    let fed: BTreeSet<&str> = g.edges.iter().map(|e| e.to.node.as_str()).collect();
    let feeding: BTreeSet<&str> = g.edges.iter().map(|e| e.from.node.as_str()).collect();
    g.nodes
        .iter()
        .filter(|n| !fed.contains(n.id.as_str()) || !feeding.contains(n.id.as_str()))
        .map(|n| n.id.clone())
        .collect()
}

#[test]
fn the_live_graph_is_the_offline_graph_but_for_its_source_and_sinks() {
    let offline = GraphFile::load(&workspace_root().join("graphs/offline.ron")).unwrap();
    let live = GraphFile::load(&workspace_root().join("graphs/live.ron")).unwrap();
    let (off_ends, live_ends) = (ends(&offline), ends(&live));
    let inner = |g: &GraphFile, ends: &BTreeSet<String>| {
        g.nodes
            .iter()
            .filter(|n| !ends.contains(&n.id))
            .map(|n| (n.id.clone(), n.kind.clone(), n.params.as_ref().map(|p| p.to_json().to_string())))
            .collect::<Vec<_>>()
    };
    let (a, b) = (inner(&offline, &off_ends), inner(&live, &live_ends));
    assert!(a.len() >= 8, "the gesture path: {a:?}");
    assert_eq!(a, b, "nodes and parameters other than the source and the sinks");
    // Edges between the processing nodes, and from the source (both name it `wav`).
    let edges = |g: &GraphFile, sinks: &BTreeSet<String>| {
        g.edges
            .iter()
            .filter(|e| !sinks.contains(&e.to.node))
            .map(|e| (e.from.to_string(), e.to.to_string(), format!("{:?}", e.overflow), e.capacity))
            .collect::<BTreeSet<_>>()
    };
    let sinks = |g: &GraphFile, ends: &BTreeSet<String>| -> BTreeSet<String> {
        ends.iter().filter(|id| !g.edges.iter().any(|e| &e.from.node == *id)).cloned().collect()
    };
    assert_eq!(edges(&offline, &sinks(&offline, &off_ends)), edges(&live, &sinks(&live, &live_ends)));
    let source = |g: &GraphFile, ends: &BTreeSet<String>| -> Vec<String> {
        ends.iter().filter(|id| g.edges.iter().any(|e| &e.from.node == *id)).cloned().collect()
    };
    assert_eq!(source(&offline, &off_ends), vec!["wav".to_string()]);
    assert_eq!(source(&live, &live_ends), vec!["wav".to_string()]);
    let lookahead = |g: &GraphFile| {
        g.args
            .iter()
            .find(|a| a.name == "lookahead_ms")
            .and_then(|a| a.default.as_ref())
            .map(|d| d.to_json().to_string())
    };
    assert_eq!(lookahead(&offline).as_deref(), Some("\"unbounded\""));
    assert_eq!(lookahead(&live).as_deref(), Some("500"));
}

#[test]
fn the_unbounded_offline_graph_keeps_its_output_byte_for_byte() {
    // Outputs of graphs/offline.ron from before live mode existed (tests/fixtures/offline/),
    // which had no idle layer and no secondary beats.
    let dir = tempfile::tempdir().unwrap();
    for clip in ["arctic_a0007", "librivox_0870"] {
        let out = dir.path().join(format!("{clip}.bvh"));
        run_ok(&[
            "run",
            "-q",
            "graphs/offline.ron",
            "--arg",
            "idle=0",
            "--arg",
            "accents=0",
            "-i",
            fixture(&format!("{clip}.wav")).to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        let expected = fixture(&format!("offline/{clip}.bvh"));
        assert!(read(&out) == read(&expected), "{clip}: the BVH changed");
        assert!(read(&timeline_of(&out)) == read(&timeline_of(&expected)), "{clip}: the timeline changed");
    }
}

#[test]
fn the_live_graph_validates_within_half_a_second() {
    let out = run_ok(&["validate", "graphs/live.ron", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let latency = v["latency_ms"].as_f64().unwrap_or_else(|| panic!("no latency: {v}"));
    assert!(latency > 0.0 && latency <= 500.0, "{latency} ms");
    for la in ["250", "1000"] {
        let out = run_ok(&["validate", "graphs/live.ron", "--json", "--arg", &format!("lookahead_ms={la}")]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(v["latency_ms"].as_f64().unwrap() <= la.parse::<f64>().unwrap(), "{v}");
    }
}

/// The live graph on a WAV with the same lookahead: the live executor unpaced and paced, the
/// batch executor, and the offline graph with the live bound all write the same bytes.
#[test]
fn bounded_lookahead_output_is_the_same_under_every_executor_and_pacing() {
    let dir = tempfile::tempdir().unwrap();
    let wav = fixture("arctic_a0007.wav");
    let wav = wav.to_str().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    run_ok(&["run", "-q", "graphs/live.ron", "-i", wav, "-o", &path("unpaced.bvh")]);
    run_ok(&["run", "-q", "graphs/live.ron", "-i", wav, "-o", &path("paced.bvh"), "--realtime"]);
    run_ok(&["run", "-q", "graphs/live.ron", "-i", wav, "-o", &path("batch.bvh"), "--executor", "batch"]);
    run_ok(&["run", "-q", "graphs/offline.ron", "-i", wav, "-o", &path("offline500.bvh"), "--arg", "lookahead_ms=500"]);
    let reference = PathBuf::from(path("unpaced.bvh"));
    let bvh = read(&reference);
    let text = String::from_utf8_lossy(&bvh);
    assert!(text.starts_with("HIERARCHY"), "a BVH");
    let timeline: serde_json::Value = serde_json::from_slice(&read(&timeline_of(&reference))).unwrap();
    assert!(!timeline["gestures"].as_array().unwrap().is_empty(), "the clip gets gestures live: {timeline}");
    for other in ["paced.bvh", "batch.bvh", "offline500.bvh"] {
        let p = PathBuf::from(path(other));
        assert!(read(&p) == bvh, "{other} differs from the unpaced live run");
        assert!(read(&timeline_of(&p)) == read(&timeline_of(&reference)), "{other}: timeline differs");
    }
}

/// Raw PCM on standard input, JSON lines on standard output: a skeleton, then one pose per
/// frame in order, gesture events, and an end message.
#[test]
fn raw_pcm_on_stdin_streams_messages_on_stdout() {
    let wav = read(&fixture("arctic_a0007.wav"));
    // The fixture is 16 kHz mono s16: its data chunk is the raw stream.
    let data = wav.windows(4).position(|w| w == b"data").expect("a data chunk") + 8;
    let pcm = wav[data..].to_vec();
    let mut child = ggflow()
        .args(["run", "-q", "graphs/live.ron", "-o", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        for chunk in pcm.chunks(320) {
            stdin.write_all(chunk).unwrap();
        }
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> = out
        .stdout
        .split(|&b| b == b'\n')
        .filter(|l| !l.is_empty())
        .map(|l| serde_json::from_slice(l).unwrap())
        .collect();
    assert_eq!(lines[0]["type"], "skeleton", "{}", lines[0]);
    let joints = lines[0]["joints"].as_array().unwrap().len();
    assert!(joints > 10);
    let poses: Vec<&serde_json::Value> = lines.iter().filter(|m| m["type"] == "pose").collect();
    let seconds = (wav.len() - data) as f64 / 2.0 / 16000.0;
    let end = lines.last().unwrap();
    assert_eq!(end["type"], "end");
    // Standard output is a live consumer: a pose it could not take in time is dropped, and counted.
    let dropped = end["dropped_poses"].as_u64().unwrap() as usize;
    assert_eq!((poses.len() + dropped) as f64, (seconds * 30.0).ceil(), "one pose per output frame, or a counted drop");
    assert_eq!(end["frames"].as_u64().unwrap() as f64, (seconds * 30.0).ceil());
    let mut last = -1.0;
    for p in &poses {
        let t = p["t"].as_f64().unwrap();
        assert!(t > last);
        last = t;
        assert_eq!(p["rotations"].as_array().unwrap().len(), joints);
    }
    assert!(lines.iter().any(|m| m["type"] == "gesture"), "gesture events");
}

/// Live agreement with offline on the data (the benchmark reports the full table): the timing
/// of the gestures mostly survives the 500 ms bound.
#[test]
fn live_gestures_mostly_keep_the_offline_timing_on_the_paired_take() {
    let Some(data) = shared_data(&["speech"]) else { return };
    let wav = data.join("paired/zeggs-067/067_Speech_2_x_1_0.wav");
    let dir = tempfile::tempdir().unwrap();
    let off = dir.path().join("off.bvh");
    let live = dir.path().join("live.bvh");
    run_ok(&["run", "-q", "graphs/offline.ron", "-i", wav.to_str().unwrap(), "-o", off.to_str().unwrap()]);
    run_ok(&["run", "-q", "graphs/live.ron", "-i", wav.to_str().unwrap(), "-o", live.to_str().unwrap()]);
    let anchors = |p: &Path| -> Vec<f64> {
        let t: serde_json::Value = serde_json::from_slice(&read(&timeline_of(p))).unwrap();
        t["gestures"].as_array().unwrap().iter().map(|g| g["slot"]["anchor_s"].as_f64().unwrap()).collect()
    };
    let (a, b) = (anchors(&off), anchors(&live));
    let kept = a.iter().filter(|x| b.iter().any(|y| (*x - y).abs() <= 0.1)).count();
    let share = kept as f64 / a.len() as f64;
    eprintln!("offline {} gestures, live {}, anchors kept {:.1} %", a.len(), b.len(), 100.0 * share);
    assert!(share >= 0.8, "{share}");
}

/// Overload, through the real live graph paced to real time: a WebSocket client reads the
/// skeleton, then nothing for 10 s, then resumes. The run keeps time, loses no gesture event
/// (the .jsonl recording of the same run has them all), counts the poses it dropped, and the
/// client gets current frames again.
#[test]
fn a_websocket_client_that_pauses_for_ten_seconds_loses_only_poses() {
    use std::net::{TcpListener, TcpStream};
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    // 16 s of speech: the fixtures, repeated.
    let wav = dir.path().join("speech.wav");
    let mut clips = Vec::new();
    for name in ["arctic_a0007.wav", "librivox_0870.wav"] {
        // 16-bit fixtures: samples decode to i/32768 exactly, so this gives back their samples.
        let (x, _, _) = ggflow_audio::decode_file_mono(fixture(name), 16000).unwrap();
        clips.push(x.iter().map(|&v| (v * 32768.0) as i16).collect::<Vec<_>>());
    }
    let speech: Vec<i16> = clips.iter().flatten().copied().cycle().take(16 * 16000).collect();
    write_wav(&wav, 16000, 1, &speech);
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let stream = dir.path().join("stream.jsonl");
    let started = Instant::now();
    let child = ggflow()
        .args(["run", "graphs/live.ron", "--realtime", "-i", wav.to_str().unwrap(), "-o", stream.to_str().unwrap()])
        .args(["--arg", &format!("ws={port}")])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut ws = loop {
        let addr: std::net::SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
        // A small receive buffer, as a stalled client on a real network has: the kernel does
        // not hold ten seconds of poses for it.
        let socket = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None).unwrap();
        socket.set_recv_buffer_size(4096).unwrap();
        match socket.connect_timeout(&addr.into(), Duration::from_secs(1)) {
            Ok(()) => {
                let s: TcpStream = socket.into();
                s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
                break tungstenite::client(format!("ws://127.0.0.1:{port}/"), s).expect("handshake").0;
            }
            Err(e) if Instant::now() > deadline => panic!("no WebSocket server: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    };
    let mut received = Vec::new();
    let read = |ws: &mut tungstenite::WebSocket<TcpStream>| -> Option<serde_json::Value> {
        loop {
            match ws.read() {
                Ok(tungstenite::Message::Text(t)) => return Some(serde_json::from_str(t.as_str()).unwrap()),
                Ok(tungstenite::Message::Close(_)) | Err(_) => return None,
                Ok(_) => {}
            }
        }
    };
    let first = read(&mut ws).expect("a first message");
    assert_eq!(first["type"], "skeleton");
    std::thread::sleep(Duration::from_secs(10));
    while let Some(m) = read(&mut ws) {
        received.push(m);
    }
    let out = child.wait_with_output().unwrap();
    let wall = started.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(wall < 16.0 + 4.0, "the run kept time: {wall:.1} s for 16 s of speech");
    let recorded: Vec<serde_json::Value> =
        std::fs::read_to_string(&stream).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let gestures = |ms: &[serde_json::Value]| {
        ms.iter().filter(|m| m["type"] == "gesture").map(|m| m["start_s"].to_string()).collect::<Vec<_>>()
    };
    assert!(!gestures(&recorded).is_empty());
    assert_eq!(gestures(&received), gestures(&recorded), "every gesture event reaches the paused client");
    let frames = recorded.iter().filter(|m| m["type"] == "pose").count();
    let poses: Vec<u64> =
        received.iter().filter(|m| m["type"] == "pose").map(|m| m["frame"].as_u64().unwrap()).collect();
    assert!(poses.len() < frames, "poses were dropped while the client paused");
    assert_eq!(poses.last().copied(), Some(frames as u64 - 1), "the client gets current frames again");
    let after_pause = poses.iter().filter(|&&f| f as f64 / 30.0 > 11.0).count();
    assert!(after_pause as f64 > 0.8 * 4.0 * 30.0, "frames keep coming after the pause: {after_pause}");
    let end = received.last().unwrap();
    assert_eq!(end["type"], "end");
    assert!(end["dropped_poses"].as_u64().unwrap() > 0, "{end}");
    assert!(stderr.contains("dropped"), "drops are reported: {stderr}");
}
