//! Writes a corpus of BVH takes for `benches/db_sync.sh`: every given take as recorded and in
//! augmented variants (mirrored or not × 7 time warps × 2 spatial scales = 28 takes each; the
//! augmentation is the one `db build --mirror --time-warp --scale` applies), one directory per
//! source take (its speaker).
//!
//! `cargo run --release -p ggflow-db-sync --example variant_corpus -- OUT_DIR TAKE.bvh...`
use ggflow_motion::augment::{apply, Augmentation};
use ggflow_motion::bvh::Bvh;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let Some((out, takes)) = args.split_first().filter(|(_, t)| !t.is_empty()) else {
        eprintln!("usage: variant_corpus OUT_DIR TAKE.bvh...");
        return ExitCode::FAILURE;
    };
    let mut written = 0;
    for take in takes {
        match variants(take, out) {
            Ok(n) => written += n,
            Err(e) => {
                eprintln!("{}: {e}", take.display());
                return ExitCode::FAILURE;
            }
        }
    }
    println!("{written} takes in {}", out.display());
    ExitCode::SUCCESS
}

fn variants(take: &Path, out: &Path) -> Result<usize, String> {
    let bvh = Bvh::read(take).map_err(|e| e.to_string())?;
    let stem = take.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let dir = out.join(&stem);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut n = 0;
    for mirror in [false, true] {
        for time_warp in [0.8, 0.85, 0.9, 1.0, 1.1, 1.2, 1.3] {
            for scale in [1.0, 0.9] {
                let aug = Augmentation { mirror, time_warp, scale };
                let b = if aug.is_identity() { bvh.clone() } else { apply(&bvh, &aug).map_err(|e| e.to_string())? };
                let name = format!("{stem}_m{}_w{time_warp}_s{scale}.bvh", u8::from(mirror));
                b.write(dir.join(name)).map_err(|e| e.to_string())?;
                n += 1;
            }
        }
    }
    Ok(n)
}
