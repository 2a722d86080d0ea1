//! `live_sink`: the message schema, the recordings against the offline sinks, and a slow
//! WebSocket client that must never hold up the node.
//!
//! The examples in `docs/live.md` come from `messages_follow_the_schema`:
//! `cargo test --release -p ggflow-sinks --test live_sink messages_follow_the_schema -- --nocapture`.

use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use ggflow_core::{
    AudioBlock, BuildContext, ChosenGesture, Emitter, GestureParams, GestureSlot, Item, Micros, MotionFrame, Node,
    NodeHost, Registry, END,
};
use serde_json::{json, Value};

/// A root with positions, a joint with an End Site, and a joint with position channels too.
const SKELETON: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 90 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Spine\n\t{\n\t\tOFFSET 0 10 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 15 0\n\t\t}\n\t}\n\tJOINT LeftArm\n\t{\n\t\tOFFSET 12 8 0\n\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\t}\n}\n";
const SKELETON_CHANNELS: usize = 15;
const FPS: f64 = 30.0;

/// How long the slow client reads nothing (10 s in a manual soak; short for CI).
const PAUSE: Duration = Duration::from_millis(2500);
/// How long the node is fed after the client resumes reading.
const AFTER_PAUSE: Duration = Duration::from_millis(1500);
/// The longest an `on_item` may take: it must never wait for a consumer.
const ON_ITEM_LIMIT: Duration = Duration::from_millis(50);

fn registry() -> Registry {
    let mut r = Registry::new();
    ggflow_sinks::nodes::register(&mut r);
    ggflow_motion::nodes::register(&mut r);
    r
}

fn frame_time(index: u64) -> Micros {
    (index as f64 * 1e6 / FPS).round() as Micros
}

fn motion(skeleton: &Arc<str>, channels: usize, frames: u64) -> Vec<Item> {
    (0..frames)
        .map(|i| {
            let values = (0..channels)
                .map(|c| ((i as f64) * 0.1 + c as f64).sin() * 45.0 + if c == 1 { 90.0 } else { 0.0 })
                .collect();
            Item::new(
                frame_time(i),
                MotionFrame { skeleton: Arc::clone(skeleton), fps: FPS, index: i, channels: values },
            )
        })
        .collect()
}

fn gesture(k: u64, at: Micros) -> Item {
    let slot = GestureSlot { anchor: at, start: at.saturating_sub(200_000), end: at + 300_000 };
    let names: Arc<[String]> = Arc::from(vec!["height".to_string(), "distance".to_string()]);
    let predicted = GestureParams {
        slot: slot.clone(),
        names: Arc::clone(&names),
        left: vec![0.25, 0.5],
        right: vec![0.75, f32::NAN],
    };
    Item::new(
        at,
        ChosenGesture {
            slot,
            stroke_id: 10 + k,
            take: format!("take_{k}"),
            speaker: "S1".into(),
            start: at.saturating_sub(150_000),
            end: at + 250_000,
            predicted: Some(predicted),
            names,
            matched_left: vec![0.3, 0.4],
            matched_right: vec![0.6, 0.7],
        },
    )
}

fn gestures() -> Vec<Item> {
    [500_000, 1_200_000, 2_500_000].iter().enumerate().map(|(k, &t)| gesture(k as u64, t)).collect()
}

/// Runs a sink through the node host (as the executors do) on every input at once.
fn run(kind: &str, params: Value, inputs: &[(usize, &[Item])]) {
    let registry = registry();
    let configured = registry.get(kind).expect("registered").configure(&params).expect("params");
    let node = configured.build(&BuildContext::default()).expect("build");
    let mut host = NodeHost::new(node, &configured);
    for port in 0..configured.ports.inputs.len() {
        match inputs.iter().find(|(p, _)| *p == port) {
            Some((_, items)) => host.push(port, items.iter().cloned(), END).expect("push"),
            None => host.close(port),
        }
    }
    let mut out: Vec<Vec<Item>> = Vec::new();
    while !host.is_finished() {
        host.step(&mut out).expect("step");
    }
}

// ---- the schema checker -------------------------------------------------------------------

const CHANNEL_NAMES: [&str; 6] = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"];

fn number(v: &Value, what: &str) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{what}: expected a number, got {v}"))
}

fn vec3(v: &Value, what: &str) {
    let a = v.as_array().unwrap_or_else(|| panic!("{what}: expected [x,y,z], got {v}"));
    assert_eq!(a.len(), 3, "{what}: {v}");
    a.iter().for_each(|x| {
        number(x, what);
    });
}

fn fields(v: &Value, required: &[&str], optional: &[&str], what: &str) {
    let o = v.as_object().unwrap_or_else(|| panic!("{what}: not an object: {v}"));
    for k in required {
        assert!(o.contains_key(*k), "{what}: no `{k}` in {v}");
    }
    for k in o.keys() {
        assert!(required.contains(&k.as_str()) || optional.contains(&k.as_str()), "{what}: unknown field `{k}` in {v}");
    }
}

/// What the skeleton message told about the joints: per joint its rotation channel count and
/// whether it has position channels.
struct Joints {
    rotations: Vec<usize>,
    positioned: Vec<bool>,
}

fn check_skeleton(v: &Value) -> Joints {
    fields(v, &["type", "fps", "joints", "end_sites", "hierarchy"], &[], "skeleton");
    assert!(number(&v["fps"], "fps") > 0.0);
    assert!(v["hierarchy"].as_str().is_some_and(|h| h.starts_with("HIERARCHY")));
    let joints = v["joints"].as_array().expect("joints");
    assert!(!joints.is_empty());
    let mut out = Joints { rotations: Vec::new(), positioned: Vec::new() };
    for (i, j) in joints.iter().enumerate() {
        fields(j, &["name", "parent", "offset", "channels"], &[], "joint");
        assert!(j["name"].is_string());
        match &j["parent"] {
            Value::Null => assert_eq!(i, 0, "only the first joint is a root here"),
            p => assert!(p.as_u64().is_some_and(|p| (p as usize) < i), "parent {p} must come before joint {i}"),
        }
        vec3(&j["offset"], "joint offset");
        let channels: Vec<&str> =
            j["channels"].as_array().expect("channels").iter().map(|c| c.as_str().expect("channel")).collect();
        assert!(channels.iter().all(|c| CHANNEL_NAMES.contains(c)), "{channels:?}");
        out.rotations.push(channels.iter().filter(|c| c.ends_with("rotation")).count());
        out.positioned.push(channels.iter().any(|c| c.ends_with("position")));
    }
    for e in v["end_sites"].as_array().expect("end_sites") {
        fields(e, &["parent", "offset"], &[], "end site");
        assert!(e["parent"].as_u64().is_some_and(|p| (p as usize) < joints.len()));
        vec3(&e["offset"], "end site offset");
    }
    out
}

fn check_pose(v: &Value, joints: &Joints) -> (f64, u64) {
    fields(v, &["type", "t", "frame", "root", "rotations"], &["positions"], "pose");
    let t = number(&v["t"], "t");
    let frame = v["frame"].as_u64().expect("frame is an integer");
    vec3(&v["root"], "root");
    let rotations = v["rotations"].as_array().expect("rotations");
    assert_eq!(rotations.len(), joints.rotations.len(), "one rotation list per joint");
    for (r, &n) in rotations.iter().zip(&joints.rotations) {
        let r = r.as_array().expect("a joint's rotations");
        assert_eq!(r.len(), n, "as many values as the joint's rotation channels");
        r.iter().for_each(|x| {
            number(x, "rotation");
        });
    }
    let expected: Vec<usize> = (1..joints.positioned.len()).filter(|&i| joints.positioned[i]).collect();
    match v.get("positions") {
        None => assert!(expected.is_empty(), "positions missing for joints {expected:?}"),
        Some(p) => {
            let p = p.as_object().expect("positions is an object");
            // Keys are joint indices (JSON object keys are text; a parser may reorder them).
            let mut keys: Vec<usize> = p.keys().map(|k| k.parse().expect("a joint index")).collect();
            keys.sort_unstable();
            assert_eq!(keys, expected);
            p.values().for_each(|x| vec3(x, "position"));
        }
    }
    (t, frame)
}

fn check_gesture(v: &Value) {
    let required =
        ["type", "slot", "start_s", "end_s", "duration_s", "stroke_id", "take", "speaker", "predicted", "matched"];
    fields(v, &required, &[], "gesture");
    fields(&v["slot"], &["anchor_s", "start_s", "end_s"], &[], "slot");
    for k in ["start_s", "end_s", "duration_s"] {
        number(&v[k], k);
    }
    assert!(v["stroke_id"].is_u64() && v["take"].is_string() && v["speaker"].is_string());
    if !v["predicted"].is_null() {
        fields(&v["predicted"], &["left", "right"], &[], "predicted");
    }
    fields(&v["matched"], &["left", "right"], &[], "matched");
}

fn check_end(v: &Value) {
    fields(v, &["type", "frames", "gestures", "dropped_poses", "dropped_poses_here", "interrupted"], &[], "end");
    for k in ["frames", "gestures", "dropped_poses", "dropped_poses_here"] {
        assert!(v[k].is_u64(), "{k}: {v}");
    }
    assert!(v["interrupted"].is_null() || v["interrupted"].is_boolean());
}

/// Checks a whole stream: the skeleton first, poses in order, the end last. Returns the
/// messages by type.
fn check_stream(messages: &[Value], expect_every_frame: bool) -> (Vec<u64>, Vec<Value>, Value) {
    let first = messages.first().expect("a message");
    assert_eq!(first["type"], "skeleton", "the skeleton comes first");
    let joints = check_skeleton(first);
    let mut frames = Vec::new();
    let mut gestures = Vec::new();
    let mut end = None;
    let mut last_t = f64::NEG_INFINITY;
    for m in &messages[1..] {
        assert!(end.is_none(), "nothing after the end");
        match m["type"].as_str() {
            Some("pose") => {
                let (t, frame) = check_pose(m, &joints);
                assert!(t >= last_t, "time goes forward");
                if let Some(&prev) = frames.last() {
                    assert!(frame > prev, "frames in order");
                    if expect_every_frame {
                        assert_eq!(frame, prev + 1, "no frame missing");
                    }
                }
                last_t = t;
                frames.push(frame);
            }
            Some("gesture") => {
                check_gesture(m);
                gestures.push(m.clone());
            }
            Some("end") => {
                check_end(m);
                end = Some(m.clone());
            }
            other => panic!("unexpected message type {other:?}: {m}"),
        }
    }
    (frames, gestures, end.expect("an end message"))
}

// ---- (a) the schema ----------------------------------------------------------------------

#[test]
fn messages_follow_the_schema() {
    let dir = tempfile::tempdir().unwrap();
    let skeleton: Arc<str> = Arc::from(SKELETON);
    let motion = motion(&skeleton, SKELETON_CHANNELS, 100);
    let gestures = gestures();
    let stream = dir.path().join("live.jsonl");
    let record = dir.path().join("rec.bvh");
    run(
        "live_sink",
        json!({ "path": stream.to_str().unwrap(), "record": record.to_str().unwrap() }),
        &[(0, &motion), (1, &gestures)],
    );
    let text = std::fs::read_to_string(&stream).unwrap();
    let messages: Vec<Value> =
        text.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"))).collect();
    let (frames, got_gestures, end) = check_stream(&messages, true);
    assert_eq!(frames, (0..100).collect::<Vec<u64>>());
    assert_eq!(got_gestures.len(), 3);
    assert_eq!(end["frames"], 100);
    assert_eq!(end["gestures"], 3);
    assert_eq!(end["dropped_poses"], 0);
    // A gesture message is the timeline's event plus its type.
    let timeline: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("rec.timeline.json")).unwrap()).unwrap();
    for (m, event) in got_gestures.iter().zip(timeline["gestures"].as_array().unwrap()) {
        let mut m = m.clone();
        m.as_object_mut().unwrap().remove("type");
        assert_eq!(&m, event);
    }
    // The pose values are the BVH recording's (same 6 decimals).
    let bvh = ggflow_motion::Bvh::read(&record).unwrap();
    assert_eq!(bvh.num_frames, 100);
    let pose = &messages[1];
    let row = bvh.frame(0);
    let close = |v: &Value, expected: &[f64]| {
        let got: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert!(
            got.len() == expected.len() && got.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-9),
            "{got:?} {expected:?}"
        );
    };
    close(&pose["root"], &row[0..3]);
    close(&pose["rotations"][0], &row[3..6]);
    close(&pose["rotations"][1], &row[6..9]);
    close(&pose["positions"]["2"], &row[9..12]);
    close(&pose["rotations"][2], &row[12..15]);
    // The examples of docs/live.md.
    let first_gesture = messages.iter().position(|m| m["type"] == "gesture").unwrap();
    let pose_37 = messages.iter().position(|m| m["frame"] == 37).unwrap();
    for i in [0, pose_37, first_gesture, messages.len() - 1] {
        println!("EXAMPLE {}", text.lines().nth(i).unwrap());
    }
}

#[test]
fn bad_parameters_fail_validation_with_their_name() {
    let r = registry();
    let f = r.get("live_sink").unwrap();
    for (params, param) in [
        (json!({ "path": "out.csv" }), "path"),
        (json!({ "ws": "http" }), "ws"),
        (json!({ "record": "x.txt" }), "record"),
        (json!({ "pose_queue": 0 }), "pose_queue"),
    ] {
        let problems = f.configure(&params).expect_err("must fail");
        assert!(problems.iter().any(|p| p.param == param), "{params}: {problems:?}");
    }
    assert!(f.configure(&json!({ "path": "", "ws": 65000 })).is_ok(), "a port as a number");
}

// ---- (b) the recordings are the offline graph's files --------------------------------------

#[test]
fn a_bvh_path_writes_what_bvh_sink_and_timeline_sink_write() {
    let dir = tempfile::tempdir().unwrap();
    let skeleton: Arc<str> = Arc::from(SKELETON);
    let motion = motion(&skeleton, SKELETON_CHANNELS, 100);
    let gestures = gestures();
    let offline = dir.path().join("offline/out.bvh");
    let live = dir.path().join("live/out.bvh");
    let recorded = dir.path().join("rec/take.bvh");
    run("bvh_sink", json!({ "path": offline.to_str().unwrap() }), &[(0, &motion)]);
    run("timeline_sink", json!({ "beside": offline.to_str().unwrap() }), &[(0, &gestures)]);
    run("live_sink", json!({ "path": live.to_str().unwrap() }), &[(0, &motion), (1, &gestures)]);
    // `record` beside a stream gives the same files.
    let stream = dir.path().join("rec/stream.ndjson");
    run(
        "live_sink",
        json!({ "path": stream.to_str().unwrap(), "record": recorded.to_str().unwrap() }),
        &[(0, &motion), (1, &gestures)],
    );
    let read = |p: &Path| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let bvh = read(&offline);
    assert!(bvh.starts_with(b"HIERARCHY"));
    assert_eq!(read(&live), bvh);
    assert_eq!(read(&recorded), bvh);
    let timeline = read(&dir.path().join("offline/out.timeline.json"));
    assert_eq!(read(&dir.path().join("live/out.timeline.json")), timeline);
    assert_eq!(read(&dir.path().join("rec/take.timeline.json")), timeline);
    // No stream file for a .bvh path, and no temporary left anywhere.
    assert_eq!(std::fs::read_dir(dir.path().join("live")).unwrap().count(), 2);
    assert_eq!(std::fs::read_dir(dir.path().join("rec")).unwrap().count(), 3);
}

#[test]
fn audio_out_gets_every_sample_as_s16le() {
    let dir = tempfile::tempdir().unwrap();
    let skeleton: Arc<str> = Arc::from(SKELETON);
    let motion = motion(&skeleton, SKELETON_CHANNELS, 30);
    let rate = 16_000u32;
    // One second of audio in 100 ms blocks, stereo: the output is the mono mix.
    let audio: Vec<Item> = (0..10u64)
        .map(|b| {
            let samples = (0..1600).flat_map(|i| {
                let x = ((b * 1600 + i) as f32 * 0.01).sin() * 0.5;
                [x, x]
            });
            Item::new(
                b * 100_000,
                AudioBlock { sample_rate: rate, channels: 2, first_sample: b * 1600, samples: samples.collect() },
            )
        })
        .collect();
    let out = dir.path().join("speech.raw");
    run("live_sink", json!({ "path": "", "audio_out": out.to_str().unwrap() }), &[(0, &motion), (2, &audio)]);
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(bytes.len(), 16_000 * 2);
    let samples: Vec<i16> = bytes.chunks_exact(2).map(|b| i16::from_le_bytes([b[0], b[1]])).collect();
    for (i, &s) in samples.iter().enumerate() {
        let x = (i as f32 * 0.01).sin() * 0.5;
        assert!((f32::from(s) - x * 32768.0).abs() <= 1.0, "sample {i}: {s}");
    }
}

// ---- (c) a slow WebSocket client ------------------------------------------------------------

/// A skeleton of `n` joints with 6 channels each: pose messages of a few kilobytes, like a
/// real character's.
fn big_skeleton(n: usize) -> String {
    let mut s = String::from("HIERARCHY\nROOT J0\n{\n\tOFFSET 0 90 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
    for i in 1..n {
        s.push_str(&format!("JOINT J{i}\n{{\n\tOFFSET 1 2 3\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"));
    }
    s.push_str("End Site\n{\n\tOFFSET 0 1 0\n}\n");
    for _ in 0..n {
        s.push_str("}\n");
    }
    s
}

fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

type Client = tungstenite::WebSocket<TcpStream>;

/// A client with a small receive buffer, so that a pause fills the connection quickly.
fn connect(port: u16) -> Client {
    let deadline = Instant::now() + Duration::from_secs(5);
    let addr: std::net::SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    loop {
        let socket = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None).unwrap();
        socket.set_recv_buffer_size(4096).unwrap();
        match socket.connect_timeout(&addr.into(), Duration::from_secs(2)) {
            Ok(()) => {
                let stream: TcpStream = socket.into();
                stream.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
                let (ws, _) = tungstenite::client(format!("ws://127.0.0.1:{port}/"), stream).expect("handshake");
                return ws;
            }
            Err(e) if Instant::now() > deadline => panic!("cannot connect: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

fn next_json(ws: &mut Client) -> Option<Value> {
    loop {
        match ws.read() {
            Ok(tungstenite::Message::Text(t)) => return Some(serde_json::from_str(t.as_str()).expect("JSON")),
            Ok(tungstenite::Message::Close(_)) => {
                // Send the close reply, so the server need not wait for it.
                let _ = ws.flush();
                return None;
            }
            Ok(_) => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => return None,
            Err(e) => panic!("client read: {e}"),
        }
    }
}

fn ws_node(port: u16, pose_queue: usize) -> Box<dyn Node> {
    let registry = registry();
    let configured = registry
        .get("live_sink")
        .unwrap()
        .configure(&json!({ "path": "", "ws": port, "pose_queue": pose_queue }))
        .unwrap();
    configured.build(&BuildContext::default()).expect("build")
}

struct Fed {
    frames: u64,
    gestures: u64,
    slowest: Duration,
    finish: Duration,
}

/// Feeds 30 fps frames, paced to the clock, for `duration`, with a gesture every 400 ms; then
/// finishes the node. Measures each `on_item`.
fn feed(mut node: Box<dyn Node>, skeleton: Arc<str>, channels: usize, duration: Duration) -> Fed {
    let mut out = Emitter::new(Vec::new());
    let start = Instant::now();
    let mut fed = Fed { frames: 0, gestures: 0, slowest: Duration::ZERO, finish: Duration::ZERO };
    let mut next_gesture = 0u64;
    while start.elapsed() < duration {
        let i = fed.frames;
        let t = frame_time(i);
        if t >= next_gesture * 400_000 {
            let t0 = Instant::now();
            node.on_item(1, gesture(next_gesture, t), &mut out).expect("gesture");
            fed.slowest = fed.slowest.max(t0.elapsed());
            next_gesture += 1;
            fed.gestures += 1;
        }
        let values = (0..channels).map(|c| ((i as f64) * 0.1 + c as f64).sin() * 123.456789).collect();
        let frame = Item::new(t, MotionFrame { skeleton: Arc::clone(&skeleton), fps: FPS, index: i, channels: values });
        let t0 = Instant::now();
        node.on_item(0, frame, &mut out).expect("pose");
        fed.slowest = fed.slowest.max(t0.elapsed());
        fed.frames += 1;
        let due = start + Duration::from_secs_f64(fed.frames as f64 / FPS);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
    }
    let t0 = Instant::now();
    node.finish(&mut out).expect("finish");
    fed.finish = t0.elapsed();
    fed
}

#[test]
fn a_client_that_stops_reading_never_blocks_the_node_and_loses_only_poses() {
    let port = free_port();
    let node = ws_node(port, 8);
    let joints = 40;
    let skeleton: Arc<str> = Arc::from(big_skeleton(joints));
    let mut client = connect(port);
    let feeder = {
        let skeleton = Arc::clone(&skeleton);
        std::thread::spawn(move || feed(node, skeleton, joints * 6, PAUSE + AFTER_PAUSE))
    };
    let first = next_json(&mut client).expect("the skeleton");
    assert_eq!(first["type"], "skeleton");
    // Read nothing while the node goes on at 30 fps.
    std::thread::sleep(PAUSE);
    // Then everything up to the server's close (the checker wants the end last).
    let mut messages = vec![first];
    while let Some(m) = next_json(&mut client) {
        messages.push(m);
    }
    let fed = feeder.join().expect("feeder");
    let (frames, gestures, end) = check_stream(&messages, false);
    println!(
        "fed {} frames and {} gestures, slowest on_item {:?}, finish {:?}; received {} poses; {end}",
        fed.frames,
        fed.gestures,
        fed.slowest,
        fed.finish,
        frames.len()
    );
    assert!(fed.slowest < ON_ITEM_LIMIT, "an on_item took {:?}", fed.slowest);
    assert!(fed.finish < Duration::from_secs(4), "finish took {:?}", fed.finish);
    // Every gesture, in order.
    assert_eq!(gestures.len() as u64, fed.gestures);
    for (k, g) in gestures.iter().enumerate() {
        assert_eq!(g["stroke_id"], 10 + k as u64);
    }
    // Poses were dropped, and said so.
    assert_eq!(end["frames"], fed.frames);
    let dropped = end["dropped_poses_here"].as_u64().unwrap();
    assert!(dropped > 0, "a client that paused {PAUSE:?} lost no pose: {end}");
    assert_eq!(end["dropped_poses"], dropped);
    // The client was there from the first frame: each frame was received or counted.
    assert_eq!(frames.len() as u64 + dropped, fed.frames, "received + dropped = fed");
    // After the pause the client is current again: it gets the last frames, every one.
    let tail: Vec<u64> = (fed.frames - 10..fed.frames).collect();
    assert_eq!(frames[frames.len() - 10..], tail[..], "the last frames fed");
}

#[test]
fn a_client_that_never_reads_does_not_hang_the_exit() {
    let port = free_port();
    let node = ws_node(port, 4);
    let joints = 40;
    let skeleton: Arc<str> = Arc::from(big_skeleton(joints));
    let client = connect(port);
    let started = Instant::now();
    let fed = feed(node, skeleton, joints * 6, Duration::from_millis(1000));
    assert!(fed.slowest < ON_ITEM_LIMIT, "an on_item took {:?}", fed.slowest);
    assert!(fed.finish < Duration::from_secs(4), "finish took {:?}", fed.finish);
    assert!(started.elapsed() < Duration::from_secs(8));
    drop(client);
}

fn read_all(mut client: Client) -> Vec<Value> {
    let mut messages = Vec::new();
    while let Some(m) = next_json(&mut client) {
        messages.push(m);
    }
    messages
}

#[test]
fn a_late_client_gets_the_skeleton_first() {
    let port = free_port();
    let mut node = ws_node(port, 64);
    let skeleton: Arc<str> = Arc::from(SKELETON);
    let mut out = Emitter::new(Vec::new());
    // One client from the start, one that comes after five frames.
    let early = connect(port);
    let early = std::thread::spawn(move || read_all(early));
    for item in motion(&skeleton, SKELETON_CHANNELS, 5) {
        node.on_item(0, item, &mut out).unwrap();
    }
    let client = connect(port);
    let feeder = std::thread::spawn(move || {
        for (k, item) in motion(&skeleton, SKELETON_CHANNELS, 40).into_iter().enumerate().skip(5) {
            node.on_item(0, item, &mut out).unwrap();
            if k == 20 {
                node.on_item(1, gesture(0, frame_time(20)), &mut out).unwrap();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        node.finish(&mut out).unwrap();
    });
    let messages = read_all(client);
    feeder.join().unwrap();
    let (frames, gestures, end) = check_stream(&messages, true);
    assert!(frames.first().is_some_and(|&f| f >= 5), "only frames from when it connected: {frames:?}");
    assert_eq!(frames.last(), Some(&39));
    assert_eq!(gestures.len(), 1);
    assert_eq!(end["frames"], 40);
    let (frames, gestures, _) = check_stream(&early.join().unwrap(), true);
    assert_eq!(frames, (0..40).collect::<Vec<u64>>(), "the first client got every frame");
    assert_eq!(gestures.len(), 1);
}
