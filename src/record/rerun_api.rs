//! The Rerun SDK as coteleop records with: the SDK crate (recording
//! streams, sinks, blueprints) and the archetypes, components and
//! datatypes the recordings use, under one path (the names the `rerun`
//! umbrella crate gives them).

pub use re_chunk::TimeColumn;
pub use re_sdk::*;
pub use re_sdk_types::archetypes::{
    Arrows3D, Asset3D, Boxes3D, Capsules3D, Cylinders3D, Ellipsoids3D, LineStrips3D, Points3D,
    Scalars, SeriesLines, TextDocument, Transform3D,
};
pub use re_sdk_types::components::Color;
pub use re_sdk_types::datatypes::Quaternion;
pub use re_sdk_types::{archetypes, components, datatypes};
