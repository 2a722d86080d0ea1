//! The WAV reader (nodes/audio: sniff, chunk walker, decoder): as `ggflow run` reads a file
//! (seekable) and as the live source reads stdin (forward only), every sample to the end.
#![no_main]

use std::io::Cursor;

use ggflow_audio::{sniff, WavReader};
use ggflow_fuzz::shown;
use libfuzzer_sys::fuzz_target;

fn drain<R: std::io::Read>(reader: Result<WavReader<R>, ggflow_audio::AudioError>) {
    let mut r = match reader {
        Ok(r) => r,
        Err(e) => {
            shown(e);
            return;
        }
    };
    let _ = r.frames_available();
    let mut block = vec![0.0f32; 1024];
    loop {
        match r.read_mono(&mut block) {
            Ok(0) => break,
            Ok(_) => {}
            Err(e) => {
                shown(e);
                break;
            }
        }
    }
    for w in r.take_warnings() {
        shown(w);
    }
}

fuzz_target!(|data: &[u8]| {
    let _ = sniff::detect(data).is_audio();
    drain(WavReader::new(Cursor::new(data), "fuzz.wav"));
    drain(WavReader::from_stream(data, "<stdin>"));
});
