//! Whether two gesture database files hold the same database: every take, stroke and clip, in
//! the same order. A file `db sync` updated in place keeps its takes' ids and lists the space
//! it freed, so its bytes differ from a `db build` of the same corpus; read back and written
//! whole, they are the same bytes. Used by `benches/db_sync.sh`.
//!
//!     same_database A.safetensors B.safetensors   # exit 0: the same; 1: they differ

use std::process::ExitCode;

use ggflow_motion::db::Database;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [a, b] = args.as_slice() else {
        eprintln!("usage: same_database A.safetensors B.safetensors");
        return ExitCode::from(2);
    };
    let whole = |path: &str| Database::load(path).and_then(|db| db.to_bytes());
    match (whole(a), whole(b)) {
        (Ok(x), Ok(y)) if x == y => ExitCode::SUCCESS,
        (Ok(_), Ok(_)) => ExitCode::from(1),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("{e}");
            ExitCode::from(2)
        }
    }
}
