//! Minimal WAV loading for the examples and tests: hound, with a fallback for IEEE-float
//! files whose `fmt ` chunk lacks the extension field (hound rejects those).
#![allow(dead_code)]

/// Reads a WAV file as mono f32 in [-1, 1] (channels averaged) and its sample rate.
pub fn read_mono(path: &str) -> Result<(Vec<f32>, u32), Box<dyn std::error::Error>> {
    match hound::WavReader::open(path) {
        Ok(r) => {
            let spec = r.spec();
            let ch = spec.channels.max(1) as usize;
            let inter: Vec<f32> = match spec.sample_format {
                hound::SampleFormat::Float => r.into_samples::<f32>().collect::<Result<_, _>>()?,
                hound::SampleFormat::Int => {
                    let scale = (1i64 << (spec.bits_per_sample.max(1) - 1)) as f32;
                    r.into_samples::<i32>().map(|s| s.map(|v| v as f32 / scale)).collect::<Result<_, _>>()?
                }
            };
            Ok((mix(&inter, ch), spec.sample_rate))
        }
        Err(e) => read_float_fallback(path).map_err(|e2| format!("{path}: {e}; fallback: {e2}").into()),
    }
}

fn mix(inter: &[f32], ch: usize) -> Vec<f32> {
    if ch == 1 {
        return inter.to_vec();
    }
    inter.chunks(ch).map(|c| c.iter().sum::<f32>() / ch as f32).collect()
}

fn read_float_fallback(path: &str) -> Result<(Vec<f32>, u32), Box<dyn std::error::Error>> {
    let b = std::fs::read(path)?;
    if b.len() < 12 || &b[0..4] != b"RIFF" || &b[8..12] != b"WAVE" {
        return Err("not a RIFF/WAVE file".into());
    }
    let u16le = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
    let u32le = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    let mut pos = 12;
    let (mut fmt, mut ch, mut sr, mut bits) = (0u16, 1u16, 0u32, 0u16);
    while pos + 8 <= b.len() {
        let id = &b[pos..pos + 4];
        let len = u32le(pos + 4) as usize;
        let body = pos + 8;
        if id == b"fmt " && body + 16 <= b.len() {
            fmt = u16le(body);
            ch = u16le(body + 2).max(1);
            sr = u32le(body + 4);
            bits = u16le(body + 14);
        } else if id == b"data" {
            let end = (body + len).min(b.len());
            let data = &b[body..end];
            let inter: Vec<f32> = match (fmt, bits) {
                (3, 32) => data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect(),
                (3, 64) => data
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]) as f32)
                    .collect(),
                (1, 16) => data.chunks_exact(2).map(|c| i16::from_le_bytes([c[0], c[1]]) as f32 / 32768.0).collect(),
                _ => return Err(format!("unsupported format {fmt}/{bits}").into()),
            };
            return Ok((mix(&inter, ch as usize), sr));
        }
        pos = body + len + (len & 1);
    }
    Err("no data chunk".into())
}

/// On-CPU time of the calling thread in seconds (Linux `/proc/thread-self/schedstat`;
/// 0 where unavailable). Used for speed figures on a shared machine.
pub fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(0.0, |ns| ns * 1e-9)
}
