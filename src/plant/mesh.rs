//! Mesh files (STL, OBJ, COLLADA .dae) -> vertex lists, for convex-hull
//! colliders.

use std::path::Path;

/// Why a mesh could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// Not a format this loader reads.
    #[error("{path}: unsupported mesh format (use .stl, .obj or .dae)")]
    Format {
        /// Mesh path.
        path: String,
    },
    /// The file could not be read or parsed.
    #[error("{path}: {message}")]
    Read {
        /// Mesh path.
        path: String,
        /// What failed.
        message: String,
    },
    /// The file holds no vertex.
    #[error("{path}: the mesh has no vertex")]
    Empty {
        /// Mesh path.
        path: String,
    },
}

/// All vertices of an STL, OBJ or COLLADA file, scaled per axis.
pub fn load_vertices(path: &Path, scale: [f64; 3]) -> Result<Vec<[f64; 3]>, MeshError> {
    let name = path.display().to_string();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let read_err = |message: String| MeshError::Read {
        path: name.clone(),
        message,
    };
    let raw: Vec<[f64; 3]> = match ext.as_deref() {
        Some("stl") => {
            let mut file = std::fs::File::open(path).map_err(|e| read_err(e.to_string()))?;
            let mesh = stl_io::read_stl(&mut file).map_err(|e| read_err(e.to_string()))?;
            mesh.vertices
                .iter()
                .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64])
                .collect()
        }
        Some("obj") => {
            let (models, _) = tobj::load_obj(
                path,
                &tobj::LoadOptions {
                    triangulate: true,
                    single_index: true,
                    ..Default::default()
                },
            )
            .map_err(|e| read_err(e.to_string()))?;
            models
                .iter()
                .flat_map(|m| {
                    m.mesh
                        .positions
                        .chunks_exact(3)
                        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
                })
                .collect()
        }
        Some("dae") => {
            let text = std::fs::read_to_string(path).map_err(|e| read_err(e.to_string()))?;
            dae_positions(&text).map_err(read_err)?
        }
        _ => return Err(MeshError::Format { path: name }),
    };
    if raw.is_empty() {
        return Err(MeshError::Empty { path: name });
    }
    Ok(raw
        .into_iter()
        .map(|p| [p[0] * scale[0], p[1] * scale[1], p[2] * scale[2]])
        .collect())
}

/// Every vertex position of a COLLADA document, in metres: the float arrays
/// of the sources that `<vertices>` elements name as POSITION, times the
/// document's `<unit meter>`. Node transforms of the visual scene are not
/// applied (collision meshes of public arm descriptions are authored in
/// the link frame); for a convex hull only the point set matters.
fn dae_positions(text: &str) -> Result<Vec<[f64; 3]>, String> {
    use quick_xml::events::Event;
    use std::collections::HashMap;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut arrays: HashMap<String, Vec<f64>> = HashMap::new();
    let mut positions: Vec<String> = Vec::new();
    let mut source: Option<String> = None;
    let mut in_array = false;
    let mut in_vertices = false;
    let mut unit = 1.0;
    let attr = |e: &quick_xml::events::BytesStart<'_>, key: &[u8]| {
        e.attributes()
            .flatten()
            .find(|a| a.key.as_ref() == key)
            .map(|a| String::from_utf8_lossy(&a.value).into_owned())
    };
    loop {
        match reader.read_event() {
            Err(e) => return Err(format!("not a COLLADA file: {e}")),
            Ok(Event::Eof) => break,
            Ok(Event::Start(e)) | Ok(Event::Empty(e)) => match e.name().as_ref() {
                b"source" => source = attr(&e, b"id"),
                b"float_array" => in_array = true,
                b"vertices" => in_vertices = true,
                b"input" if in_vertices => {
                    if attr(&e, b"semantic").as_deref() == Some("POSITION")
                        && let Some(src) = attr(&e, b"source")
                    {
                        positions.push(src.trim_start_matches('#').to_string());
                    }
                }
                b"unit" => {
                    if let Some(m) = attr(&e, b"meter").and_then(|m| m.trim().parse().ok()) {
                        unit = m;
                    }
                }
                _ => {}
            },
            Ok(Event::Text(t)) if in_array => {
                if let Some(id) = &source {
                    let nums = String::from_utf8_lossy(&t)
                        .split_ascii_whitespace()
                        .map(|v| v.parse::<f64>())
                        .collect::<Result<Vec<_>, _>>()
                        .map_err(|e| format!("source '{id}': {e}"))?;
                    arrays.entry(id.clone()).or_default().extend(nums);
                }
            }
            Ok(Event::End(e)) => match e.name().as_ref() {
                b"float_array" => in_array = false,
                b"vertices" => in_vertices = false,
                b"source" => source = None,
                _ => {}
            },
            Ok(_) => {}
        }
    }
    let mut out = Vec::new();
    for id in positions {
        let a = arrays
            .get(&id)
            .ok_or_else(|| format!("POSITION source '{id}' has no float_array"))?;
        out.extend(
            a.chunks_exact(3)
                .map(|p| [p[0] * unit, p[1] * unit, p[2] * unit]),
        );
    }
    Ok(out)
}
