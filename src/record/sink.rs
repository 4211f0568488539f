//! The recording's file: an `.rrd` written under `<path>.partial`, locked
//! against a second writer, that keeps the first write error it meets.
//!
//! Rerun's own file sink writes on a thread of its own; when a write fails
//! (a full disk) that thread ends, but a flush already queued to it is
//! never answered and the caller's flush waits forever. This sink writes on
//! the stream's forwarding thread instead, so a flush returns as soon as
//! the data is written or failed, and the failure's cause (the operating
//! system's "no space left on device") reaches the run.

use super::rerun_api as rerun;
use re_log_encoding::{CrateVersion, EncodeError, Encoder, EncodingOptions};
use rerun::external::re_log_types::LogMsg;
use rerun::sink::{LogSink, SinkFlushError};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The first write error of a file sink, shared with the recorder.
#[derive(Debug, Clone, Default)]
pub struct SinkStatus(Arc<Mutex<Option<String>>>);

impl SinkStatus {
    fn fail(&self, message: String) {
        let mut first = self.0.lock().unwrap_or_else(|p| p.into_inner());
        first.get_or_insert(message);
    }

    /// The first write error, if any, in the operating system's words.
    pub fn error(&self) -> Option<String> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

/// Opens `temp` for writing, locked so that no second run writes it at the
/// same time (the lock goes with the process). `Err(None)`: another
/// process holds it.
pub fn open_locked(temp: &Path) -> Result<File, Option<std::io::Error>> {
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(temp)
        .map_err(Some)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => return Err(None),
        Err(std::fs::TryLockError::Error(e)) => return Err(Some(e)),
    }
    // A stale file from an earlier run is emptied (a device, say
    // /dev/full in a test, cannot be).
    if file.metadata().map_err(Some)?.is_file() {
        file.set_len(0).map_err(Some)?;
    }
    Ok(file)
}

/// An `.rrd` file sink that reports its write errors.
pub struct RrdFileSink {
    encoder: Mutex<Option<Encoder<BufWriter<File>>>>,
    path: PathBuf,
    status: SinkStatus,
}

impl RrdFileSink {
    /// A sink writing the stream's header to `file` (at `path`, for
    /// messages) now.
    pub fn new(file: File, path: &Path, status: SinkStatus) -> Result<Self, std::io::Error> {
        let encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            // Small, so that a full disk shows within a batch or two.
            BufWriter::with_capacity(64 << 10, file),
        )
        .map_err(|e| std::io::Error::other(e.to_string()))?;
        Ok(Self {
            encoder: Mutex::new(Some(encoder)),
            path: path.to_path_buf(),
            status,
        })
    }

    /// Runs `f` on the encoder while no write has failed; on a failure,
    /// keeps its cause and drops the encoder without a footer (the file
    /// stays as far as it got, for `coteleop recover`).
    fn with_encoder(
        &self,
        f: impl FnOnce(&mut Encoder<BufWriter<File>>) -> Result<(), EncodeError>,
    ) -> Result<(), String> {
        let mut slot = self.encoder.lock().unwrap_or_else(|p| p.into_inner());
        let Some(encoder) = slot.as_mut() else {
            return Err(self.status.error().unwrap_or_else(|| "closed".into()));
        };
        if let Err(e) = f(encoder) {
            let message = e.to_string();
            self.status.fail(message.clone());
            if let Some(encoder) = slot.take() {
                // No footer after a failed write: what was written stays.
                drop(encoder.into_inner());
            }
            return Err(message);
        }
        Ok(())
    }
}

impl LogSink for RrdFileSink {
    fn send(&self, msg: LogMsg) {
        let _ = self.with_encoder(|e| e.append(&msg).map(|_| ()));
    }

    fn flush_blocking(&self, _timeout: std::time::Duration) -> Result<(), SinkFlushError> {
        self.with_encoder(|e| e.flush_blocking())
            .map_err(|m| SinkFlushError::failed(format!("{}: {m}", self.path.display())))
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        true
    }
}

impl Drop for RrdFileSink {
    /// The footer and the last bytes, or the cause they could not be
    /// written.
    fn drop(&mut self) {
        let _ = self.with_encoder(|e| e.finish());
        let encoder = self
            .encoder
            .get_mut()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        if let Some(encoder) = encoder {
            match encoder.into_inner() {
                Ok(mut w) => {
                    if let Err(e) = w.flush() {
                        self.status.fail(e.to_string());
                    }
                }
                Err(e) => self.status.fail(e.to_string()),
            }
        }
    }
}

impl std::fmt::Debug for RrdFileSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "RrdFileSink({})", self.path.display())
    }
}
