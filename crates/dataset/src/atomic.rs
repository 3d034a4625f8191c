//! Writing a file so that it is never seen half-written: every file tscal writes goes through
//! [`write_atomic`].
//!
//! The bytes go to a temporary file in the target's directory (`.NAME.XXXXXX.tmp`), which is
//! flushed and synced to the disk, then renamed over the target, and the directory is synced so
//! the rename itself survives a power cut. A process killed at any point leaves either the old
//! file or the new one in place, never a mixture or a truncated file; at worst a temporary file
//! is left behind, which no reader takes for the output.

use std::ffi::OsString;
use std::io::Write;
use std::path::Path;

/// Whether [`write_atomic`] may replace a file that exists at the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replace {
    /// Replace an existing file (atomically: readers see the old or the new bytes).
    Existing,
    /// Fail with [`std::io::ErrorKind::AlreadyExists`] if the target exists, checked at the
    /// rename itself (no window between a check and the write).
    Never,
}

/// Writes `bytes` to `path` atomically (see the module's documentation). On success the file
/// has the bytes and, on Unix, the permissions a newly created file gets (`0666` less the
/// umask) or those of the file it replaced.
pub fn write_atomic(path: &Path, bytes: &[u8], replace: Replace) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let mut prefix = OsString::from(".");
    prefix.push(path.file_name().unwrap_or_default());
    prefix.push(".");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    builder.permissions(permissions_for(path));
    let mut temp = builder.tempfile_in(dir)?;
    temp.write_all(bytes)?;
    temp.as_file().sync_all()?;
    match replace {
        Replace::Existing => temp.persist(path),
        Replace::Never => temp.persist_noclobber(path),
    }
    .map_err(|e| e.error)?;
    sync_dir(dir)
}

/// The permissions of the file being replaced, or the mode `open(2)` gives a new file (the
/// umask applies as for any new file; tempfile's own default is `0600`).
#[cfg(unix)]
fn permissions_for(path: &Path) -> std::fs::Permissions {
    use std::os::unix::fs::PermissionsExt;
    match std::fs::metadata(path) {
        Ok(metadata) if metadata.is_file() => metadata.permissions(),
        _ => std::fs::Permissions::from_mode(0o666),
    }
}

/// Syncs a directory, so that a rename in it is on the disk (Unix; elsewhere a rename is
/// durable once it returns, or the platform gives no way to sync a directory).
#[cfg(unix)]
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::File::open(dir)?.sync_all()
}

#[cfg(not(unix))]
fn sync_dir(_dir: &Path) -> std::io::Result<()> {
    Ok(())
}
