//! Merging a study folder's shards into one table, and comparing tables.

use super::StudyError;
use super::manifest::{Manifest, read_states};
use super::plan::Shard;
use super::table::{Cell, Table};
use std::path::Path;

/// What [`merge`] found and wrote.
#[derive(Debug, Clone)]
pub struct MergeReport {
    /// Rows of the merged table.
    pub runs: usize,
    /// Shards merged.
    pub shards: usize,
    /// Runs whose status is not `ok`.
    pub failed: usize,
}

/// Checks that every shard of the study in `dir` is complete and writes
/// one table of all runs, in run order, to `parquet` (and `csv`); the
/// manifest is rewritten with every shard's final state.
pub fn merge(dir: &Path, parquet: &Path, csv: Option<&Path>) -> Result<MergeReport, StudyError> {
    let not_a_study = |message: String| StudyError::Invalid {
        file: dir.to_path_buf(),
        what: "sweep merge".into(),
        message,
    };
    let manifest = Manifest::read(dir)?
        .ok_or_else(|| not_a_study("no _manifest.json: give the --out folder of a study".into()))?;
    // A table inside the dataset would be read again with it.
    let inside = |p: &Path| {
        let parent = p
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        match (parent.canonicalize(), dir.canonicalize()) {
            (Ok(parent), Ok(dir)) => parent.starts_with(dir),
            _ => false,
        }
    };
    for out in std::iter::once(parquet).chain(csv) {
        if inside(out) {
            return Err(StudyError::Invalid {
                file: out.to_path_buf(),
                what: "sweep merge --out".into(),
                message: format!(
                    "is inside the study folder {}, whose readers would count every run twice; write it beside the folder",
                    dir.display()
                ),
            });
        }
    }
    let states = read_states(dir);
    let counts: std::collections::BTreeSet<usize> = states.values().map(|s| s.count).collect();
    let count = match counts.len() {
        0 => {
            // Killed before any shard wrote its state: say what the
            // journals hold.
            let journaled: usize = journal_runs(dir).values().sum();
            return Err(StudyError::Incomplete(if journaled > 0 {
                format!(
                    "{}: no shard has finished yet, but the shards' journals hold {journaled} of {} runs; run the same sweep with --resume to continue",
                    dir.display(),
                    manifest.total_runs
                )
            } else {
                format!(
                    "{}: no shard has finished here yet (no shard=*/_state.json) and no run is journaled",
                    dir.display()
                )
            }));
        }
        1 => counts.first().copied().unwrap_or(1),
        _ => {
            return Err(not_a_study(format!(
                "shards of different counts ({counts:?}) in one folder; run every shard with the same --shard I/N"
            )));
        }
    };
    let mut missing = Vec::new();
    for i in 0..count {
        let name = Shard { index: i, count }.folder();
        let problem = match states.get(&name) {
            None => format!("{name}: not run yet"),
            Some(s) if !s.complete => format!(
                "{name}: {} of {} runs done; run it again with --resume",
                s.runs_done, s.runs_total
            ),
            Some(_) => continue,
        };
        missing.push(problem);
        if missing.len() == 20 {
            missing.push("...".into());
            break;
        }
    }
    if !missing.is_empty() {
        return Err(StudyError::Incomplete(format!(
            "{}: the study is not complete:\n  {}",
            dir.display(),
            missing.join("\n  ")
        )));
    }
    let mut merged = Table::default();
    for i in 0..count {
        let part = dir
            .join(Shard { index: i, count }.folder())
            .join("part.parquet");
        let t = Table::read_parquet(&part)?;
        if i == 0 {
            merged.columns = t.columns.clone();
        } else if merged.columns != t.columns {
            return Err(not_a_study(format!(
                "{}: its columns differ from the other shards'",
                part.display()
            )));
        }
        merged.rows.extend(t.rows);
    }
    let run_col = merged
        .column("run")
        .ok_or_else(|| not_a_study("the parts have no run column".into()))?;
    let run_of = |r: &Vec<Cell>| match r[run_col] {
        Cell::UInt(v) => v,
        _ => u64::MAX,
    };
    merged.rows.sort_by_key(run_of);
    let in_order = merged
        .rows
        .iter()
        .enumerate()
        .all(|(k, r)| run_of(r) == k as u64);
    if !in_order || merged.rows.len() != manifest.total_runs {
        return Err(not_a_study(format!(
            "the parts hold {} runs, not each of the study's {} once; the shards do not add up to the study",
            merged.rows.len(),
            manifest.total_runs
        )));
    }
    let status = merged.column("status");
    let failed = merged
        .rows
        .iter()
        .filter(|r| status.is_some_and(|c| r[c] != Cell::Text("ok".into())))
        .count();
    merged.write_parquet(parquet)?;
    if let Some(csv) = csv {
        merged.write_csv(csv)?;
    }
    manifest.write(dir)?;
    Ok(MergeReport {
        runs: merged.rows.len(),
        shards: count,
        failed,
    })
}

/// The differences between two study tables, every column but
/// `wall_time_s` compared bit for bit (at most `limit` listed).
pub fn compare(a: &Table, b: &Table, limit: usize) -> Vec<String> {
    let mut out = Vec::new();
    if a.columns != b.columns {
        out.push(format!(
            "columns differ: {:?} vs {:?}",
            a.columns.iter().map(|(n, _)| n).collect::<Vec<_>>(),
            b.columns.iter().map(|(n, _)| n).collect::<Vec<_>>()
        ));
        return out;
    }
    if a.rows.len() != b.rows.len() {
        out.push(format!("{} rows vs {}", a.rows.len(), b.rows.len()));
    }
    let wall = a.column("wall_time_s");
    for (k, (ra, rb)) in a.rows.iter().zip(&b.rows).enumerate() {
        for (c, (x, y)) in ra.iter().zip(rb).enumerate() {
            if Some(c) != wall && !x.same(y) {
                if out.len() == limit {
                    out.push("...".into());
                    return out;
                }
                out.push(format!("row {k}, {}: {x:?} vs {y:?}", a.columns[c].0));
            }
        }
    }
    out
}

/// The runs each shard's journal (`shard=*/_runs.jsonl`) holds, by folder:
/// its lines after the header.
fn journal_runs(dir: &Path) -> std::collections::BTreeMap<String, usize> {
    super::manifest::shard_folders(dir)
        .into_iter()
        .filter_map(|(name, path)| {
            let text = std::fs::read_to_string(path.join("_runs.jsonl")).ok()?;
            let lines = text.lines().filter(|l| !l.trim().is_empty()).count();
            Some((name, lines.saturating_sub(1)))
        })
        .collect()
}
