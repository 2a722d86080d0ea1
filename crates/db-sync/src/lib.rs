//! `ggflow db sync`: the gesture database as a differential-dataflow collection of takes.
//!
//! A sync makes `DB.safetensors` hold what a full `ggflow db build` of the corpus directory would
//! write, recomputing only the takes added, changed (FNV-1a checksum of the BVH file) or removed
//! since the last sync:
//!
//! - **State** lives beside the database, in `DB.safetensors.sync.json` (written atomically):
//!   the build options' hash, the database file's header checksum, and per take (in database
//!   order) its file, augmentation variant and fingerprint. The database file itself is the
//!   stored collection: its takes' strokes are read (without their clips), not recomputed, and
//!   it is updated in place ([`DatabaseFile`]): only the takes this sync built are written. A
//!   state that does not match the database (another build wrote it, other options) is not
//!   used: everything is rebuilt.
//! - **The dataflow** (one per sync; timestamps 0 and 1). The stored takes enter at time 0; at
//!   time 1 the removed and changed ones are retracted and the new builds (parsed and segmented
//!   by the caller's per-take builder on whichever worker the take is exchanged to, in any
//!   process) are added. From the collection of takes, differential operators derive what the
//!   database answers queries with, as [`Database::add`] would, over records of one take's values
//!   of one slot (its strokes' values in order: [`SlotValues`]):
//!   - per slot (hand × parameter; `reduce`): the running mean/variance of every stroke and of the
//!     strokes in which that hand is active, accumulated in database order, so that they agree
//!     with a full build to the bit (Welford's update is not associative, so this reduce
//!     recomputes a changed group rather than patching it), and in the same reduce the
//!     normalisation range (the least and the greatest value);
//!   - per speaker and slot (`reduce`) the same statistics, per speaker (`count`) the strokes;
//!   - per slot, the takes' (value, stroke) lists, from which worker 0 sorts the column the rank
//!     matcher walks.
//!
//!   Every output is exchanged to worker 0, which assembles the [`Database`] from them
//!   ([`Database::from_parts`], which checks the columns against the strokes), writes it, then
//!   the state.
//!
//! Takes are ordered as `db build` orders them: within a directory its files by name, then its
//! subdirectories by name; within a file its variants in the order the caller numbers them.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use differential_dataflow::collection::AsCollection;
use differential_dataflow::input::Input as _;
use differential_dataflow::VecCollection;
use ggflow_core::AtomicFile;
use ggflow_corpus::{fingerprint, CorpusError, Fingerprint};
use ggflow_executors::batch::{BatchError, ClusterConfig};
use ggflow_executors::NodePanic;
use ggflow_motion::db::{values12, Database, DatabaseFile, Derived, FileTake, Running, TakeStrokes};
use ggflow_motion::error::MotionError;
use serde::{Deserialize, Serialize};
use timely::dataflow::channels::pact::Exchange;
use timely::dataflow::operators::generic::Operator;
use timely::dataflow::operators::Input as _;
use timely::dataflow::InputHandle;

const FORMAT: &str = "ggflow-db-sync";
/// 2: the database is known by its header checksum (1: by the checksum of the whole file).
const VERSION: u32 = 2;

#[derive(Debug, thiserror::Error)]
pub enum SyncError {
    #[error(transparent)]
    Corpus(#[from] CorpusError),
    #[error(transparent)]
    Motion(#[from] MotionError),
    #[error(transparent)]
    Cluster(#[from] BatchError),
    #[error("{}: {msg}", path.display())]
    Write { path: PathBuf, msg: String },
    /// Every take failed or the corpus has none: the database is left as it was.
    #[error("no take could be built; {} left as it was", .0.display())]
    NoTakeLeft(PathBuf),
    /// Stopped (Ctrl-C) while takes were being built: nothing was written.
    #[error("interrupted: {} and its sync state left as they were", .0.display())]
    Interrupted(PathBuf),
    /// The dataflow's outputs do not fit together (a bug, reported rather than written).
    #[error("db sync: {0}")]
    Inconsistent(String),
}

/// One take to parse and segment: the BVH file and which augmentation variant of it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Job {
    /// Position among this sync's takes (old and new, in database order).
    pub rank: u32,
    pub file: PathBuf,
    /// Index into the caller's variants (0 = the take as recorded).
    pub variant: u32,
}

/// What to sync.
#[derive(Debug, Clone)]
pub struct SyncRequest {
    /// The corpus directory; takes are keyed by their path relative to it.
    pub corpus: PathBuf,
    /// Its BVH files (any order).
    pub files: Vec<PathBuf>,
    /// Per BVH file, the other files its takes are built from (a label file beside it): a take
    /// is rebuilt when any of them changes, appears or goes, as when the BVH does.
    pub companions: BTreeMap<PathBuf, Vec<PathBuf>>,
    /// Takes built from every file (1 + the augmentations).
    pub variants: u32,
    /// A hash of everything else a take's strokes depend on (graph, options): when it differs
    /// from the stored one, every take is rebuilt.
    pub options: String,
    /// The database to write.
    pub output: PathBuf,
    /// Set (by a Ctrl-C handler) to stop: the takes in flight fail and nothing is written, so
    /// an interrupted sync never leaves a database without the takes it did not get to.
    pub stop: Arc<AtomicBool>,
}

/// What a sync did (process 0).
#[derive(Debug, Clone, Default)]
pub struct SyncReport {
    pub added: usize,
    pub changed: usize,
    pub removed: usize,
    pub unchanged: usize,
    /// Takes whose build failed (left out, as `db build` leaves them out), with the reason.
    pub failed: Vec<(PathBuf, String)>,
    /// Why the stored state was not used (`None` when it was).
    pub fresh: Option<String>,
    /// Nothing had changed: the database was not rewritten.
    pub up_to_date: bool,
    pub takes: usize,
    /// Strokes in the database (not counted when up to date: the database is not read).
    pub strokes: usize,
    /// Seconds spent fingerprinting the corpus and reading the state.
    pub plan_s: f64,
    /// Seconds reading the stored database (its takes are the collection at time 0).
    pub load_s: f64,
    /// Seconds in the dataflow (builds of the new takes included).
    pub dataflow_s: f64,
    /// Seconds assembling the database from the dataflow's outputs.
    pub assemble_s: f64,
    /// Seconds serialising and writing the database and the state.
    pub write_s: f64,
    /// The database as assembled from the dataflow (`None` when up to date). The strokes of
    /// takes that were not rebuilt come without their clips (wrists and channels), which stay
    /// in the file as they were; load the file for those.
    pub database: Option<Database>,
}

/// The state file beside `db`.
pub fn state_path(db: &Path) -> PathBuf {
    let name = db.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    db.with_file_name(format!("{name}.sync.json"))
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    format: String,
    version: u32,
    options: String,
    /// The database file as this sync wrote it: its header checksum, which covers every take.
    database: String,
    takes: Vec<StoredTake>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct StoredTake {
    /// Relative to the corpus directory, `/`-separated.
    file: String,
    variant: u32,
    input: Fingerprint,
    /// The files beside it that its build reads (relative to the corpus directory), fingerprinted.
    #[serde(default)]
    companions: Vec<(String, Fingerprint)>,
}

impl StoredTake {
    /// Whether `now` is the same input: the BVH and its companions have the same contents.
    fn same_input(&self, now: &StoredTake) -> bool {
        let sums =
            |t: &StoredTake| t.companions.iter().map(|(f, p)| (f.clone(), p.checksum.clone())).collect::<Vec<_>>();
        self.input.checksum == now.input.checksum && sums(self) == sums(now)
    }
}

/// Orders takes as `db build` lists them: a directory's files (by name) before its
/// subdirectories (by name), variants in order.
type TakeKey = (Vec<(u8, Vec<u8>)>, u32);

fn take_key(rel: &str, variant: u32) -> TakeKey {
    let parts: Vec<&str> = rel.split('/').collect();
    let last = parts.len().saturating_sub(1);
    let order = parts.iter().enumerate().map(|(i, p)| (u8::from(i < last), p.as_bytes().to_vec())).collect();
    (order, variant)
}

fn relative_key(corpus: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(corpus).unwrap_or(file);
    rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/")
}

/// An f64 as a u64 whose unsigned order is `f64::total_cmp`'s (the database's index order).
fn ordered(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | 1 << 63
    }
}

fn unordered(u: u64) -> f64 {
    if u >> 63 == 1 {
        f64::from_bits(u & !(1 << 63))
    } else {
        f64::from_bits(!u)
    }
}

/// One stroke's parameters as the dataflow carries them.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
struct Row {
    /// Active-hands code: 1 left, 2 right, 3 both.
    active: u8,
    vals: [Option<u64>; 12],
}

impl Row {
    fn active_in(&self, slot: usize) -> bool {
        self.active & if slot < 6 { 1 } else { 2 } != 0
    }
}

/// Where a take's clips come from when the database is assembled.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
enum TakeData {
    /// The n-th take of the stored database (only process 0 has it).
    Stored(u32),
    /// A one-take database file's bytes, built on some worker.
    Built(Vec<u8>),
}

#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
struct TakeRecord {
    speaker: String,
    data: TakeData,
    rows: Vec<Row>,
}

fn record(take: &TakeStrokes, data: TakeData) -> TakeRecord {
    let rows = take
        .strokes
        .iter()
        .map(|s| Row { active: s.active.code(), vals: values12(s).map(|v| v.map(ordered)) })
        .collect();
    TakeRecord { speaker: take.take.speaker.clone(), data, rows }
}

/// One take's values of one parameter slot, in stroke order: value ([`ordered`] bits), stroke
/// within the take, whether that hand is active. The dataflow carries a take's values of a slot
/// as one record, so that it handles takes × slots (1,344 records for 112 takes), not values
/// (20,500): the statistics depend on every value all the same.
type SlotValues = Vec<(u64, u32, bool)>;

/// A slot's values of one take: take rank and its values.
type Value = (u32, SlotValues);

/// A collection's updates: record and count.
type Updates<D> = Vec<(D, isize)>;

/// A running statistic as the dataflow carries it (f64 bits: differential data is `Ord`).
type RunBits = (u64, u64, u64);

fn run_bits(r: &Running) -> RunBits {
    (r.n, r.mean.to_bits(), r.m2.to_bits())
}

fn run_of(b: RunBits) -> Running {
    Running { n: b.0, mean: f64::from_bits(b.1), m2: f64::from_bits(b.2) }
}

/// Welford over a group's values in (take, stroke) order, i.e. database order: every stroke, and
/// the strokes where that hand is active.
fn welford(input: &[(&Value, isize)]) -> (RunBits, RunBits) {
    let (mut all, mut active) = (Running::default(), Running::default());
    for ((_, values), r) in input {
        for _ in 0..*r {
            for &(v, _, act) in values {
                all.push(unordered(v));
                if act {
                    active.push(unordered(v));
                }
            }
        }
    }
    (run_bits(&all), run_bits(&active))
}

/// A slot's statistics (every stroke, the active ones) and range (least, greatest [`ordered`] bits).
type SlotStats = ((RunBits, RunBits), (u64, u64));

/// [`welford`], and the range of the values ([`ordered`] bits: the least and the greatest).
fn welford_range(input: &[(&Value, isize)]) -> SlotStats {
    let values = || input.iter().flat_map(|((_, values), _)| values.iter().map(|&(v, _, _)| v));
    (welford(input), (values().min().unwrap_or_default(), values().max().unwrap_or_default()))
}

/// What worker 0 gathers: every output collection's updates.
#[derive(Default)]
struct Gathered {
    takes: Updates<(u32, TakeData)>,
    failures: Updates<(u32, PathBuf, String)>,
    stats: Updates<(u8, SlotStats)>,
    speaker_stats: Updates<((String, u8), (RunBits, RunBits))>,
    speaker_strokes: Updates<(String, isize)>,
    columns: Updates<(u8, Value)>,
}

/// Sends a collection's updates to worker 0, which appends them to `into`.
fn gather<'s, D>(
    c: VecCollection<'s, u32, D, isize>,
    into: Rc<RefCell<Gathered>>,
    pick: fn(&mut Gathered) -> &mut Vec<(D, isize)>,
) where
    D: differential_dataflow::ExchangeData,
{
    c.inner.sink(Exchange::new(|_: &(D, u32, isize)| 0), "Gather", move |(input, _)| {
        input.for_each(|_, data| {
            let mut g = into.borrow_mut();
            pick(&mut g).extend(data.drain(..).map(|(d, _, r)| (d, r)));
        });
    });
}

/// The final collection from its updates: records with their net count, zero counts dropped.
fn consolidate<D: Ord>(mut updates: Vec<(D, isize)>) -> Vec<(D, isize)> {
    updates.sort_by(|a, b| a.0.cmp(&b.0));
    let mut out: Vec<(D, isize)> = Vec::with_capacity(updates.len());
    for (d, r) in updates {
        match out.last_mut() {
            Some(last) if last.0 == d => last.1 += r,
            _ => out.push((d, r)),
        }
    }
    out.retain(|x| x.1 != 0);
    out
}

/// Process 0's plan: the stored collection, the retractions and the builds.
struct Plan {
    /// The stored database, to be updated in place (`None`: written whole).
    file: Option<DatabaseFile>,
    /// Its takes, without their clips.
    stored: Vec<Option<TakeStrokes>>,
    /// (rank, index into `stored`) of every stored take.
    stored_ranks: Vec<(u32, u32)>,
    /// Stored takes to retract (indexes into `stored_ranks`).
    retract: Vec<usize>,
    jobs: Vec<Job>,
    /// Per rank, what the state records for the take once built.
    keys: Vec<StoredTake>,
    report: SyncReport,
    request: SyncRequest,
}

/// Why a stored state is not used: it does not apply (the reason; everything is built again),
/// or another sync is updating the database (an error).
enum Refused {
    Stale(String),
    Busy(MotionError),
}

impl From<String> for Refused {
    fn from(why: String) -> Self {
        Refused::Stale(why)
    }
}

impl From<&str> for Refused {
    fn from(why: &str) -> Self {
        Refused::Stale(why.to_string())
    }
}

/// The state of the last sync, if it applies: same format and options, and the database file
/// still the one it wrote (its header checksum); with the database file, opened.
fn load_state(request: &SyncRequest) -> Result<(State, DatabaseFile), Refused> {
    let path = state_path(&request.output);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err("first sync".into()),
        Err(e) => return Err(format!("{}: {e}", path.display()).into()),
    };
    let state: State = serde_json::from_str(&text)
        .map_err(|e| Refused::Stale(format!("{}: not a sync state ({e})", path.display())))?;
    if state.format != FORMAT || state.version != VERSION {
        return Err(format!("{}: format {} version {}", path.display(), state.format, state.version).into());
    }
    if state.options != request.options {
        return Err("the build options differ from the last sync's".into());
    }
    let file = match DatabaseFile::open(&request.output) {
        Ok(f) => f,
        // another sync is updating it: building everything afresh beside it would undo its work
        Err(e @ MotionError::Busy { .. }) => return Err(Refused::Busy(e)),
        Err(e) => return Err(e.to_string().into()),
    };
    if file.checksum() != state.database {
        return Err(format!("{} was written by something else since the last sync", request.output.display()).into());
    }
    if file.len() != state.takes.len() {
        return Err(format!("{} does not hold the takes its sync state lists", request.output.display()).into());
    }
    let keys: Vec<TakeKey> = state.takes.iter().map(|t| take_key(&t.file, t.variant)).collect();
    if keys.windows(2).any(|w| w[0] >= w[1]) {
        return Err(format!("{}: the takes are not in database order", path.display()).into());
    }
    Ok((state, file))
}

/// The stored database's takes, without their clips: what the dataflow derives from.
fn load_stored(file: &DatabaseFile) -> Result<Vec<TakeStrokes>, String> {
    (0..file.len()).map(|i| file.outline(i).map_err(|e| e.to_string())).collect()
}

fn plan(request: SyncRequest) -> Result<Plan, SyncError> {
    let t0 = Instant::now();
    let (state, fresh) = match load_state(&request) {
        Ok(s) => (Some(s), None),
        Err(Refused::Stale(why)) => (None, Some(why)),
        Err(Refused::Busy(e)) => return Err(e.into()),
    };
    let mut plan = plan_from(request, state.as_ref().map(|s| &s.0), fresh)?;
    plan.report.plan_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    // The stored takes are read only when something changed, and only what the dataflow derives
    // from; a database that does not read back is built afresh.
    if let Some((_, file)) = state.filter(|_| !plan.report.up_to_date) {
        match load_stored(&file) {
            Ok(takes) => {
                plan.stored = takes.into_iter().map(Some).collect();
                plan.file = Some(file);
            }
            Err(why) => plan = plan_from(plan.request, None, Some(why))?,
        }
    }
    plan.report.load_s = t1.elapsed().as_secs_f64();
    Ok(plan)
}

/// The sync from `state` (the takes the stored database holds; `None`: none) to the corpus.
fn plan_from(request: SyncRequest, state: Option<&State>, fresh: Option<String>) -> Result<Plan, SyncError> {
    let mut report = SyncReport { fresh, ..SyncReport::default() };
    let old: Vec<StoredTake> = state.map(|s| s.takes.clone()).unwrap_or_default();
    let known: BTreeMap<&str, &Fingerprint> = old
        .iter()
        .flat_map(|t| {
            std::iter::once((t.file.as_str(), &t.input)).chain(t.companions.iter().map(|(f, p)| (f.as_str(), p)))
        })
        .collect();
    // Every take of this sync, old and new, in database order.
    // per take: its index in the stored database, what the state will record, its file now
    type Slot = (Option<u32>, Option<StoredTake>, Option<PathBuf>);
    let mut slots: BTreeMap<TakeKey, Slot> = BTreeMap::new();
    for (i, t) in old.iter().enumerate() {
        slots.entry(take_key(&t.file, t.variant)).or_default().0 = Some(i as u32);
    }
    for file in &request.files {
        let rel = relative_key(&request.corpus, file);
        let print = |f: &Path, rel: &str| fingerprint(f, known.get(rel).copied());
        let companions: Result<Vec<(String, Fingerprint)>, CorpusError> = request
            .companions
            .get(file)
            .into_iter()
            .flatten()
            .map(|c| {
                let rel = relative_key(&request.corpus, c);
                print(c, &rel).map(|p| (rel, p))
            })
            .collect();
        let (input, companions) = match print(file, &rel).and_then(|i| Ok((i, companions?))) {
            Ok(f) => f,
            Err(e) => {
                report.failed.push((file.clone(), e.to_string()));
                continue;
            }
        };
        for variant in 0..request.variants.max(1) {
            let slot = slots.entry(take_key(&rel, variant)).or_default();
            slot.1 =
                Some(StoredTake { file: rel.clone(), variant, input: input.clone(), companions: companions.clone() });
            slot.2 = Some(file.clone());
        }
    }
    let mut plan = Plan {
        file: None,
        stored: Vec::new(),
        stored_ranks: Vec::new(),
        retract: Vec::new(),
        jobs: Vec::new(),
        keys: Vec::new(),
        report,
        request,
    };
    for (rank, (_, (was, now, file))) in slots.into_iter().enumerate() {
        let rank = rank as u32;
        if let Some(i) = was {
            plan.stored_ranks.push((rank, i));
        }
        let same = matches!((was, &now), (Some(i), Some(n)) if old[i as usize].same_input(n));
        match (was, &now, file) {
            (Some(_), Some(_), _) if same => plan.report.unchanged += 1,
            (Some(_), Some(n), Some(file)) => {
                plan.retract.push(plan.stored_ranks.len() - 1);
                plan.jobs.push(Job { rank, file, variant: n.variant });
                plan.report.changed += 1;
            }
            (Some(_), _, _) => {
                plan.retract.push(plan.stored_ranks.len() - 1);
                plan.report.removed += 1;
            }
            (None, Some(n), Some(file)) => {
                plan.jobs.push(Job { rank, file, variant: n.variant });
                plan.report.added += 1;
            }
            (None, _, _) => {}
        }
        plan.keys.push(now.unwrap_or_else(|| StoredTake {
            file: String::new(),
            variant: 0,
            input: Fingerprint { size: 0, modified_ns: 0, checksum: String::new() },
            companions: Vec::new(),
        }));
    }
    plan.report.up_to_date = plan.report.fresh.is_none() && plan.jobs.is_empty() && plan.retract.is_empty();
    Ok(plan)
}

/// Runs one take's build and turns its one-take database into the dataflow's record.
fn build_record<F>(build: &F, job: &Job) -> Result<(u32, TakeRecord), (u32, PathBuf, String)>
where
    F: Fn(&Job) -> Result<Vec<u8>, String>,
{
    let fail = |msg: String| (job.rank, job.file.clone(), msg);
    let bytes = match catch_unwind(AssertUnwindSafe(|| build(job))) {
        Ok(Ok(b)) => b,
        Ok(Err(e)) => return Err(fail(e)),
        Err(payload) => return Err(fail(NodePanic::from_payload(&*payload).to_string())),
    };
    let db = Database::from_bytes(&bytes, &job.file.display().to_string()).map_err(|e| fail(e.to_string()))?;
    let mut takes = db.into_takes();
    match (takes.pop(), takes.is_empty()) {
        (Some(take), true) => Ok((job.rank, record(&take, TakeData::Built(bytes)))),
        _ => Err(fail("the per-take build did not give exactly one take".into())),
    }
}

/// Syncs `request.output` with the corpus. Every process of `cluster` calls this with the same
/// builder; `request` is used on process 0 only (the others build what they are sent), which
/// alone returns a report. `build` runs one take's pipeline and returns the one-take database
/// file's bytes (what `db build` merges), or why it failed; it is called on worker threads.
pub fn sync<F>(request: SyncRequest, cluster: &ClusterConfig, build: F) -> Result<Option<SyncReport>, SyncError>
where
    F: Fn(&Job) -> Result<Vec<u8>, String> + Send + Sync + 'static,
{
    cluster.check()?;
    let leader = cluster.processes.as_ref().is_none_or(|(_, p, _)| *p == 0);
    // A leader whose plan fails still joins the cluster (with nothing to do), so that its peers,
    // which wait for it, end too; the error is returned after.
    let (plan, failed) = match leader.then(|| plan(request)) {
        Some(Ok(p)) => (Some(p), None),
        Some(Err(e)) => (None, Some(e)),
        None => (None, None),
    };
    let plan = Arc::new(Mutex::new(plan));
    let build = Arc::new(build);
    let guards = timely::execute_from_args(cluster.timely_args().into_iter(), move |worker| {
        let index = worker.index();
        let peers = worker.peers() as u64;
        let plan = if index == 0 { plan.lock().ok().and_then(|mut p| p.take()) } else { None };
        let started = Instant::now();
        let gathered = Rc::new(RefCell::new(Gathered::default()));
        let mut jobs_in: InputHandle<u32, timely::container::CapacityContainerBuilder<Vec<Job>>> = InputHandle::new();
        let build = Arc::clone(&build);
        let g = Rc::clone(&gathered);
        let mut takes_in = worker.dataflow::<u32, _, _>(|scope| {
            let (takes_in, stored) = scope.new_collection::<(u32, TakeRecord), isize>();
            let built = scope
                .input_from(&mut jobs_in)
                .unary(Exchange::new(move |j: &Job| u64::from(j.rank) % peers), "BuildTake", move |_, _| {
                    move |input, output| {
                        input.for_each(|time, data| {
                            let t = time.least().copied().unwrap_or_default();
                            let mut session = output.session(&time);
                            for job in data.drain(..) {
                                session.give((build_record(&*build, &job), t, 1isize));
                            }
                        });
                    }
                })
                .as_collection();
            let takes = built.clone().flat_map(|r| r.ok()).concat(stored);
            gather(built.flat_map(|r| r.err()), Rc::clone(&g), |g| &mut g.failures);
            // per take and slot: (slot, speaker, (rank, its values))
            let slots = takes.clone().flat_map(|(rank, rec)| {
                (0..12u8)
                    .map(|k| {
                        let values: SlotValues = rec
                            .rows
                            .iter()
                            .enumerate()
                            .filter_map(|(i, row)| {
                                row.vals[k as usize].map(|v| (v, i as u32, row.active_in(k as usize)))
                            })
                            .collect();
                        (k, rec.speaker.clone(), (rank, values))
                    })
                    .filter(|(_, _, (_, values))| !values.is_empty())
                    .collect::<Vec<_>>()
            });
            let values = slots.clone().map(|(k, _, value)| (k, value));
            gather(values.clone().reduce(|_, input, out| out.push((welford_range(input), 1))), Rc::clone(&g), |g| {
                &mut g.stats
            });
            gather(values, Rc::clone(&g), |g| &mut g.columns);
            let by_speaker = slots.map(|(k, speaker, value)| ((speaker, k), value));
            gather(by_speaker.reduce(|_, input, out| out.push((welford(input), 1))), Rc::clone(&g), |g| {
                &mut g.speaker_stats
            });
            let strokes = takes.clone().explode(|(_, rec)| std::iter::once((rec.speaker, rec.rows.len() as isize)));
            gather(strokes.count(), Rc::clone(&g), |g| &mut g.speaker_strokes);
            gather(takes.map(|(rank, rec)| (rank, rec.data)), g, |g| &mut g.takes);
            takes_in
        });
        if let Some(p) = &plan {
            for &(rank, i) in &p.stored_ranks {
                if let Some(Some(t)) = p.stored.get(i as usize) {
                    takes_in.update((rank, record(t, TakeData::Stored(i))), 1);
                }
            }
        }
        takes_in.advance_to(1);
        jobs_in.advance_to(1);
        if let Some(p) = &plan {
            for &r in &p.retract {
                let (rank, i) = p.stored_ranks[r];
                if let Some(Some(t)) = p.stored.get(i as usize) {
                    takes_in.update((rank, record(t, TakeData::Stored(i))), -1);
                }
            }
            for job in &p.jobs {
                jobs_in.send(job.clone());
            }
        }
        takes_in.close();
        jobs_in.close();
        while worker.step_or_park(None) {}
        let dataflow_s = started.elapsed().as_secs_f64();
        plan.map(|p| {
            let g = std::mem::take(&mut *gathered.borrow_mut());
            finish(p, g, dataflow_s)
        })
    })
    .map_err(|e| SyncError::Cluster(BatchError::Cluster(e)))?;
    let results = guards.join();
    if let Some(e) = failed {
        return Err(e);
    }
    let mut report = None;
    for r in results {
        match r {
            Ok(Some(r)) => report = Some(r?),
            Ok(None) => {}
            Err(e) => return Err(SyncError::Cluster(BatchError::Cluster(e))),
        }
    }
    Ok(report)
}

/// Worker 0: the database from the dataflow's outputs, written with its state.
fn finish(mut plan: Plan, g: Gathered, dataflow_s: f64) -> Result<SyncReport, SyncError> {
    let t0 = Instant::now();
    let mut report = std::mem::take(&mut plan.report);
    report.dataflow_s = dataflow_s;
    for ((rank, file, msg), _) in consolidate(g.failures) {
        // counted once, as failed: a take that was there before is retracted all the same
        if plan.stored_ranks.binary_search_by_key(&rank, |r| r.0).is_ok() {
            report.changed = report.changed.saturating_sub(1);
        } else {
            report.added = report.added.saturating_sub(1);
        }
        report.failed.push((file, msg));
    }
    if plan.request.stop.load(Ordering::Relaxed) {
        return Err(SyncError::Interrupted(plan.request.output.clone()));
    }
    if report.up_to_date {
        report.takes = report.unchanged;
        return Ok(report);
    }
    let bad = |m: String| SyncError::Inconsistent(m);
    let mut takes = Vec::new();
    let mut entries = Vec::new();
    let mut state_takes = Vec::new();
    // rank → (first stroke id)
    let mut first_id: BTreeMap<u32, u32> = BTreeMap::new();
    let mut strokes = 0u32;
    for ((rank, data), r) in consolidate(g.takes) {
        if r != 1 {
            return Err(bad(format!("take {rank} is in the collection {r} times")));
        }
        let take = match data {
            TakeData::Stored(i) => {
                entries.push(FileTake::Stored(i as usize));
                plan.stored
                    .get_mut(i as usize)
                    .and_then(Option::take)
                    .ok_or_else(|| bad(format!("no stored take {i}")))?
            }
            TakeData::Built(bytes) => {
                let file = plan.keys.get(rank as usize).map(|k| k.file.clone()).unwrap_or_default();
                let take = Database::from_bytes(&bytes, &file)?
                    .into_takes()
                    .pop()
                    .ok_or_else(|| bad(format!("{file}: no take")))?;
                entries.push(FileTake::New(Box::new(take.clone())));
                take
            }
        };
        first_id.insert(rank, strokes);
        strokes += take.strokes.len() as u32;
        state_takes.push(plan.keys.get(rank as usize).cloned().ok_or_else(|| bad(format!("no key for take {rank}")))?);
        takes.push(take);
    }
    if takes.is_empty() {
        return Err(SyncError::NoTakeLeft(plan.request.output.clone()));
    }
    let mut derived = Derived { sorted: vec![Vec::new(); 12], ..Derived::default() };
    for ((k, ((all, active), (lo, hi))), _) in consolidate(g.stats) {
        derived.all[k as usize] = run_of(all);
        derived.active[k as usize] = run_of(active);
        derived.range[k as usize] = Some((unordered(lo), unordered(hi)));
    }
    for t in &takes {
        // a speaker whose takes have no stroke is listed, as `Database::add` lists it
        derived.speakers.entry(t.take.speaker.clone()).or_default();
    }
    for ((speaker, n), _) in consolidate(g.speaker_strokes) {
        derived.speakers.entry(speaker).or_default().strokes = n as usize;
    }
    for (((speaker, k), (all, active)), _) in consolidate(g.speaker_stats) {
        let acc = derived.speakers.entry(speaker).or_default();
        acc.all[k as usize] = run_of(all);
        acc.active[k as usize] = run_of(active);
    }
    // Per slot, (value, stroke id) sorted; ids follow takes, strokes within them.
    let mut columns: Vec<Vec<(u64, u32)>> = vec![Vec::new(); 12];
    for ((k, (rank, values)), _) in consolidate(g.columns) {
        let id =
            first_id.get(&rank).ok_or_else(|| bad(format!("column entry of a take not in the database ({rank})")))?;
        columns[k as usize].extend(values.iter().map(|&(v, i, _)| (v, id + i)));
    }
    for (k, mut column) in columns.into_iter().enumerate() {
        column.sort_unstable();
        derived.sorted[k] = column.into_iter().map(|(_, id)| id).collect();
    }
    let db = Database::from_parts(takes, derived)?;
    report.assemble_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    report.takes = db.takes().len();
    report.strokes = db.len();
    let output = &plan.request.output;
    // Only the takes added or changed are written, with the header; a first sync writes the file
    // whole, as `db build` does.
    let database = match plan.file.as_mut() {
        Some(file) => {
            file.update(entries)?;
            file.checksum().to_string()
        }
        None => {
            db.save(output)?;
            DatabaseFile::open(output)?.checksum().to_string()
        }
    };
    let state = State {
        format: FORMAT.into(),
        version: VERSION,
        options: plan.request.options.clone(),
        database,
        takes: state_takes,
    };
    let path = state_path(output);
    let text =
        serde_json::to_vec_pretty(&state).map_err(|e| SyncError::Write { path: path.clone(), msg: e.to_string() })?;
    write_atomic(&path, &text)?;
    report.write_s = t1.elapsed().as_secs_f64();
    report.database = Some(db);
    Ok(report)
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SyncError> {
    let fail = |msg: String| SyncError::Write { path: path.to_path_buf(), msg };
    let mut file = AtomicFile::create(path).map_err(|e| fail(e.to_string()))?;
    file.writer().write_all(bytes).map_err(|e| fail(e.to_string()))?;
    file.commit().map_err(|e| fail(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    use ggflow_motion::augment::Augmentation;
    use ggflow_motion::db::{BuildConfig, Stroke, Take};
    use ggflow_motion::params::GestureParams;
    use ggflow_motion::segment::ActiveHands;
    use ggflow_motion::skeleton::Units;

    /// A take made from a file that holds a number: its strokes' values follow from it, some
    /// missing, hands active in turn; the speaker is the file's directory.
    fn fake_take(path: &Path, variant: u32) -> TakeStrokes {
        let seed: f64 = std::fs::read_to_string(path).ok().and_then(|t| t.trim().parse().ok()).unwrap_or(0.0);
        let k = (seed as usize % 5) + variant as usize;
        let strokes = (0..k)
            .map(|i| {
                let v = (seed * 0.37 + i as f64 * 0.113).sin();
                let gp = GestureParams {
                    velocity: Some(v),
                    initial_acceleration: Some(v * v),
                    path_length: if i % 3 == 0 { None } else { Some(1.0 - v) },
                    major_axis_length: Some((v * 3.0).round() / 3.0),
                    arm_swivel: Some(10.0 + v),
                    hand_opening: None,
                };
                let active = [ActiveHands::Left, ActiveHands::Right, ActiveHands::Both][i % 3];
                Stroke {
                    take: 0,
                    start_frame: i * 10,
                    end_frame: i * 10 + 3,
                    active,
                    left: gp,
                    right: GestureParams { arm_swivel: Some(-v), ..gp },
                    wrists: vec![[v as f32; 6]; 3],
                    channels: vec![seed as f32; 3],
                }
            })
            .collect();
        let dir = path.parent().and_then(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned());
        let cfg = BuildConfig::default();
        let take = Take {
            name: format!("{}+{variant}", path.display()),
            speaker: dir.unwrap_or_default(),
            skeleton: "test".into(),
            units: Units::Centimetres,
            fps: 30.0,
            frames: 100,
            duration_s: 3.0 + seed,
            num_channels: 1,
            hierarchy: String::new(),
            missing_roles: Vec::new(),
            augmentation: Augmentation::default(),
            params: cfg.params,
            source: cfg.source,
            rest_pose: Vec::new(),
            joint_speed_limits: Vec::new(),
            idle_spans: Vec::new(),
            idle: Vec::new(),
            audio: None,
        };
        TakeStrokes { take, strokes }
    }

    fn fake_build(job: &Job) -> Result<Vec<u8>, String> {
        if std::fs::read_to_string(&job.file).map_err(|e| e.to_string())?.contains("corrupt") {
            return Err(format!("{}: corrupt", job.file.display()));
        }
        Database::from_takes([fake_take(&job.file, job.variant)]).to_bytes().map_err(|e| e.to_string())
    }

    fn files(dir: &Path) -> Vec<PathBuf> {
        let mut out = Vec::new();
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                out.extend(files(&p));
            } else {
                out.push(p);
            }
        }
        out
    }

    /// The database `db build` would give: takes in build order, indexes by `Database::add`.
    fn full_build(corpus: &Path, variants: u32) -> Database {
        let mut fs = files(corpus);
        fs.sort_by_key(|f| take_key(&relative_key(corpus, f), 0));
        let takes = fs
            .iter()
            .flat_map(|f| (0..variants).map(move |v| (f, v)))
            .filter(|(f, v)| fake_build(&Job { rank: 0, file: f.to_path_buf(), variant: *v }).is_ok())
            .map(|(f, v)| fake_take(f, v));
        Database::from_takes(takes)
    }

    /// A sync of `corpus` into `db`, two variants per file, stopped when `stop` is set.
    fn request(corpus: &Path, db: &Path, stop: Arc<AtomicBool>) -> SyncRequest {
        SyncRequest {
            corpus: corpus.to_path_buf(),
            files: files(corpus),
            companions: BTreeMap::new(),
            variants: 2,
            options: "test".into(),
            output: db.to_path_buf(),
            stop,
        }
    }

    fn sync_dir(corpus: &Path, db: &Path, workers: usize) -> SyncReport {
        let request = request(corpus, db, Arc::default());
        sync(request, &ClusterConfig { workers, processes: None }, fake_build).unwrap().unwrap()
    }

    fn assert_same(report: &SyncReport, corpus: &Path, db: &Path) {
        let want = full_build(corpus, 2);
        let got = report.database.as_ref().expect("a database was assembled");
        // what the dataflow derived, not what loading the file recomputes
        assert_eq!(got.derived(), want.derived());
        assert_eq!(got.info(), want.info());
        let params =
            |d: &Database| d.strokes().iter().map(|s| (s.take, s.start_frame, values12(s))).collect::<Vec<_>>();
        assert_eq!(params(got), params(&want));
        // The file holds what a build writes; updated in place, it keeps its takes' ids, so it
        // is compared as read back (and numbered afresh).
        assert_eq!(Database::load(db).unwrap().to_bytes().unwrap(), want.to_bytes().unwrap());
    }

    #[test]
    fn the_dataflow_derives_what_add_derives_through_changes() {
        let dir = tempfile::tempdir().unwrap();
        let corpus = dir.path().join("corpus");
        for (rel, seed) in [("b/t1", 1), ("b/t2", 7), ("a/t3", 3), ("t0", 12), ("a/c/t4", 5), ("b/t5", 9)] {
            let p = corpus.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, seed.to_string()).unwrap();
        }
        let db = dir.path().join("db.safetensors");
        for workers in [1, 3] {
            let _ = std::fs::remove_file(state_path(&db));
            let r = sync_dir(&corpus, &db, workers);
            assert_eq!((r.added, r.unchanged, r.removed, r.changed), (12, 0, 0, 0));
            assert!(r.fresh.is_some());
            assert_same(&r, &corpus, &db);
        }
        let r = sync_dir(&corpus, &db, 2);
        assert!(r.up_to_date && r.unchanged == 12 && r.database.is_none(), "{r:?}");
        // one removed, one changed (another speaker's values), one added, one corrupt
        std::fs::remove_file(corpus.join("b/t2")).unwrap();
        std::fs::write(corpus.join("a/t3"), "4").unwrap();
        std::fs::write(corpus.join("a/t6"), "11").unwrap();
        std::fs::write(corpus.join("t0"), "corrupt").unwrap();
        let r = sync_dir(&corpus, &db, 2);
        assert_eq!((r.added, r.changed, r.removed, r.unchanged), (2, 2, 2, 6), "{r:?}");
        assert_eq!(r.failed.len(), 2, "{r:?}");
        assert!(r.failed.iter().all(|(f, m)| f.ends_with("t0") && m.contains("corrupt")), "{r:?}");
        assert_same(&r, &corpus, &db);
        // stopped: nothing is written, the next sync finds the same state
        std::fs::write(corpus.join("a/t6"), "2").unwrap();
        let before = std::fs::read(&db).unwrap();
        let e = sync(
            request(&corpus, &db, Arc::new(AtomicBool::new(true))),
            &ClusterConfig { workers: 2, processes: None },
            fake_build,
        )
        .unwrap_err();
        assert!(matches!(e, SyncError::Interrupted(_)), "{e}");
        assert_eq!(std::fs::read(&db).unwrap(), before);
        let r = sync_dir(&corpus, &db, 2);
        assert_eq!((r.added, r.changed, r.removed, r.unchanged), (0, 2, 0, 8), "{r:?}");
        assert_same(&r, &corpus, &db);
        // a database that someone else rewrote is not trusted: everything is built again
        Database::new().save(&db).unwrap();
        let r = sync_dir(&corpus, &db, 1);
        assert!(r.fresh.as_deref().is_some_and(|w| w.contains("written by something else")), "{r:?}");
        assert_same(&r, &corpus, &db);
    }

    #[test]
    fn a_database_another_sync_is_updating_is_left_alone() {
        let dir = tempfile::tempdir().unwrap();
        let corpus = dir.path().join("corpus");
        std::fs::create_dir_all(&corpus).unwrap();
        std::fs::write(corpus.join("t1"), "1").unwrap();
        std::fs::write(corpus.join("t2"), "2").unwrap();
        let db = dir.path().join("db.safetensors");
        sync_dir(&corpus, &db, 1);
        std::fs::write(corpus.join("t2"), "3").unwrap();
        let before = std::fs::read(&db).unwrap();
        let held = DatabaseFile::open(&db).unwrap();
        let e = sync(request(&corpus, &db, Arc::default()), &ClusterConfig { workers: 1, processes: None }, fake_build)
            .unwrap_err();
        assert!(matches!(e, SyncError::Motion(MotionError::Busy { .. })), "{e}");
        assert!(e.to_string().contains("another process has it open to update it"), "{e}");
        assert_eq!(std::fs::read(&db).unwrap(), before, "not rebuilt beside the other sync");
        drop(held);
        let r = sync_dir(&corpus, &db, 1);
        assert_eq!((r.changed, r.unchanged), (2, 2), "{r:?}");
    }

    #[test]
    fn ordered_bits_sort_as_total_cmp() {
        let vs = [-f64::INFINITY, -3.5, -0.0, 0.0, 1e-300, 2.0, f64::INFINITY];
        for w in vs.windows(2) {
            assert!(ordered(w[0]) < ordered(w[1]), "{} {}", w[0], w[1]);
            assert_eq!(w[0].total_cmp(&w[1]), ordered(w[0]).cmp(&ordered(w[1])));
        }
        for v in vs {
            assert_eq!(unordered(ordered(v)).to_bits(), v.to_bits());
        }
    }

    #[test]
    fn takes_sort_files_before_subdirectories() {
        let mut keys = vec![take_key("b/a.bvh", 0), take_key("z.bvh", 1), take_key("z.bvh", 0), take_key("a/x.bvh", 0)];
        keys.sort();
        assert_eq!(
            keys,
            vec![take_key("z.bvh", 0), take_key("z.bvh", 1), take_key("a/x.bvh", 0), take_key("b/a.bvh", 0)]
        );
    }
}
