//! Scenes: a TOML file (schema in [`schema`]), `--set KEY=VALUE` overrides,
//! and errors that name the file, line, column and field.

pub mod schema;

pub use schema::*;

use std::path::{Path, PathBuf};

/// Why a scene could not be read.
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
    /// Syntax or schema error in the file itself.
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
        /// What is wrong.
        message: String,
    },
    /// A `--set` override that is malformed or produces an invalid scene.
    #[error("{file}: --set {key}: {message}")]
    Override {
        /// Scene path.
        file: PathBuf,
        /// The key as given.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A value that parses but is out of range or inconsistent.
    #[error("{file}: {field}: {message}")]
    Value {
        /// Scene path.
        file: PathBuf,
        /// Dotted field path.
        field: String,
        /// What is wrong and how to fix it.
        message: String,
    },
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
        let set_here = self.overridden.iter().any(|k| {
            key.strip_prefix(k.as_str())
                .is_some_and(|rest| rest.is_empty() || rest.starts_with('.'))
        });
        if set_here {
            Path::new("")
        } else {
            self.path.parent().unwrap_or(Path::new(""))
        }
    }

    /// A value error naming this scene's file.
    pub fn value_error(&self, field: impl Into<String>, message: impl Into<String>) -> SceneError {
        SceneError::Value {
            file: self.path.clone(),
            field: field.into(),
            message: message.into(),
        }
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rsplit('\n')
        .next()
        .map(|l| l.chars().count())
        .unwrap_or(0)
        + 1;
    (line, column)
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

/// Reads a scene file and applies `overrides` (`KEY=VALUE` strings).
pub fn load(path: &Path, overrides: &[String]) -> Result<LoadedScene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::Io {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    load_str(&text, path, overrides)
}

/// As [`load`], from text; `path` names the file and anchors relative paths.
pub fn load_str(text: &str, path: &Path, overrides: &[String]) -> Result<LoadedScene, SceneError> {
    let file = path.to_path_buf();
    // First the file alone, so errors point at its lines.
    let scene: Scene = match toml::Deserializer::parse(text) {
        Ok(de) => serde_path_to_error::deserialize(de).map_err(|e| {
            let field = e.path().to_string();
            let inner = e.into_inner();
            let (line, column) = inner
                .span()
                .map(|s| line_col(text, s.start))
                .unwrap_or((1, 1));
            SceneError::Invalid {
                file: file.clone(),
                line,
                column,
                field,
                message: inner.message().trim().to_string(),
            }
        })?,
        Err(e) => {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            return Err(SceneError::Invalid {
                file,
                line,
                column,
                field: "-".into(),
                message: e.message().trim().to_string(),
            });
        }
    };
    if overrides.is_empty() {
        return Ok(LoadedScene {
            scene,
            path: file,
            overridden: Vec::new(),
        });
    }
    let mut table: toml::Table = toml::from_str(text).map_err(|e| SceneError::Invalid {
        file: file.clone(),
        line: 1,
        column: 1,
        field: "-".into(),
        message: e.message().to_string(),
    })?;
    let mut keys = Vec::new();
    for o in overrides {
        let (key, value) = parse_override(o).map_err(|message| SceneError::Override {
            file: file.clone(),
            key: o.clone(),
            message,
        })?;
        set_path(&mut table, &key, value).map_err(|message| SceneError::Override {
            file: file.clone(),
            key: key.clone(),
            message,
        })?;
        keys.push(key);
    }
    let scene: Scene =
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let field = e.path().to_string();
            let key = keys
                .iter()
                .find(|k| field.starts_with(k.as_str()) || k.starts_with(&field))
                .cloned()
                .unwrap_or_else(|| keys.join(", "));
            SceneError::Override {
                file: file.clone(),
                key,
                message: format!("{field}: {}", e.into_inner().message().trim()),
            }
        })?;
    Ok(LoadedScene {
        scene,
        path: file,
        overridden: keys,
    })
}
