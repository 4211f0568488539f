//! Scenes: a TOML file (schema in [`schema`]), `--set KEY=VALUE` overrides,
//! and errors that name the file, line, column and field; the compile
//! stage ([`compile()`]) that turns a loaded scene into the simulation's
//! constant model, and the controller kinds a scene can name ([`kinds`]).

pub mod compile;
pub mod kinds;
pub mod schema;
mod sensors;

pub use compile::compile;
pub use schema::*;

use crate::field::{FieldError, FieldErrors};
use crate::sim::{SimError, Simulation};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a scene file did not become a simulation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// The scene is invalid: every error found, each at its place.
    #[error(transparent)]
    Scene(#[from] SceneErrors),
    /// Its simulation could not be built (the plant, the controller's start).
    #[error(transparent)]
    Sim(#[from] SimError),
}

impl Simulation {
    /// Loads the scene file at `path` with `--set`-style overrides
    /// (`KEY=VALUE`, TOML values), compiles it and builds the simulation.
    ///
    /// ```
    /// use coteleop::sim::Simulation;
    ///
    /// let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_sim.toml");
    /// let mut sim = Simulation::from_scene_file(scene, &["sim.duration_s=0.2"]).unwrap();
    /// let slave1 = sim.model().robot_id("slave1").unwrap();
    /// // Step by hand: observe and control, read or replace the commands,
    /// // then apply and integrate.
    /// while !sim.is_finished() {
    ///     sim.step_control().unwrap();
    ///     let shoulder_n_m = sim.commands()[slave1.index()][0];
    ///     assert!(shoulder_n_m.is_finite());
    ///     sim.step_apply().unwrap();
    /// }
    /// // The loop's errors, from its signal port.
    /// let summary = sim.summary(0.0, None);
    /// assert_eq!(summary.steps, 200);
    /// assert!(summary.locked_error_rms_m.is_none()); // settles after 2 s
    /// let e_l = &sim.data().signals().unwrap().e_l;
    /// assert!(e_l.iter().all(|e| e.abs() < 0.05));
    /// ```
    pub fn from_scene_file(path: impl AsRef<Path>, overrides: &[&str]) -> Result<Self, BuildError> {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        Self::from_loaded(&load(path.as_ref(), &overrides)?)
    }

    /// Compiles a loaded scene and builds the simulation.
    pub fn from_loaded(loaded: &LoadedScene) -> Result<Self, BuildError> {
        Ok(Self::new(compile(loaded)?)?)
    }
}

/// One thing wrong with a scene, located where its reader can fix it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The file cannot be read.
    #[error("{file}: cannot read scene: {message}")]
    Io {
        /// Scene path.
        file: PathBuf,
        /// OS error.
        message: String,
    },
    /// A syntax, schema or value error at a place in the file (a value the
    /// file leaves to its default is located at the nearest table it has).
    #[error("{file}:{line}:{column}: {field}: {message}")]
    Invalid {
        /// Scene path.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Dotted field path (or `-` when the syntax is broken).
        field: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A `--set` override that is malformed, or a value it set that cannot
    /// be used.
    #[error("{file}: --set {key}: {message}")]
    Override {
        /// Scene path.
        file: PathBuf,
        /// The key as given.
        key: String,
        /// What is wrong (naming the field when it is not the key itself).
        message: String,
    },
}

/// Every error found in a scene, in file order; shown one per line.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneErrors(pub Vec<SceneError>);

impl std::fmt::Display for SceneErrors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            // One line per error, whatever its message holds.
            write!(f, "{}", e.to_string().replace('\n', " "))?;
        }
        Ok(())
    }
}

impl std::error::Error for SceneErrors {}

impl From<SceneError> for SceneErrors {
    fn from(e: SceneError) -> Self {
        Self(vec![e])
    }
}

/// A scene with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedScene {
    /// The parsed scene (overrides applied).
    pub scene: Scene,
    /// The scene file.
    pub path: PathBuf,
    /// Dotted keys set on the command line.
    pub overridden: Vec<String>,
    /// Line and column of every key of the file, by dotted path.
    spans: BTreeMap<String, (usize, usize)>,
}

impl LoadedScene {
    /// Resolves a path from the scene: relative to the working directory if
    /// `key` was set on the command line, else relative to the scene file.
    pub fn resolve(&self, key: &str, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir(key).join(p)
        }
    }

    /// What a relative path at `key` is relative to: the working directory
    /// (the empty path) if `key` or a table holding it was set on the
    /// command line, else the scene file's folder.
    pub fn base_dir(&self, key: &str) -> &Path {
        if override_of(&self.overridden, key).is_some() {
            Path::new("")
        } else {
            self.path.parent().unwrap_or(Path::new(""))
        }
    }

    /// Every error of `errors`, located, in file order: the `--set` that
    /// gave its field, or the field's line and column in the file (or those
    /// of the nearest table above it that the file has, for a value left to
    /// its default).
    pub(crate) fn locate_all(&self, errors: FieldErrors) -> SceneErrors {
        locate_all(&self.path, &self.overridden, &self.spans, errors)
    }
}

/// The override that set `key` or a table holding it.
fn override_of<'a>(overridden: &'a [String], key: &str) -> Option<&'a str> {
    overridden
        .iter()
        .rev()
        .find(|k| {
            key.strip_prefix(k.as_str())
                .is_some_and(|rest| rest.is_empty() || rest.starts_with(['.', '[']))
        })
        .map(String::as_str)
}

fn locate(
    file: &Path,
    overridden: &[String],
    spans: &BTreeMap<String, (usize, usize)>,
    e: FieldError,
) -> SceneError {
    if let Some(key) = override_of(overridden, &e.field) {
        let message = if key == e.field {
            e.message
        } else {
            format!("{}: {}", e.field, e.message)
        };
        return SceneError::Override {
            file: file.to_path_buf(),
            key: key.to_string(),
            message,
        };
    }
    let (line, column) = ancestors(&e.field)
        .find_map(|p| spans.get(p).copied())
        .unwrap_or((1, 1));
    SceneError::Invalid {
        file: file.to_path_buf(),
        line,
        column,
        field: e.field,
        message: e.message,
    }
}

fn locate_all(
    file: &Path,
    overridden: &[String],
    spans: &BTreeMap<String, (usize, usize)>,
    errors: FieldErrors,
) -> SceneErrors {
    let mut out: Vec<SceneError> = errors
        .0
        .into_iter()
        .map(|e| locate(file, overridden, spans, e))
        .collect();
    out.sort_by_key(|e| match e {
        SceneError::Invalid { line, column, .. } => (0, *line, *column),
        _ => (1, 0, 0),
    });
    SceneErrors(out)
}

/// `a.b[2].c`, `a.b[2]`, `a.b`, `a`.
fn ancestors(field: &str) -> impl Iterator<Item = &str> {
    let mut cuts: Vec<usize> = field
        .char_indices()
        .filter(|&(_, c)| c == '.' || c == '[')
        .map(|(i, _)| i)
        .collect();
    cuts.push(field.len());
    cuts.reverse();
    cuts.into_iter()
        .map(move |i| &field[..i])
        .filter(|p| !p.is_empty())
}

/// Line and column of every key (and array item) of the parsed document.
fn index_spans(
    lines: &LineIndex<'_>,
    doc: toml::de::DeTable<'_>,
) -> BTreeMap<String, (usize, usize)> {
    fn walk(
        lines: &LineIndex<'_>,
        prefix: &str,
        value: &toml::de::DeValue<'_>,
        out: &mut BTreeMap<String, (usize, usize)>,
    ) {
        match value {
            toml::de::DeValue::Table(t) => {
                for (k, v) in t.iter() {
                    let path = if prefix.is_empty() {
                        k.get_ref().to_string()
                    } else {
                        format!("{prefix}.{}", k.get_ref())
                    };
                    let span = k.span();
                    if span.end > span.start {
                        out.entry(path.clone())
                            .or_insert_with(|| lines.line_col(span.start));
                    }
                    walk(lines, &path, v.get_ref(), out);
                }
            }
            toml::de::DeValue::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    let path = format!("{prefix}[{i}]");
                    let span = v.span();
                    if span.end > span.start {
                        out.insert(path.clone(), lines.line_col(span.start));
                    }
                    walk(lines, &path, v.get_ref(), out);
                }
            }
            _ => {}
        }
    }
    let mut out = BTreeMap::new();
    walk(lines, "", &toml::de::DeValue::Table(doc), &mut out);
    out
}

/// The dotted key whose value holds byte `offset` of a TOML text, read
/// from the text itself (a syntax error leaves no parsed document to ask):
/// the last `key =` that starts a line at or before it, under the last
/// `[table]` header above that.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let head = &text[..offset];
    let line_start = head.rfind('\n').map_or(0, |i| i + 1);
    let upto = &text[..text[offset..].find('\n').map_or(text.len(), |i| offset + i)];
    let mut key = None;
    let mut table = None;
    for line in upto[..line_start]
        .lines()
        .chain([&upto[line_start..]])
        .rev()
    {
        let t = line.trim_start();
        let is_key = |k: &str| {
            !k.is_empty()
                && k.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-.\"' ".contains(c))
        };
        // A `[table]` or `[[array]]` header, not a line of a nested array.
        if let Some(name) = t.strip_prefix('[')
            && let Some(name) = name.trim_start_matches('[').split(']').next()
            && is_key(name.trim())
        {
            table = Some(name.trim().to_string());
            break;
        }
        if key.is_none() {
            // A line inside a multi-line value: its key is above.
            let Some((k, _)) = t.split_once('=') else {
                continue;
            };
            let k = k.trim();
            let valid = !k.is_empty()
                && k.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-.\"' ".contains(c));
            if !valid {
                return None;
            }
            key = Some(k.replace(['"', '\''], "").replace(' ', ""));
        }
    }
    let key = key?;
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key,
    })
}

/// Where each line of a text starts, to turn byte offsets into 1-based
/// lines and columns (characters) without rescanning the text each time:
/// on an ASCII line the column is the byte offset; on another, counting
/// goes on from the last query on the same line, so the items of a long
/// one-line array cost linear time in all, not quadratic.
struct LineIndex<'a> {
    text: &'a str,
    starts: Vec<usize>,
    ascii: Vec<bool>,
    /// The last non-ASCII query: its line, byte offset and column.
    last: std::cell::Cell<(usize, usize, usize)>,
    /// Characters counted so far (for the test of linear time).
    scanned: std::cell::Cell<usize>,
}

impl<'a> LineIndex<'a> {
    fn new(text: &'a str) -> Self {
        let starts: Vec<usize> = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        let ascii = starts
            .iter()
            .enumerate()
            .map(|(k, &a)| {
                let b = starts.get(k + 1).copied().unwrap_or(text.len());
                text.as_bytes()[a..b].is_ascii()
            })
            .collect();
        Self {
            text,
            starts,
            ascii,
            last: std::cell::Cell::new((0, 0, 1)),
            scanned: std::cell::Cell::new(0),
        }
    }

    fn line_col(&self, offset: usize) -> (usize, usize) {
        let mut offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        let line = self.starts.partition_point(|&s| s <= offset);
        let start = self.starts[line - 1];
        if self.ascii[line - 1] {
            return (line, offset - start + 1);
        }
        let (last_line, last_offset, last_column) = self.last.get();
        let (from, column0) = if last_line == line && last_offset <= offset {
            (last_offset, last_column)
        } else {
            (start, 1)
        };
        let counted = self.text[from..offset].chars().count();
        self.scanned.set(self.scanned.get() + counted);
        let column = column0 + counted;
        self.last.set((line, offset, column));
        (line, column)
    }
}

/// Parses `KEY=VALUE`; the value is TOML (`5`, `"a"`, `[1, 2]`) or, if it
/// does not parse as TOML, a bare string (so shell-stripped quotes work).
/// An empty value (`KEY=`) is `None`: the key is removed, so an optional
/// value of the file can be taken back (e.g. to use an alternative to it).
pub fn parse_override(s: &str) -> Result<(String, Option<toml::Value>), String> {
    let (key, value) = s
        .split_once('=')
        .ok_or_else(|| format!("'{s}' is not KEY=VALUE"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
        return Err(format!("'{key}' is not a dotted key like sim.duration_s"));
    }
    let value = value.trim();
    if value.is_empty() {
        return Ok((key.to_string(), None));
    }
    let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    Ok((key.to_string(), Some(parsed)))
}

/// Sets (or with `None` removes) the dotted `key` in `table`.
fn set_path(table: &mut toml::Table, key: &str, value: Option<toml::Value>) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let mut t = table;
    for (i, p) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("'{}' is a value, not a table", parts[..=i].join(".")))?;
    }
    let last = parts[parts.len() - 1].to_string();
    match value {
        Some(v) => {
            t.insert(last, v);
        }
        None => {
            t.remove(&last);
        }
    }
    Ok(())
}

/// Refuses every NaN and infinity under `value` (at `key`): no scene value
/// means anything there, and one would reach the physics as garbage.
fn refuse_non_finite(value: &toml::Value, key: &str, errors: &mut FieldErrors) {
    match value {
        toml::Value::Float(x) if !x.is_finite() => errors.push(
            key,
            format!("{x} is not a finite number; give a finite value"),
        ),
        toml::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                match item {
                    toml::Value::Float(x) if !x.is_finite() => errors.push(
                        key,
                        format!("element {i} is {x}, not a finite number; give finite values"),
                    ),
                    _ => refuse_non_finite(item, key, errors),
                }
            }
        }
        toml::Value::Table(t) => {
            for (k, v) in t {
                refuse_non_finite(v, &format!("{key}.{k}"), errors);
            }
        }
        _ => {}
    }
}

/// Reads a scene file and applies `overrides` (`KEY=VALUE` strings).
pub fn load(path: &Path, overrides: &[String]) -> Result<LoadedScene, SceneErrors> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::Io {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    load_str(&text, path, overrides)
}

/// As [`load`], from text; `path` names the file and anchors relative
/// paths. Every syntax error, every bad override and every schema error
/// (one per table at most: a table stops at its first) is reported.
pub fn load_str(text: &str, path: &Path, overrides: &[String]) -> Result<LoadedScene, SceneErrors> {
    let file = path.to_path_buf();
    let (doc, syntax) = toml::de::DeTable::parse_recoverable(text);
    let lines = LineIndex::new(text);
    if !syntax.is_empty() {
        return Err(SceneErrors(
            syntax
                .iter()
                .map(|e| {
                    let offset = e.span().map_or(0, |s| s.start);
                    let (line, column) = lines.line_col(offset);
                    SceneError::Invalid {
                        file: file.clone(),
                        line,
                        column,
                        field: key_at(text, offset).unwrap_or_else(|| "-".into()),
                        message: e.message().trim().to_string(),
                    }
                })
                .collect(),
        ));
    }
    let mut table: toml::Table = toml::from_str(text).map_err(|e| SceneError::Invalid {
        file: file.clone(),
        line: 1,
        column: 1,
        field: "-".into(),
        message: e.message().trim().to_string(),
    })?;
    let mut bad_overrides = Vec::new();
    let mut keys = Vec::new();
    for o in overrides {
        let set = parse_override(o)
            .and_then(|(key, value)| set_path(&mut table, &key, value).map(|()| key));
        match set {
            Ok(key) => keys.push(key),
            Err(message) => bad_overrides.push(SceneError::Override {
                file: file.clone(),
                key: o.clone(),
                message,
            }),
        }
    }
    let spans = index_spans(&lines, doc.into_inner());
    let mut errors = FieldErrors::default();
    for (key, value) in &table {
        refuse_non_finite(value, key, &mut errors);
    }
    let scene = Scene::from_table(table, &mut errors);
    let mut all = locate_all(&file, &keys, &spans, errors);
    all.0.extend(bad_overrides);
    match scene {
        Some(scene) if all.0.is_empty() => Ok(LoadedScene {
            scene,
            path: file,
            overridden: keys,
            spans,
        }),
        _ => Err(all),
    }
}

#[cfg(test)]
mod tests {
    use super::LineIndex;

    /// Line and column by counting from the start: the definition.
    fn naive(text: &str, offset: usize) -> (usize, usize) {
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let start = before.rfind('\n').map_or(0, |i| i + 1);
        (line, text[start..offset].chars().count() + 1)
    }

    #[test]
    fn columns_are_characters_on_any_line_in_any_order() {
        let text = "a = 1\nname = \"ünï\" # é\n\nb = [1, 2]\nc = \"ß\"";
        let offsets: Vec<usize> = (0..=text.len())
            .filter(|&o| text.is_char_boundary(o))
            .collect();
        let index = LineIndex::new(text);
        for &o in offsets.iter().chain(offsets.iter().rev()) {
            assert_eq!(index.line_col(o), naive(text, o), "offset {o}");
        }
    }

    #[test]
    fn the_items_of_a_long_non_ascii_line_are_located_in_linear_time() {
        let items = 20_000;
        let text = format!(
            "é = [{}]",
            (0..items)
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        let index = LineIndex::new(&text);
        let offsets: Vec<usize> = text.match_indices(", ").map(|(i, _)| i + 2).collect();
        for &o in &offsets {
            assert_eq!(index.line_col(o).0, 1);
        }
        assert_eq!(
            index.line_col(*offsets.last().unwrap()),
            naive(&text, *offsets.last().unwrap())
        );
        // Each character counted once, not once per item after it.
        assert!(
            index.scanned.get() <= text.chars().count(),
            "{}",
            index.scanned.get()
        );
    }
}
