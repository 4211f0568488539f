//! `coteleop recover`: the messages a crashed run wrote before the cut,
//! re-encoded into a finalized recording (a footer with its manifests), so
//! that the viewer and `rerun rrd verify` take it.

use re_log_encoding::{CrateVersion, DecoderApp, Encoder, EncodingOptions};
use re_log_types::LogMsg;
use std::path::{Path, PathBuf};

/// Why a recording could not be recovered.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecoverError {
    /// The input cannot be read.
    #[error("{}: {message}", file.display())]
    Read {
        /// The input.
        file: PathBuf,
        /// What failed.
        message: String,
    },
    /// Nothing in the input decodes.
    #[error(
        "{}: not a Rerun recording (no message decodes: {message}); give a coteleop .rrd.partial",
        file.display()
    )]
    NotARecording {
        /// The input.
        file: PathBuf,
        /// The decoder's error.
        message: String,
    },
    /// The file was cut before its first data chunk: a recording of nothing
    /// (the viewer's verifier refuses one), so none is written.
    #[error(
        "{}: no data before the cut ({messages} messages, none a data chunk); nothing to recover",
        file.display()
    )]
    NoData {
        /// The input.
        file: PathBuf,
        /// The messages it holds (store info, blueprint).
        messages: usize,
    },
    /// The output exists already.
    #[error("{}: exists; remove it or give another -o FILE", file.display())]
    Exists {
        /// The output.
        file: PathBuf,
    },
    /// The output cannot be written.
    #[error(transparent)]
    Write(#[from] crate::files::WriteError),
}

/// What a recovery wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Recovered {
    /// The finalized recording.
    pub out: PathBuf,
    /// Messages kept (store infos, blueprint and data chunks).
    pub messages: usize,
    /// Data chunks among them.
    pub chunks: usize,
    /// The latest `sim_time` in the data, s (None: no timed data).
    pub sim_time_s: Option<f64>,
    /// Bytes of the input decoded, and its length.
    pub bytes_decoded: u64,
    /// The input's length, bytes.
    pub bytes_in: u64,
    /// Why decoding stopped before the end of the input, if it did.
    pub cut: Option<String>,
}

/// The default output of `recover`: `run.rrd` for `run.rrd.partial`,
/// `run.recovered.rrd` for anything else.
pub fn default_output(input: &Path) -> PathBuf {
    use crate::files::{name_with_suffix, strip_name_suffix};
    let name = input
        .file_name()
        .unwrap_or_else(|| std::ffi::OsStr::new("recording"));
    match strip_name_suffix(name, ".partial") {
        Some(stem) if strip_name_suffix(stem, ".rrd").is_some() => input.with_file_name(stem),
        _ => {
            let stem = strip_name_suffix(name, ".rrd").unwrap_or(name);
            input.with_file_name(name_with_suffix(stem, ".recovered.rrd"))
        }
    }
}

/// Reads every message of `input` up to the first that does not decode
/// (the cut of a killed run) and writes them to `out`, finalized; `out` is
/// whole or not written.
pub fn recover(input: &Path, out: &Path) -> Result<Recovered, RecoverError> {
    let read_err = |e: std::io::Error| RecoverError::Read {
        file: input.to_path_buf(),
        message: e.to_string(),
    };
    if out.exists() {
        return Err(RecoverError::Exists {
            file: out.to_path_buf(),
        });
    }
    let file = std::fs::File::open(input).map_err(read_err)?;
    let bytes_in = file.metadata().map_err(read_err)?.len();
    let mut decoder = DecoderApp::decode_lazy(std::io::BufReader::new(file));
    let mut messages: Vec<LogMsg> = Vec::new();
    let mut cut = None;
    for msg in decoder.by_ref() {
        match msg {
            Ok(m) => messages.push(m),
            Err(e) => {
                if messages.is_empty() {
                    return Err(RecoverError::NotARecording {
                        file: input.to_path_buf(),
                        message: e.to_string(),
                    });
                }
                cut = Some(e.to_string());
                break;
            }
        }
    }
    if messages.is_empty() {
        return Err(RecoverError::NotARecording {
            file: input.to_path_buf(),
            message: "the file is empty or holds only a header".into(),
        });
    }
    let bytes_decoded = decoder.num_bytes_processed();
    if cut.is_none() && bytes_decoded < bytes_in {
        cut = Some(format!(
            "{} bytes after the last whole message",
            bytes_in - bytes_decoded
        ));
    }
    let (mut chunks, mut latest_ns) = (0, None::<i64>);
    for msg in &messages {
        let LogMsg::ArrowMsg(_, arrow) = msg else {
            continue;
        };
        chunks += 1;
        if let Ok(chunk) = re_chunk::Chunk::from_arrow_msg(arrow)
            && let Some((_, t)) = chunk
                .timelines()
                .iter()
                .find(|(n, _)| n.as_str() == "sim_time")
            && let Some(&last) = t.times_raw().iter().max()
        {
            latest_ns = Some(latest_ns.map_or(last, |l| l.max(last)));
        }
    }
    if chunks == 0 {
        return Err(RecoverError::NoData {
            file: input.to_path_buf(),
            messages: messages.len(),
        });
    }
    crate::files::write_atomically(out, |f| {
        let other = std::io::Error::other;
        let mut encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            std::io::BufWriter::new(f),
        )
        .map_err(other)?;
        for m in &messages {
            encoder.append(m).map_err(other)?;
        }
        encoder.finish().map_err(other)?;
        use std::io::Write;
        encoder.into_inner().map_err(other)?.flush()
    })?;
    Ok(Recovered {
        out: out.to_path_buf(),
        messages: messages.len(),
        chunks,
        sim_time_s: latest_ns.map(|ns| ns as f64 * 1e-9),
        bytes_decoded,
        bytes_in,
        cut,
    })
}
