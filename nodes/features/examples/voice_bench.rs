//! Times the voice LLD stages on a WAV (16 kHz mono).
//! usage: cargo run --release -p ggflow-features --example voice_bench -- IN.wav
use ggflow_features::dsp::formants::FormantLpc;
use ggflow_features::dsp::harmonics::Harmonics;
use ggflow_features::dsp::shs_pitch::{PitchCandidates, ShsPitch, Spectrum60, SHS_LANES};
use ggflow_features::dsp::voice::{voice_lld, JitterShimmer};
use std::time::Instant;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/arctic_a0007.wav").into());
    // At 16 kHz, the rate the voice analyser assumes (a file at another rate is resampled).
    let x = match ggflow_audio::decode_file_mono(&path, 16000) {
        Ok((x, _, _)) => x,
        Err(e) => {
            eprintln!("{e}");
            return;
        }
    };
    let dur = x.len() as f64 / 16000.0;
    let nf = (x.len().saturating_sub(960)) / 160;
    let mut sp = Spectrum60::new();
    let mut shs = ShsPitch::new();
    let mut lpc = FormantLpc::new();
    let mut h = Harmonics::new();
    let mut j = JitterShimmer::new();
    let t = Instant::now();
    for i in 0..nf {
        sp.process(&x[i * 160..i * 160 + 960]);
    }
    let t_spec = t.elapsed().as_secs_f64();
    // SHS runs on batches of frames, as the voice analyser runs it (the spectra's copies are
    // counted in its time)
    let mut mags = vec![vec![0.0f32; sp.mag.len()]; SHS_LANES];
    let mut cands = [PitchCandidates::default(); SHS_LANES];
    let t = Instant::now();
    for i in (0..nf).step_by(SHS_LANES) {
        let k = SHS_LANES.min(nf - i);
        for (j, m) in mags.iter_mut().enumerate().take(k) {
            let f = (i + j) * 160;
            sp.process(&x[f..f + 960]);
            m.copy_from_slice(&sp.mag);
        }
        let refs: Vec<&[f32]> = mags[..k].iter().map(|m| &m[..]).collect();
        shs.process_batch(&refs, &mut cands[..k]);
        std::hint::black_box(&cands);
    }
    let t_shs = t.elapsed().as_secs_f64() - t_spec;
    let t = Instant::now();
    let mut fr = Vec::with_capacity(nf);
    for i in 0..nf {
        fr.push(lpc.process(&x[i * 160..i * 160 + 320]));
    }
    let t_lpc = t.elapsed().as_secs_f64();
    let t = Instant::now();
    for i in 0..nf {
        sp.process(&x[i * 160..i * 160 + 960]);
        std::hint::black_box(h.process(&sp.mag, 150.0, &fr[i].freq));
    }
    let t_h = t.elapsed().as_secs_f64() - t_spec;
    j.push_samples(&x);
    let t = Instant::now();
    for i in 0..nf {
        std::hint::black_box(j.process_frame(i, 150.0));
    }
    let t_j = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let v = voice_lld(&x);
    let t_all = t.elapsed().as_secs_f64();
    println!("{} frames, {:.1} s audio", v.len(), dur);
    for (n, s) in [
        ("spectrum60", t_spec),
        ("shs", t_shs),
        ("lpc formants", t_lpc),
        ("harmonics(all frames)", t_h),
        ("jitter(all frames)", t_j),
        ("voice_lld total", t_all),
    ] {
        println!("{n:24} {:8.2} us/frame  {:8.0}x real time", s / nf as f64 * 1e6, dur / s);
    }
}
