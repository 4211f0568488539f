//! The time series of a coteleop recording, read with Rerun's own decoder:
//! every `Scalars` entity with its `sim_time` stamps and its line names,
//! and the run's summary when the recording holds one.

use super::PlotError;
use crate::record::rerun_api as rerun;
use std::collections::BTreeMap;
use std::path::Path;

/// One entity's scalars: a row per logged step.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// `sim_time` of each row, s.
    pub times_s: Vec<f64>,
    /// The values of each row (one per line).
    pub rows: Vec<Vec<f64>>,
    /// The lines' names (the entity's static `SeriesLines` names).
    pub names: Vec<String>,
}

impl Series {
    /// Lines in the series (the widest row).
    pub fn width(&self) -> usize {
        self.rows.iter().map(Vec::len).max().unwrap_or(0)
    }

    /// The name of line `k` (its index when the recording names none).
    pub fn name(&self, k: usize) -> String {
        self.names
            .get(k)
            .cloned()
            .unwrap_or_else(|| format!("[{k}]"))
    }

    /// Line `k` as (time, value) points, without its gaps (NaN): the line
    /// is drawn straight across them.
    pub fn line(&self, k: usize) -> Vec<(f64, f64)> {
        self.times_s
            .iter()
            .zip(&self.rows)
            .filter_map(|(&t, r)| r.get(k).copied().filter(|v| v.is_finite()).map(|v| (t, v)))
            .collect()
    }
}

/// What a recording holds for plotting.
#[derive(Debug, Clone, Default)]
pub struct RecordingData {
    /// Scalar series by entity path (with its leading `/`).
    pub series: BTreeMap<String, Series>,
    /// The run's summary (JSON) if the recording carries it.
    pub summary: Option<serde_json::Value>,
    /// What the run is (scene, controller, robots' roles in scene order),
    /// if the recording carries it.
    pub run_info: Option<serde_json::Value>,
    /// Why the reading stopped early (a `.partial` file cut by a crash).
    pub truncated: Option<String>,
}

/// Reads every scalar series of the recording at `path`. A file that ends
/// early (a crashed run's `.partial`, no footer) gives what was written
/// before the cut, and says so; one without any scalar series is an error.
pub fn read(path: &Path) -> Result<RecordingData, PlotError> {
    use re_log_encoding::DecoderApp;
    use re_log_types::{LogMsg, StoreKind};
    let file = std::fs::File::open(path).map_err(|e| PlotError::io(path, e))?;
    let file_len = file.metadata().map_or(0, |m| m.len());
    let mut data = RecordingData::default();
    let scalars = rerun::Scalars::descriptor_scalars().component;
    let names = rerun::SeriesLines::descriptor_names().component;
    let text = rerun::TextDocument::descriptor_text().component;
    let mut decoder = DecoderApp::decode_lazy(std::io::BufReader::new(file));
    for (index, msg) in decoder.by_ref().enumerate() {
        let msg = match msg {
            Ok(m) => m,
            Err(e) => {
                if index == 0 {
                    return Err(PlotError::Recording {
                        file: path.to_path_buf(),
                        message: format!("not a readable Rerun recording: {e}"),
                    });
                }
                data.truncated = Some(e.to_string());
                break;
            }
        };
        let LogMsg::ArrowMsg(store, arrow) = &msg else {
            continue;
        };
        if store.kind() == StoreKind::Blueprint {
            continue;
        }
        let Ok(chunk) = re_chunk::Chunk::from_arrow_msg(arrow) else {
            continue;
        };
        let entity = chunk.entity_path().to_string();
        if chunk.is_static() {
            if let Some(n) = chunk.iter_slices::<String>(names).next() {
                data.series.entry(entity.clone()).or_default().names =
                    n.iter().map(|s| s.to_string()).collect();
            }
            if let Some(t) = chunk.iter_slices::<String>(text).next()
                && let Some(doc) = t.first()
            {
                match entity.as_str() {
                    "/summary" => data.summary = json_block(doc.as_str()),
                    "/run_info" => data.run_info = json_block(doc.as_str()),
                    _ => {}
                }
            }
            continue;
        }
        let Some(times) = chunk
            .timelines()
            .iter()
            .find(|(n, _)| n.as_str() == "sim_time")
            .map(|(_, c)| c.times_raw().to_vec())
        else {
            continue;
        };
        let rows: Vec<Vec<f64>> = chunk
            .iter_slices::<f64>(scalars)
            .map(<[f64]>::to_vec)
            .collect();
        if rows.is_empty() || rows.len() != times.len() {
            continue;
        }
        let s = data.series.entry(entity).or_default();
        s.times_s.extend(times.iter().map(|&ns| ns as f64 * 1e-9));
        s.rows.extend(rows);
    }
    if data.truncated.is_none() {
        let footer = decoder.rrd_manifests().is_ok_and(|m| !m.is_empty());
        if !footer || decoder.num_bytes_processed() < file_len {
            data.truncated = Some(format!(
                "{} of {file_len} bytes decoded, {}",
                decoder.num_bytes_processed(),
                if footer { "with a footer" } else { "no footer" }
            ));
        }
    }
    data.series.retain(|_, s| !s.rows.is_empty());
    if data.series.is_empty() {
        return Err(PlotError::Recording {
            file: path.to_path_buf(),
            message: "holds no scalar time series: not a coteleop recording, or cut before its first batch of signals was written".into(),
        });
    }
    for s in data.series.values_mut() {
        sort_by_time(s);
    }
    Ok(data)
}

/// The JSON code block of a text document.
fn json_block(doc: &str) -> Option<serde_json::Value> {
    let (_, rest) = doc.split_once("```json\n")?;
    let (json, _) = rest.rsplit_once("\n```")?;
    serde_json::from_str(json).ok()
}

/// Rows in time order (chunks usually come in order; a stable sort keeps
/// equal stamps as written).
fn sort_by_time(s: &mut Series) {
    if s.times_s.windows(2).all(|w| w[0] <= w[1]) {
        return;
    }
    let mut idx: Vec<usize> = (0..s.times_s.len()).collect();
    idx.sort_by(|&a, &b| s.times_s[a].total_cmp(&s.times_s[b]));
    s.times_s = idx.iter().map(|&i| s.times_s[i]).collect();
    s.rows = idx.iter().map(|&i| s.rows[i].clone()).collect();
}
