//! Helpers to write synthetic WAV files byte by byte.
#![allow(dead_code)]

use std::path::PathBuf;

/// A 16-byte `fmt ` body (no cbSize).
pub fn fmt16(tag: u16, channels: u16, rate: u32, bits: u16) -> Vec<u8> {
    let block_align = channels * bits.div_ceil(8);
    fmt16_align(tag, channels, rate, bits, block_align)
}

pub fn fmt16_align(tag: u16, channels: u16, rate: u32, bits: u16, block_align: u16) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&tag.to_le_bytes());
    b.extend_from_slice(&channels.to_le_bytes());
    b.extend_from_slice(&rate.to_le_bytes());
    b.extend_from_slice(&(rate * block_align as u32).to_le_bytes());
    b.extend_from_slice(&block_align.to_le_bytes());
    b.extend_from_slice(&bits.to_le_bytes());
    b
}

/// An 18-byte `fmt ` body (cbSize = 0).
pub fn fmt18(tag: u16, channels: u16, rate: u32, bits: u16) -> Vec<u8> {
    let mut b = fmt16(tag, channels, rate, bits);
    b.extend_from_slice(&0u16.to_le_bytes());
    b
}

/// A 40-byte WAVE_FORMAT_EXTENSIBLE `fmt ` body.
pub fn fmt_ext(channels: u16, rate: u32, container_bits: u16, valid_bits: u16, mask: u32, subtag: u16) -> Vec<u8> {
    let mut b = fmt16(0xFFFE, channels, rate, container_bits);
    b.extend_from_slice(&22u16.to_le_bytes());
    b.extend_from_slice(&valid_bits.to_le_bytes());
    b.extend_from_slice(&mask.to_le_bytes());
    b.extend_from_slice(&subtag.to_le_bytes());
    b.extend_from_slice(&[0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71]);
    b
}

/// Assemble a RIFF/WAVE file from chunks, adding pad bytes after odd chunks.
pub fn riff(chunks: &[(&[u8; 4], Vec<u8>)]) -> Vec<u8> {
    riff_opts(chunks, true)
}

pub fn riff_opts(chunks: &[(&[u8; 4], Vec<u8>)], pad: bool) -> Vec<u8> {
    let mut body = b"WAVE".to_vec();
    for (id, data) in chunks {
        body.extend_from_slice(*id);
        body.extend_from_slice(&(data.len() as u32).to_le_bytes());
        body.extend_from_slice(data);
        if pad && data.len() % 2 == 1 {
            body.push(0);
        }
    }
    let mut out = b"RIFF".to_vec();
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// Set the declared size of the first chunk with `id` (e.g. to claim more data than present).
pub fn set_chunk_size(file: &mut [u8], id: &[u8; 4], size: u32) {
    let mut pos = 12;
    while pos + 8 <= file.len() {
        let len = u32::from_le_bytes([file[pos + 4], file[pos + 5], file[pos + 6], file[pos + 7]]) as usize;
        if &file[pos..pos + 4] == id {
            file[pos + 4..pos + 8].copy_from_slice(&size.to_le_bytes());
            return;
        }
        pos += 8 + len + (len & 1);
    }
    panic!("chunk not found");
}

pub fn i16s(v: &[i16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}
pub fn i24s(v: &[i32]) -> Vec<u8> {
    v.iter()
        .flat_map(|x| {
            let b = x.to_le_bytes();
            [b[0], b[1], b[2]]
        })
        .collect()
}
pub fn i32s(v: &[i32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}
pub fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}
pub fn f64s(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Write `bytes` to `dir/name` and return the path.
pub fn write(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).expect("write temp file");
    p
}

/// Decode everything with a given block size.
pub fn read_all<R: std::io::Read>(r: &mut ggflow_audio::WavReader<R>, block: usize) -> Vec<f32> {
    let mut out = Vec::new();
    let mut buf = vec![0.0f32; block];
    loop {
        let n = r.read_mono(&mut buf).expect("read_mono");
        if n == 0 {
            break;
        }
        out.extend_from_slice(&buf[..n]);
    }
    out
}
