//! Mesh files (STL, OBJ) -> vertex lists, for convex-hull colliders.

use std::path::Path;

/// Why a mesh could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// Not a format this loader reads.
    #[error("{path}: unsupported mesh format (use .stl or .obj)")]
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

/// All vertices of an STL or OBJ file, scaled per axis.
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
