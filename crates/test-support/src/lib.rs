//! What ggflow's tests, benches and examples share, so each is done one way:
//!
//! * **The shared data folder** (not part of the repository): `$GGFLOW_DATA` when set, else
//!   `../shared/data` relative to the workspace root ([`data_dir`]). Tests read it, never
//!   write it. A test that needs it asks [`shared_data`] or [`shared_file`], which print the
//!   skip reason and give `None` when it is absent, so the test returns early and passes:
//!
//!   ```no_run
//!   // #[test]
//!   fn decodes_the_paired_take() {
//!       let Some(wav) = ggflow_test_support::shared_file("paired/zeggs-067/067_Speech_2_x_1_0.wav") else {
//!           return; // printed: SKIP decodes_the_paired_take: no shared data at ... (set GGFLOW_DATA)
//!       };
//!       // ... read `wav`
//!   }
//!   ```
//! * **WAV files for tests** ([`write_wav`]): 16-bit PCM or 32-bit float, any channel count
//!   and rate, usually into a `tempfile::tempdir()`.
//! * **A seeded RNG** ([`Lcg`]): the small LCG the tests and benches use for reproducible
//!   synthetic inputs (the same sequence on every platform).
//! * [`workspace_root`], and [`thread_cpu_seconds`] for speed figures.
//!
//! Use it only as a `[dev-dependency]` (`ggflow-test-support.workspace = true`).

use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// The environment variable naming the shared data folder.
pub const DATA_ENV: &str = "GGFLOW_DATA";

/// The workspace root (the folder of the top-level `Cargo.toml`), the same for every crate:
/// found from this crate's place in it (`crates/test-support`) when it was compiled.
pub fn workspace_root() -> PathBuf {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    root.canonicalize().unwrap_or_else(|_| root.to_path_buf())
}

/// The shared data folder: `$GGFLOW_DATA` if set (and not empty), else `../shared/data`
/// relative to the [`workspace_root`]. Whether it exists is not checked (see
/// [`shared_data`]); an existing folder is returned canonicalized.
pub fn data_dir() -> PathBuf {
    data_dir_from(std::env::var_os(DATA_ENV))
}

fn data_dir_from(var: Option<OsString>) -> PathBuf {
    let dir = match var.filter(|v| !v.is_empty()) {
        Some(v) => PathBuf::from(v),
        None => {
            let root = workspace_root();
            match root.parent() {
                Some(parent) => parent.join("shared/data"),
                None => root.join("../shared/data"),
            }
        }
    };
    dir.canonicalize().unwrap_or(dir)
}

/// The shared data folder when it exists and holds every path in `needs` (relative to it,
/// e.g. `["speech"]` or `["paired/zeggs-067"]`; `&[]` asks for the folder only). Otherwise
/// prints the skip reason naming the missing path and the variable, as
/// `SKIP <test>: no shared data at <path> (set GGFLOW_DATA)`, and returns `None`:
///
/// ```no_run
/// let Some(data) = ggflow_test_support::shared_data(&["speech"]) else { return };
/// let wav = data.join("speech/arctic/arctic_a0007.wav");
/// ```
pub fn shared_data(needs: &[&str]) -> Option<PathBuf> {
    let dir = data_dir();
    let missing =
        if dir.is_dir() { needs.iter().map(|n| dir.join(n)).find(|p| !p.exists()) } else { Some(dir.clone()) };
    match missing {
        None => Some(dir),
        Some(path) => {
            skip(format_args!("no shared data at {} (set {DATA_ENV})", path.display()));
            None
        }
    }
}

/// `rel` (a file or folder) inside the shared data folder when it exists; otherwise prints
/// the skip reason (as [`shared_data`]) and returns `None`.
pub fn shared_file(rel: &str) -> Option<PathBuf> {
    shared_data(&[rel]).map(|dir| dir.join(rel))
}

/// Prints `SKIP <test>: <reason>` on stderr, for a test that returns early for another
/// reason than the data (a missing tool, say). `<test>` is the running test's name (the
/// name of the test thread), else the program's.
pub fn skip(reason: impl std::fmt::Display) {
    eprintln!("SKIP {}: {reason}", current_test());
}

/// The running test's name: libtest names each test's thread after it. Elsewhere (an
/// example, a thread a test spawned) the executable's name, without cargo's hash suffix.
fn current_test() -> String {
    if let Some(name) = std::thread::current().name().filter(|n| *n != "main") {
        return name.to_string();
    }
    let exe = std::env::current_exe().ok();
    let stem = exe.as_deref().and_then(Path::file_stem).map(|s| s.to_string_lossy().into_owned());
    let stem = stem.unwrap_or_else(|| "test".into());
    match stem.rsplit_once('-') {
        Some((name, hash)) if hash.len() == 16 && hash.bytes().all(|b| b.is_ascii_hexdigit()) => name.to_string(),
        _ => stem,
    }
}

/// Every `*.wav` (any case) below `dir`, recursively, sorted; empty when `dir` is absent.
pub fn wav_files(dir: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for p in entries.flatten().map(|e| e.path()) {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("wav")) {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, &mut out);
    out.sort();
    out
}

/// A sample type [`write_wav`] can write: `i16` (16-bit PCM) or `f32` (32-bit IEEE float).
pub trait WavSample: hound::Sample + Copy + sealed::Sealed {
    #[doc(hidden)]
    const FORMAT: (hound::SampleFormat, u16);
}

impl WavSample for i16 {
    const FORMAT: (hound::SampleFormat, u16) = (hound::SampleFormat::Int, 16);
}

impl WavSample for f32 {
    const FORMAT: (hound::SampleFormat, u16) = (hound::SampleFormat::Float, 32);
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for i16 {}
    impl Sealed for f32 {}
}

/// Writes `interleaved` samples (frame by frame, `channels` per frame) as a WAV file at
/// `rate` Hz: 16-bit PCM for `i16` samples, 32-bit float for `f32`. For a test's temporary
/// input, write into a `tempfile::tempdir()`. Panics on failure (the file cannot be created,
/// `channels` is 0 or the sample count not a multiple of it).
///
/// ```no_run
/// let dir = std::env::temp_dir();
/// let tone: Vec<i16> = (0..16000).map(|i| ggflow_test_support::pcm16(0.5 * (i as f32 * 0.1).sin())).collect();
/// ggflow_test_support::write_wav(dir.join("tone.wav"), 16000, 1, &tone);
/// ```
pub fn write_wav<S: WavSample>(path: impl AsRef<Path>, rate: u32, channels: u16, interleaved: &[S]) {
    let path = path.as_ref();
    assert!(
        channels > 0 && interleaved.len().is_multiple_of(channels as usize),
        "{}: {channels} channels",
        path.display()
    );
    let (sample_format, bits_per_sample) = S::FORMAT;
    let spec = hound::WavSpec { channels, sample_rate: rate, bits_per_sample, sample_format };
    let mut w = hound::WavWriter::create(path, spec).unwrap_or_else(|e| panic!("create {}: {e}", path.display()));
    for &s in interleaved {
        w.write_sample(s).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    }
    w.finalize().unwrap_or_else(|e| panic!("finalize {}: {e}", path.display()));
}

/// A sample in [-1, 1] as 16-bit PCM: clamped, scaled by 32767, truncated toward zero.
pub fn pcm16(x: f32) -> i16 {
    (x.clamp(-1.0, 1.0) * 32767.0) as i16
}

/// Knuth's MMIX linear congruential generator (`state = state · 6364136223846793005 +
/// 1442695040888963407`, mod 2⁶⁴): the seeded RNG of the tests and benches. Cheap and the
/// same on every platform; its low bits are weak, so the outputs use the high ones. Not for
/// anything that needs good randomness (the nodes use `ggflow_core::rng::SplitMix64`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lcg(u64);

impl Lcg {
    const MUL: u64 = 6364136223846793005;
    const INC: u64 = 1442695040888963407;

    /// Starts from state `state` (the first output is the state one step on).
    pub const fn new(state: u64) -> Self {
        Lcg(state)
    }

    /// Starts one step past `seed` (as `Lcg::new(seed)` with one output discarded).
    pub const fn seeded(seed: u64) -> Self {
        Lcg(seed.wrapping_mul(Self::MUL).wrapping_add(Self::INC))
    }

    /// Steps and returns the new state (all 64 bits; prefer the high ones).
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(Self::MUL).wrapping_add(Self::INC);
        self.0
    }

    /// Uniform in [0, 1), from the top 53 bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [0, 1), from the top 24 bits.
    pub fn uniform_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Standard normal (Box–Muller, the cosine branch: two [`unit`](Self::unit) draws per value).
    pub fn normal(&mut self) -> f64 {
        let (a, b) = (self.unit().max(1e-12), self.unit());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// On-CPU time of the calling thread in seconds (Linux `/proc/thread-self/schedstat`; 0 where
/// unavailable), for speed figures on a shared machine.
pub fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(0.0, |ns| ns * 1e-9)
}

/// Runs every process of a multi-process command on 127.0.0.1 at once: `command()` each time,
/// given `--processes N --process I --hostfile F` (a hostfile of free local ports written in
/// `dir`), stderr captured; waits for all and returns their outputs, process 0 first.
pub fn run_processes(
    dir: &Path,
    processes: usize,
    command: impl Fn() -> std::process::Command,
) -> Vec<std::process::Output> {
    let ports: Vec<u16> = (0..processes)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port())
        .collect();
    let hostfile = dir.join("hosts");
    std::fs::write(&hostfile, ports.iter().map(|p| format!("127.0.0.1:{p}\n")).collect::<String>()).unwrap();
    let children: Vec<_> = (0..processes)
        .map(|p| {
            command()
                .args(["--processes", &processes.to_string(), "--process", &p.to_string(), "--hostfile"])
                .arg(&hostfile)
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    children.into_iter().map(|c| c.wait_with_output().unwrap()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_dir_is_the_variable_else_beside_the_workspace() {
        assert_eq!(data_dir_from(Some("/nonexistent/x".into())), PathBuf::from("/nonexistent/x"));
        let root = workspace_root();
        assert!(root.join("Cargo.toml").is_file() && root.join("crates/test-support").is_dir());
        let default = data_dir_from(None);
        assert_eq!(default, data_dir_from(Some("".into())));
        let beside = root.parent().unwrap().join("shared/data");
        assert_eq!(default, beside.canonicalize().unwrap_or(beside));
    }

    #[test]
    fn the_skip_reason_names_the_test() {
        assert_eq!(current_test(), "tests::the_skip_reason_names_the_test");
        let from_thread = std::thread::spawn(current_test).join().unwrap();
        assert_eq!(from_thread, "ggflow_test_support");
    }

    #[test]
    fn writes_mono_and_stereo_pcm_and_float() {
        let dir = std::env::temp_dir().join(format!("ggflow-test-support-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let pcm: Vec<i16> = [0.0f32, 0.5, -1.0, 2.0].iter().map(|&x| pcm16(x)).collect();
        assert_eq!(pcm, [0, 16383, -32767, 32767]);
        write_wav(dir.join("a.wav"), 16000, 1, &pcm);
        write_wav(dir.join("b.wav"), 44100, 2, &[0.25f32, -0.25, 0.5, -0.5]);
        let a = hound::WavReader::open(dir.join("a.wav")).unwrap();
        assert_eq!((a.spec().channels, a.spec().sample_rate, a.spec().bits_per_sample), (1, 16000, 16));
        assert_eq!(a.into_samples::<i16>().map(Result::unwrap).collect::<Vec<_>>(), pcm);
        let b = hound::WavReader::open(dir.join("b.wav")).unwrap();
        assert_eq!((b.spec().channels, b.spec().sample_format), (2, hound::SampleFormat::Float));
        assert_eq!(b.into_samples::<f32>().map(Result::unwrap).collect::<Vec<_>>(), [0.25, -0.25, 0.5, -0.5]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn lcg_sequences_are_fixed() {
        // The raw state sequence: seeded(s) is new(s) one step on.
        let mut a = Lcg::new(7);
        let first = a.next_u64();
        assert_eq!(first, 7u64.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407));
        assert_eq!(Lcg::seeded(7), Lcg::new(first));
        let mut r = Lcg::new(42);
        for _ in 0..1000 {
            let (u, f, n) = (r.unit(), r.uniform_f32(), r.normal());
            assert!((0.0..1.0).contains(&u) && (0.0..1.0).contains(&f) && n.is_finite());
        }
    }
}
