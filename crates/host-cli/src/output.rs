//! Output guards: what every command checks before it runs, so that nothing it writes can lose
//! or corrupt a file.
//!
//! [`Outputs::claim`] takes a command's output paths and its input paths and, before any work
//! is done:
//!
//! - refuses an output that is the same file as an input — the same canonical path (symbolic
//!   links and `..` resolved) or, on Unix, the same file identity (device and inode: a hard
//!   link), or one output named twice;
//! - takes an exclusive advisory lock per output (`flock(2)` through `File::try_lock` on a
//!   lock file `.NAME.lock` beside it, holding the holder's process id and command line), so
//!   that a second `tscal` writing the same output stops at once with an error naming the
//!   first;
//! - under that lock, refuses an output that exists unless `--force` was given.
//!
//! The writes themselves go through [`tscal_dataset::write_atomic`] (temporary file, sync,
//! rename), so a killed process never leaves a partial file. The locks are released, and the
//! lock files removed, when the [`Outputs`] is dropped.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Why a command refuses to write its outputs.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output is one of the command's inputs: writing it would destroy the input.
    #[error(
        "{}: the output is the same file as the input {}{}; choose another output path",
        output.display(),
        input.display(),
        if *hard_link { " (a hard link to it)" } else { "" }
    )]
    SameAsInput {
        /// The output path as given.
        output: PathBuf,
        /// The input path as given.
        input: PathBuf,
        /// Whether the two paths differ but name one file (a hard link).
        hard_link: bool,
    },
    /// Two outputs of one command are the same file: the second would replace the first.
    #[error(
        "{} and {} are the same file; give each output its own path",
        first.display(),
        second.display()
    )]
    SameOutputTwice {
        /// The first output.
        first: PathBuf,
        /// The second output.
        second: PathBuf,
    },
    /// The output exists and `--force` was not given.
    #[error("{} exists; --force replaces it", path.display())]
    Exists {
        /// The output.
        path: PathBuf,
    },
    /// Another process holds the output's lock: it is writing the same output right now.
    #[error(
        "{} is being written by another process ({holder}); wait for it to finish or stop it",
        path.display()
    )]
    Busy {
        /// The output.
        path: PathBuf,
        /// Who holds the lock, as its lock file says (`pid 1234: tscal calibrate sensor …`).
        holder: String,
    },
    /// The lock file could not be created, locked or written (permissions, a missing
    /// directory, a file system without locks).
    #[error("{}: cannot lock the output: {source}", path.display())]
    Lock {
        /// The lock file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
}

/// The outputs a command holds: their locks are released, and their lock files removed, when
/// this is dropped.
#[derive(Debug)]
#[must_use = "the locks are released when the claim is dropped"]
pub struct Outputs {
    #[expect(dead_code, reason = "held for its Drop, which releases the locks")]
    locks: Vec<Lock>,
}

impl Outputs {
    /// Checks and locks `outputs` against `inputs` (see the module's documentation). An input
    /// that does not exist is not compared (its own error comes when it is read). Refuses an
    /// existing output unless `force`; a directory that will hold outputs must exist before.
    pub fn claim(outputs: &[&Path], inputs: &[&Path], force: bool) -> Result<Self, OutputError> {
        let input_ids: Vec<(&Path, Identity)> = inputs
            .iter()
            .filter_map(|&input| Identity::of(input).map(|id| (input, id)))
            .collect();
        let mut output_ids: Vec<(&Path, Identity)> = Vec::new();
        for &output in outputs {
            let Some(id) = Identity::of(output) else {
                // The directory does not exist: the write will name it.
                continue;
            };
            for (input, input_id) in &input_ids {
                if let Some(hard_link) = id.same_as(input_id) {
                    return Err(OutputError::SameAsInput {
                        output: output.to_owned(),
                        input: (*input).to_owned(),
                        hard_link,
                    });
                }
            }
            if let Some((first, _)) = output_ids.iter().find(|(_, o)| id.same_as(o).is_some()) {
                return Err(OutputError::SameOutputTwice {
                    first: (*first).to_owned(),
                    second: output.to_owned(),
                });
            }
            output_ids.push((output, id));
        }
        let mut locks = Vec::with_capacity(outputs.len());
        for &output in outputs {
            locks.push(Lock::take(output)?);
            if !force && std::fs::symlink_metadata(output).is_ok() {
                return Err(OutputError::Exists {
                    path: output.to_owned(),
                });
            }
        }
        Ok(Self { locks })
    }
}

/// Whether two paths name one file (the same canonical path, or a hard link), whether or not
/// it exists yet.
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (Identity::of(a), Identity::of(b)) {
        (Some(a), Some(b)) => a.same_as(&b).is_some(),
        _ => false,
    }
}

/// Writes one output atomically ([`tscal_dataset::write_atomic`]), replacing what is there:
/// the command claimed it first ([`Outputs::claim`]), which is where `--force` is checked.
pub fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use anyhow::Context;
    tscal_dataset::write_atomic(path, bytes, tscal_dataset::Replace::Existing)
        .with_context(|| format!("writing {}", path.display()))
}

/// What makes two paths the same file: the canonical path (of the file, or of its directory
/// and its name when it does not exist yet) and, for an existing file on Unix, its device and
/// inode.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Identity {
    canonical: PathBuf,
    inode: Option<(u64, u64)>,
}

impl Identity {
    /// `None` when neither the file nor its directory exists.
    fn of(path: &Path) -> Option<Self> {
        if let Ok(canonical) = std::fs::canonicalize(path) {
            let inode = std::fs::metadata(path).ok().and_then(|m| inode_of(&m));
            return Some(Self { canonical, inode });
        }
        let name = path.file_name()?;
        let dir = match path.parent() {
            Some(dir) if !dir.as_os_str().is_empty() => dir,
            _ => Path::new("."),
        };
        Some(Self {
            canonical: std::fs::canonicalize(dir).ok()?.join(name),
            inode: None,
        })
    }

    /// `Some(false)` for the same path, `Some(true)` for the same file under two paths (a hard
    /// link), `None` for different files.
    fn same_as(&self, other: &Self) -> Option<bool> {
        if self.canonical == other.canonical {
            Some(false)
        } else if self.inode.is_some() && self.inode == other.inode {
            Some(true)
        } else {
            None
        }
    }
}

#[cfg(unix)]
fn inode_of(metadata: &std::fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((metadata.dev(), metadata.ino()))
}

#[cfg(not(unix))]
fn inode_of(_metadata: &std::fs::Metadata) -> Option<(u64, u64)> {
    None
}

/// An exclusive advisory lock on one output, held through its lock file.
#[derive(Debug)]
struct Lock {
    path: PathBuf,
    file: File,
}

impl Lock {
    /// The lock file of `output`: `.NAME.lock` in the same directory.
    fn path_of(output: &Path) -> PathBuf {
        let mut name = std::ffi::OsString::from(".");
        name.push(output.file_name().unwrap_or_default());
        name.push(".lock");
        output.with_file_name(name)
    }

    fn take(output: &Path) -> Result<Self, OutputError> {
        let path = Self::path_of(output);
        let io = |source| OutputError::Lock {
            path: path.clone(),
            source,
        };
        loop {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    return Err(OutputError::Busy {
                        path: output.to_owned(),
                        holder: holder_of(&mut file),
                    });
                }
                Err(TryLockError::Error(source)) => return Err(io(source)),
            }
            // The holder before us removes the lock file before it unlocks; if we opened the
            // file before it was removed, we hold a lock on a file nobody else will see: open
            // the path again.
            if !is_open_at(&file, &path) {
                continue;
            }
            file.set_len(0).map_err(io)?;
            file.rewind().map_err(io)?;
            let command: Vec<String> = std::env::args().collect();
            // One write, so that a reader sees the whole line or nothing.
            let line = format!("pid {}: {}\n", std::process::id(), command.join(" "));
            file.write_all(line.as_bytes()).map_err(io)?;
            return Ok(Self { path, file });
        }
    }
}

/// Who holds a lock, as its lock file says: the line the holder writes just after taking it
/// (waited for a moment if it is not there yet).
fn holder_of(file: &mut File) -> String {
    for _ in 0..20 {
        let mut text = String::new();
        if file.rewind().is_ok() && file.read_to_string(&mut text).is_ok() && text.ends_with('\n') {
            return text.trim_end().to_owned();
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    "a process that has not yet said who it is".to_owned()
}

impl Drop for Lock {
    fn drop(&mut self) {
        // Removed while still locked (the lock goes with the file descriptor, after this), so
        // a process that opens the path next creates a new lock file.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Whether the open `file` is the one at `path` now.
#[cfg(unix)]
fn is_open_at(file: &File, path: &Path) -> bool {
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => inode_of(&a) == inode_of(&b),
        _ => false,
    }
}

/// Elsewhere an open file cannot be removed, so the file at the path is the one opened.
#[cfg(not(unix))]
fn is_open_at(_file: &File, _path: &Path) -> bool {
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(test: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("tscal-output-{test}-"))
            .tempdir()
            .expect("temp dir is writable")
    }

    #[test]
    fn an_output_equal_to_an_input_is_refused_by_path_and_by_inode() {
        let dir = scratch("same");
        let input = dir.path().join("ds.json");
        std::fs::write(&input, "{}").expect("writable");
        let dotted = dir.path().join(".").join("ds.json");
        let error = Outputs::claim(&[&dotted], &[&input], true).expect_err("same path refused");
        assert!(
            matches!(
                error,
                OutputError::SameAsInput {
                    hard_link: false,
                    ..
                }
            ),
            "{error}"
        );
        let link = dir.path().join("link.json");
        std::fs::hard_link(&input, &link).expect("hard links work here");
        let error = Outputs::claim(&[&link], &[&input], true).expect_err("hard link refused");
        assert!(error.to_string().contains("a hard link to it"), "{error}");
        assert_eq!(std::fs::read(&input).expect("readable"), b"{}");
    }

    #[test]
    fn an_existing_output_needs_force_and_a_held_one_names_its_holder() {
        let dir = scratch("exists");
        let out = dir.path().join("cal.json");
        std::fs::write(&out, "old").expect("writable");
        let error = Outputs::claim(&[&out], &[], false).expect_err("exists");
        assert!(
            error.to_string().ends_with("exists; --force replaces it"),
            "{error}"
        );
        let held = Outputs::claim(&[&out], &[], true).expect("forced");
        let error = Outputs::claim(&[&out], &[], true).expect_err("busy");
        let text = error.to_string();
        assert!(
            text.contains("being written by another process")
                && text.contains(&format!("pid {}", std::process::id())),
            "{text}"
        );
        drop(held);
        assert!(!Lock::path_of(&out).exists(), "the lock file is removed");
        drop(Outputs::claim(&[&out], &[], true).expect("free again"));
    }

    #[test]
    fn one_file_named_twice_as_output_is_refused() {
        let dir = scratch("twice");
        let a = dir.path().join("a.json");
        let b = dir.path().join("sub/../a.json");
        std::fs::create_dir(dir.path().join("sub")).expect("writable");
        let error = Outputs::claim(&[&a, &b], &[], false).expect_err("twice");
        assert!(
            matches!(error, OutputError::SameOutputTwice { .. }),
            "{error}"
        );
    }
}
