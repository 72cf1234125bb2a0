//! Following a folder that another program fills (`run --watch DIR`): its
//! frame files in natural order as they appear, each once it is complete.
//!
//! A file is complete when its size and modification time have not changed
//! for [`WatchParams::settle`] (a writer that renames a finished file into
//! place is seen after that pause too). Files are taken in natural order:
//! the next one waits until it is complete, and a file that appears later
//! but sorts before those already taken is taken when it appears. The
//! watch ends when the stop flag is set (an interrupt), when no new frame
//! has come for [`WatchParams::timeout`], or when a file named
//! [`END_MARKER`] is in the folder and every frame file before it has been
//! taken.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

/// A file by this name in a watched folder ends the watch once every frame
/// file has been taken.
pub const END_MARKER: &str = "END";

/// How a folder is watched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WatchParams {
    /// How long a file's size and modification time must stay the same
    /// before it is read.
    pub settle: Duration,
    /// How often the folder is listed.
    pub poll: Duration,
    /// End the watch when no new frame file has come for this long (`None`:
    /// wait for the end marker or an interrupt).
    pub timeout: Option<Duration>,
}

impl Default for WatchParams {
    fn default() -> Self {
        WatchParams {
            settle: Duration::from_millis(300),
            poll: Duration::from_millis(50),
            timeout: None,
        }
    }
}

/// What a file looked like when last listed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    len: u64,
    modified: Option<SystemTime>,
    /// Since when it has looked so.
    since: Instant,
}

/// The state of a watched folder.
#[derive(Debug)]
pub struct Watcher {
    dir: PathBuf,
    params: WatchParams,
    stop: Arc<AtomicBool>,
    taken: HashSet<PathBuf>,
    looks: HashMap<PathBuf, Seen>,
    last_frame: Instant,
}

impl Watcher {
    /// A watch of `dir` that ends early when `stop` is set.
    pub fn new(dir: &Path, params: WatchParams, stop: Arc<AtomicBool>) -> Self {
        Watcher {
            dir: dir.to_path_buf(),
            params,
            stop,
            taken: HashSet::new(),
            looks: HashMap::new(),
            last_frame: Instant::now(),
        }
    }

    /// The watched folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The next complete frame file, waiting for it; `None` when the watch
    /// ends (see the module documentation). An unlistable folder is an
    /// error, reported once.
    pub fn next_file(&mut self) -> Option<Result<PathBuf, String>> {
        loop {
            if self.stop.load(Ordering::SeqCst) {
                return None;
            }
            let files = match super::list_frame_files(&self.dir) {
                Ok(f) => f,
                Err(e) => return Some(Err(format!("cannot list directory: {e}"))),
            };
            let next = files.into_iter().find(|f| !self.taken.contains(f));
            match next {
                Some(file) if self.complete(&file) => {
                    self.taken.insert(file.clone());
                    self.looks.remove(&file);
                    self.last_frame = Instant::now();
                    return Some(Ok(file));
                }
                Some(_) => {}
                None if self.dir.join(END_MARKER).exists() => return None,
                None => {}
            }
            if self
                .params
                .timeout
                .is_some_and(|t| self.last_frame.elapsed() >= t)
            {
                return None;
            }
            std::thread::sleep(self.params.poll);
        }
    }

    /// Whether `file` has looked the same for [`WatchParams::settle`]; a
    /// file that vanished is not complete.
    fn complete(&mut self, file: &Path) -> bool {
        let Ok(meta) = std::fs::metadata(file) else {
            return false;
        };
        let now = Seen {
            len: meta.len(),
            modified: meta.modified().ok(),
            since: Instant::now(),
        };
        match self.looks.get(file) {
            Some(was) if was.len == now.len && was.modified == now.modified => {
                was.since.elapsed() >= self.params.settle
            }
            _ => {
                self.looks.insert(file.to_path_buf(), now);
                false
            }
        }
    }
}
