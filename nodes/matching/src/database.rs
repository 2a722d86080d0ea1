//! Opening gesture databases. Several nodes of one graph (the matcher and the synthesiser)
//! read the same database; it is loaded once and shared while any of them holds it.

use std::path::Path;
use std::sync::{Arc, Mutex, Weak};

use ggflow_core::NodeError;
use ggflow_motion::db::Database;

/// The name that selects the embedded default library.
pub const DEFAULT: &str = ggflow_library::DEFAULT_DB_NAME;

static OPEN: Mutex<Vec<(String, Weak<Database>)>> = Mutex::new(Vec::new());

/// Opens `spec`: a database file, or `default` (or empty) for the embedded library.
pub fn open(spec: &str) -> Result<Arc<Database>, NodeError> {
    let key = if spec.is_empty() { DEFAULT } else { spec };
    let mut open = OPEN.lock().map_err(|_| NodeError::Bug("database table poisoned".into()))?;
    open.retain(|(_, weak)| weak.strong_count() > 0);
    if let Some(db) = open.iter().find(|(k, _)| k == key).and_then(|(_, w)| w.upgrade()) {
        return Ok(db);
    }
    let db = if key == DEFAULT {
        ggflow_library::default_database().map_err(NodeError::other)?
    } else {
        if !Path::new(key).exists() {
            return Err(NodeError::input(format!("{key}: no such gesture database (build one with `ggflow db build`)")));
        }
        Database::load(key).map_err(NodeError::other)?
    };
    if db.is_empty() {
        return Err(NodeError::input(format!("{key}: the gesture database has no strokes")));
    }
    let db = Arc::new(db);
    open.push((key.to_string(), Arc::downgrade(&db)));
    Ok(db)
}
