//! `pcm_source`: audio from standard input (or a file) for live use:
//! `arecord -f S16_LE -r 16000 -c 1 -t raw | ggflow run graphs/live.ron`. Headerless PCM in the
//! format the parameters give, or a WAV stream (recognised by its RIFF header, which then gives
//! the format), so that the same live graph also runs on a WAV file (`-i speech.wav`), paced
//! to real time with `--realtime`.

use std::io::{Cursor, Read};
use std::time::{Duration, Instant};

use ggflow_core::{
    BuildContext, ElementType, Emitter, Micros, Node, NodeError, NodeKind, PortSpec, Ports, Produced, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::blocks::BlockEmitter;
use crate::{ForwardOnly, PcmFormat, PcmReader, WavReader};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PcmSourceParams {
    /// Where to read: `-` for standard input, or a file path (raw PCM, or a WAV file).
    pub path: String,
    /// Sample format of raw input: `s16le`, `s24le`, `s32le`, `f32le`, `f64le` or `u8` (a WAV
    /// header overrides it, and the rate and channels).
    pub format: String,
    /// Sample rate of the input in Hz.
    #[schemars(range(min = 1000, max = 384000))]
    pub input_rate: u32,
    /// Interleaved channels of the input (downmixed to mono).
    #[schemars(range(min = 1, max = 64))]
    pub channels: u16,
    /// Resample to this rate in Hz; 0 keeps the input rate.
    #[schemars(range(min = 0, max = 384000))]
    pub sample_rate: u32,
    /// Longest block emitted, in milliseconds (shorter when less input is waiting).
    #[schemars(range(min = 1.0, max = 1000.0))]
    pub block_ms: f64,
}

impl Default for PcmSourceParams {
    fn default() -> Self {
        PcmSourceParams {
            path: "-".into(),
            format: "s16le".into(),
            input_rate: 16000,
            channels: 1,
            sample_rate: 0,
            block_ms: 10.0,
        }
    }
}

type Stream = std::io::Chain<Cursor<Vec<u8>>, Box<dyn Read + Send>>;

enum Input {
    Raw(PcmReader<Stream>),
    Wav(WavReader<ForwardOnly<Stream>>),
}

pub struct PcmSourceNode {
    input: Input,
    blocks: BlockEmitter,
    block: Vec<f32>,
    pace: Option<Instant>,
}

/// Reads up to `n` bytes (fewer only at the end of the stream).
fn read_head(source: &mut dyn Read, n: usize, name: &str) -> Result<Vec<u8>, NodeError> {
    let mut head = vec![0u8; n];
    let mut got = 0;
    while got < n {
        match source.read(&mut head[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(NodeError::io(name, e)),
        }
    }
    head.truncate(got);
    Ok(head)
}

impl NodeKind for PcmSourceNode {
    type Params = PcmSourceParams;
    const KIND: &'static str = "pcm_source";
    const DOC: &'static str =
        "Reads raw PCM (s16le, f32le, ...) or a WAV stream from standard input or a file, downmixed to mono.";
    const INPUT_EXTENSIONS: &'static [&'static str] = &["wav", "wave"];

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![],
            outputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "mono sample blocks")],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        match params.format.parse::<PcmFormat>() {
            Ok(_) => Vec::new(),
            Err(e) => vec![("format", e.to_string())],
        }
    }

    fn build(params: Self::Params, ctx: &BuildContext) -> Result<Self, NodeError> {
        let format = params.format.parse::<PcmFormat>().map_err(NodeError::other)?;
        let (mut source, name): (Box<dyn Read + Send>, String) = if params.path == "-" {
            (Box::new(std::io::stdin()), "<stdin>".into())
        } else {
            let file = std::fs::File::open(&params.path).map_err(|e| NodeError::io(&params.path, e))?;
            (Box::new(file), params.path.clone())
        };
        let head = read_head(source.as_mut(), 4, &name)?;
        let is_wav = head == b"RIFF" || head == b"RF64";
        let stream: Stream = Cursor::new(head).chain(source);
        let (input, input_rate) = if is_wav {
            let reader = WavReader::from_stream(stream, name).map_err(NodeError::other)?;
            let rate = reader.info().sample_rate;
            (Input::Wav(reader), rate)
        } else {
            let reader = PcmReader::new(stream, format, params.input_rate, params.channels)
                .map_err(NodeError::other)?
                .with_name(name);
            (Input::Raw(reader), params.input_rate)
        };
        let rate = if params.sample_rate == 0 { input_rate } else { params.sample_rate };
        let block_len = ((params.block_ms / 1000.0) * f64::from(input_rate)).round().max(1.0) as usize;
        Ok(PcmSourceNode {
            input,
            blocks: BlockEmitter::new(input_rate, rate, block_len)?,
            block: vec![0.0; block_len],
            // A pipe is paced by its writer; a file only when asked.
            pace: (ctx.live && ctx.realtime && params.path != "-").then(Instant::now),
        })
    }
}

impl Node for PcmSourceNode {
    fn produce(&mut self, out: &mut Emitter) -> Result<Produced, NodeError> {
        if let Some(start) = self.pace {
            if let Some(wait) = Duration::from_secs_f64(self.blocks.seconds()).checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let (n, warnings) = match &mut self.input {
            Input::Raw(reader) => {
                (reader.read_mono(&mut self.block).map_err(NodeError::other)?, reader.take_warnings())
            }
            Input::Wav(reader) => {
                (reader.read_mono(&mut self.block).map_err(NodeError::other)?, reader.take_warnings())
            }
        };
        for warning in warnings {
            eprintln!("warning: {warning}");
        }
        self.blocks.deliver(&self.block[..n], out)
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(self.blocks.seconds())
    }
}
