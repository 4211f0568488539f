//! Writing files so that a requested path is either whole or untouched.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// What failed.
    pub message: String,
}

/// `path` with `.` and `dir/..` taken out, without touching the disk
/// (`scenes/../out/a.rrd` is `out/a.rrd`): the path a message shows. A
/// leading `..` stays.
pub fn normalize_lexically(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component<'_>> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.last() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                Some(Component::RootDir | Component::Prefix(_)) => {}
                _ => out.push(c),
            },
            _ => out.push(c),
        }
    }
    if out.is_empty() {
        return PathBuf::from(".");
    }
    out.iter().collect()
}

/// A file name's bytes without `suffix`, if it ends with it: names are
/// built from the bytes, so a name that is not UTF-8 stays as it was.
pub fn strip_name_suffix<'a>(
    name: &'a std::ffi::OsStr,
    suffix: &str,
) -> Option<&'a std::ffi::OsStr> {
    use std::os::unix::ffi::OsStrExt;
    name.as_bytes()
        .strip_suffix(suffix.as_bytes())
        .map(std::ffi::OsStr::from_bytes)
}

/// `name` followed by `suffix`, byte for byte.
pub fn name_with_suffix(name: &std::ffi::OsStr, suffix: &str) -> std::ffi::OsString {
    let mut out = name.to_os_string();
    out.push(suffix);
    out
}

/// Writes `path` through a temporary beside it and a rename: `path` is
/// either the whole file or untouched, and the temporary is removed on
/// failure. The temporary is hidden (`.name.<nonce>.partial`, so dataset
/// readers skip it) and created exclusively with a nonce from the process,
/// the clock and a counter: shards of one study on other machines may write
/// the same file at the same time.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    let fail = |p: &Path, e: std::io::Error| WriteError {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir).map_err(|e| fail(dir, e))?;
    }
    let name = path
        .file_name()
        .map_or_else(|| "file".into(), |n| n.to_string_lossy().to_string());
    let (tmp, mut file) =
        create_hidden_temp(dir.unwrap_or(Path::new(".")), &name).map_err(|e| fail(path, e))?;
    let result = write(&mut file)
        .and_then(|()| file.sync_all())
        .and_then(|()| std::fs::rename(&tmp, path));
    unfinished().retain(|t| t != &tmp);
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        fail(path, e)
    })
}

/// The temporaries being written now, so that a signal's handler can
/// remove them before the process ends ([`remove_unfinished_then`]).
static UNFINISHED: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn unfinished() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    UNFINISHED.lock().unwrap_or_else(|p| p.into_inner())
}

/// Removes every temporary that [`write_atomically`] is writing now, then
/// runs `then` (the process's exit) while no new one can start: what a
/// command stopped by a signal calls, so that no hidden half-written file
/// stays behind. A file renamed into place already is whole and stays.
pub fn remove_unfinished_then<T>(then: impl FnOnce() -> T) -> T {
    let mut open = unfinished();
    for tmp in open.drain(..) {
        let _ = std::fs::remove_file(tmp);
    }
    then()
}

/// [`write_atomically`] of a text.
pub fn write_text_atomically(path: &Path, text: &str) -> Result<(), WriteError> {
    write_atomically(path, |f| f.write_all(text.as_bytes()))
}

fn create_hidden_temp(dir: &Path, name: &str) -> std::io::Result<(PathBuf, std::fs::File)> {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    loop {
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let nonce = crate::seed::study_draw(nanos, std::process::id() as u64, n);
        let tmp = dir.join(format!(".{name}.{nonce:016x}.partial"));
        // Created and registered under the lock: a signal's cleanup sees
        // every temporary that exists.
        let mut open = unfinished();
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(f) => {
                open.push(tmp.clone());
                return Ok((tmp, f));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::normalize_lexically as n;
    use std::path::Path;

    #[test]
    fn dot_and_dot_dot_are_taken_out_lexically() {
        assert_eq!(n(Path::new("scenes/../out/a.rrd")), Path::new("out/a.rrd"));
        assert_eq!(n(Path::new("./a/./b")), Path::new("a/b"));
        assert_eq!(n(Path::new("../a/../../b")), Path::new("../../b"));
        assert_eq!(n(Path::new("/../a")), Path::new("/a"));
        assert_eq!(n(Path::new("a/..")), Path::new("."));
    }
}
