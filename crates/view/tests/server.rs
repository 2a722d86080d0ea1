//! The view server without a browser: its inputs are checked before it listens, it answers the
//! page's requests, and the pitch lane finds the F0 of a signal of known pitch.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use ggflow_test_support::{pcm16, write_wav};
use ggflow_view::{pitch::pitch_lane, Server, ViewConfig, ViewError};

const BVH: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 90 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Spine\n\t{\n\t\tOFFSET 0 10 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 15 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.033333\n0 90 0 0 0 0 0 0 0\n0 90 0 10 0 0 5 0 0\n";

/// A glottal-like pulse train at `f0` Hz through one resonance, 16 kHz, `seconds` long.
fn voiced(f0: f64, seconds: f64) -> Vec<i16> {
    let rate = 16000.0;
    let n = (seconds * rate) as usize;
    let period = rate / f0;
    let (r, w) = (0.97f64, 2.0 * std::f64::consts::PI * 700.0 / rate);
    let (a1, a2) = (2.0 * r * w.cos(), -r * r);
    let (mut y1, mut y2) = (0.0, 0.0);
    (0..n)
        .map(|i| {
            let pulse = if (i as f64 % period) < 1.0 { 1.0 } else { 0.0 };
            let y = pulse + a1 * y1 + a2 * y2;
            y2 = y1;
            y1 = y;
            pcm16((0.02 * y) as f32)
        })
        .collect()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

fn get(addr: std::net::SocketAddr, request: &str) -> (String, Vec<u8>) {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.write_all(request.as_bytes()).expect("send");
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).expect("read");
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").expect("a head");
    (String::from_utf8_lossy(&raw[..split]).into_owned(), raw[split + 4..].to_vec())
}

#[test]
fn serves_the_page_and_every_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bvh = write(dir.path(), "a.bvh", BVH);
    let wav = dir.path().join("a.wav");
    write_wav(&wav, 16000, 1, &voiced(150.0, 1.0));
    let timeline = write(
        dir.path(),
        "a.timeline.json",
        r#"{"format":"ggflow-timeline","version":1,"gestures":[{"start_s":0.1,"end_s":0.5,"duration_s":0.4}]}"#,
    );
    let config =
        ViewConfig { motions: vec![bvh.clone(), bvh], audio: Some(wav), timeline: Some(timeline), live: None, port: 0 };
    let server = Server::bind(&config).expect("bind");
    let addr = server.local_addr().expect("addr");
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let serving = std::thread::spawn(move || server.run(&flag));

    let (head, body) = get(addr, "GET / HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    assert!(String::from_utf8_lossy(&body).contains("/app.js"));
    let (_, body) = get(addr, "GET /session HTTP/1.1\r\n\r\n");
    let session: serde_json::Value = serde_json::from_slice(&body).expect("json");
    assert_eq!(session["motions"].as_array().map(Vec::len), Some(2));
    assert_eq!(session["audio"], "/audio");
    let (_, body) = get(addr, "GET /motion/1 HTTP/1.1\r\n\r\n");
    assert_eq!(body, BVH.as_bytes());
    let (head, body) = get(addr, "GET /audio HTTP/1.1\r\n\r\n");
    assert!(head.contains("audio/wav") && body.starts_with(b"RIFF"), "{head}");
    let (_, body) = get(addr, "GET /vendor.js HTTP/1.1\r\n\r\n");
    assert!(String::from_utf8_lossy(&body).contains("BVH"), "three.js and its BVH loader are embedded");
    let (head, _) = get(addr, "GET /motion/2 HTTP/1.1\r\n\r\n");
    assert!(head.starts_with("HTTP/1.1 404"), "{head}");
    let (head, _) = get(addr, "POST / HTTP/1.1\r\n\r\n");
    assert!(head.starts_with("HTTP/1.1 405"), "{head}");
    let huge = format!("GET / HTTP/1.1\r\nX: {}\r\n\r\n", "a".repeat(20_000));
    let (head, _) = get(addr, &huge);
    assert!(head.starts_with("HTTP/1.1 431"), "{head}");

    stop.store(true, Ordering::Relaxed);
    serving.join().expect("join").expect("served");
}

#[test]
fn bad_inputs_are_errors_that_name_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bvh = write(dir.path(), "a.bvh", BVH);
    let broken = write(dir.path(), "broken.bvh", "HIERARCHY\nROOT Hips\n{\n");
    let not_timeline = write(dir.path(), "t.json", r#"{"gestures": []}"#);
    let no_times = write(dir.path(), "u.json", r#"{"format":"ggflow-timeline","gestures":[{"start_s":1}]}"#);
    let not_wav = write(dir.path(), "x.wav", "not a wav");
    let base = ViewConfig { motions: vec![bvh.clone()], ..Default::default() };
    let load = |c: ViewConfig| ggflow_view::Session::load(&c).err().map(|e| e.to_string()).unwrap_or_default();

    let e = load(ViewConfig { motions: vec![bvh.clone(), broken], ..base.clone() });
    assert!(e.contains("broken.bvh"), "{e}");
    let e = load(ViewConfig { timeline: Some(not_timeline), ..base.clone() });
    assert!(e.contains("t.json") && e.contains("ggflow-timeline"), "{e}");
    let e = load(ViewConfig { timeline: Some(no_times), ..base.clone() });
    assert!(e.contains("gestures[0]") && e.contains("end_s"), "{e}");
    let e = load(ViewConfig { audio: Some(not_wav), ..base.clone() });
    assert!(e.contains("x.wav"), "{e}");
    let e = load(ViewConfig { audio: Some(dir.path().join("missing.wav")), ..base.clone() });
    assert!(e.contains("missing.wav"), "{e}");
    for bad in ["http://127.0.0.1:9001", "ws://127.0.0.1", "ws://:9001", "ws://127.0.0.1:99999"] {
        let err = ggflow_view::Session::load(&ViewConfig { live: Some(bad.into()), ..base.clone() }).err();
        assert!(matches!(err, Some(ViewError::LiveAddress(_))), "{bad}: {err:?}");
    }
    assert!(ggflow_view::Session::load(&ViewConfig { live: Some("ws://127.0.0.1:9001".into()), ..base }).is_ok());
}

#[test]
fn the_pitch_lane_finds_a_known_f0() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = dir.path().join("tone.wav");
    let mut samples = vec![0i16; 4000];
    samples.extend(voiced(140.0, 0.6));
    samples.extend(vec![0i16; 4000]);
    samples.extend(voiced(220.0, 0.6));
    samples.extend(vec![0i16; 4000]);
    write_wav(&wav, 16000, 1, &samples);
    let lane = pitch_lane(&wav).expect("lane");
    assert!((lane.duration_s - samples.len() as f64 / 16000.0).abs() < 1e-9);
    assert_eq!(lane.f0.len(), (lane.duration_s / 0.01).floor() as usize);
    let median = |from: f64, to: f64| {
        let mut v: Vec<f32> =
            lane.f0[(from / 0.01) as usize..(to / 0.01) as usize].iter().copied().filter(|&x| x > 0.0).collect();
        v.sort_by(f32::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    assert!((median(0.35, 0.75) - 140.0).abs() < 3.0, "{}", median(0.35, 0.75));
    assert!((median(1.45, 1.85) - 220.0).abs() < 4.0, "{}", median(1.45, 1.85));
    assert!(lane.f0[..20].iter().all(|&x| x == 0.0), "silence is unvoiced");
}
