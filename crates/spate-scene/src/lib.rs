//! # spate-scene — the scene format
//!
//! A scene is a JSON file (SI units) naming everything a run needs: dimension, physics,
//! numerics, time control, domain, bed, friction, initial water and outputs. This crate
//! parses it (unknown fields are errors), validates it (every problem reported, each with
//! its field path, value and the valid range), and builds the initial [`spate_sph::State`]
//! the way the SWE-SPHysics generator does.

mod bedfile;
mod build;
mod error;
mod format;
mod hydrograph;
pub mod import;
mod polygon;
mod seriesfile;
mod table;
mod terrain;
mod validate;

pub use build::{build_run, params, solver_for, Run, Simulation};
pub use error::{Problem, SceneError};
pub use format::*;
/// The raster type of bed, Manning and surface rasters and of the flood maps.
pub use spate_raster::{Format as RasterFormat, Raster};
pub use terrain::flood_map_grid;
pub use validate::validate;

use sha2::{Digest, Sha256};
use std::path::{Component, Path};

impl Scene {
    /// Parse and validate a scene file.
    pub fn from_path(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Scene::from_json(&text, path)
    }

    /// Parse and validate scene text; `path` is only used in messages.
    pub fn from_json(text: &str, path: &Path) -> Result<Scene, SceneError> {
        let scene: Scene = serde_json::from_str(text).map_err(|e| SceneError::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let problems = validate(&scene);
        if problems.is_empty() {
            Ok(scene)
        } else {
            Err(SceneError::Invalid {
                path: path.to_path_buf(),
                problems,
            })
        }
    }

    /// Build the initial simulation; relative paths in the scene resolve against `base`
    /// (the scene file's folder).
    pub fn build(&self, base: &Path) -> Result<Simulation, SceneError> {
        Ok(match self.dimension {
            1 => Simulation::D1(build_run::<1>(self, base)?),
            _ => Simulation::D2(build_run::<2>(self, base)?),
        })
    }

    /// Multiply every fluid, bed and open-boundary spacing by `factor` (2 = coarser, 0.5 = finer), for
    /// resolution studies. Beds read from a file keep their own resolution.
    pub fn scale_spacing(&mut self, factor: f64) {
        for region in &mut self.fluid {
            match region {
                FluidRegion::Block1d { spacing, .. }
                | FluidRegion::Block2d { spacing, .. }
                | FluidRegion::Circle { spacing, .. }
                | FluidRegion::LevelFill { spacing, .. }
                | FluidRegion::SurfaceRaster { spacing, .. } => *spacing *= factor,
            }
        }
        match &mut self.bed {
            Bed::PlaneSlope { spacing, .. }
            | Bed::Parabolic { spacing, .. }
            | Bed::Paraboloid { spacing, .. } => *spacing *= factor,
            Bed::Blocks { blocks } => blocks.iter_mut().for_each(|b| b.spacing *= factor),
            Bed::Raster {
                spacing: Some(s), ..
            } => *s *= factor,
            Bed::Flat { .. } | Bed::File { .. } | Bed::Raster { .. } => {}
        }
        if let Some(r) = &mut self.refinement {
            r.grid_spacing.iter_mut().for_each(|g| *g *= factor);
        }
        for b in &mut self.open_boundaries {
            match b {
                OpenBoundarySpec::Segment {
                    spacing,
                    min_distance,
                    ..
                }
                | OpenBoundarySpec::End {
                    spacing,
                    min_distance,
                    ..
                } => {
                    *spacing *= factor;
                    if let Some(d) = min_distance {
                        *d *= factor;
                    }
                }
            }
        }
    }

    /// Files the scene reads besides itself, relative to its folder (bed file or rasters,
    /// then the fluid regions' polygon files and surface rasters, then the open boundaries'
    /// series and hydrograph files, each once).
    pub fn referenced_files(&self) -> Vec<String> {
        let mut files: Vec<String> = Vec::new();
        let mut add = |p: &String| {
            if !files.contains(p) {
                files.push(p.clone());
            }
        };
        match &self.bed {
            Bed::File { path } => add(path),
            Bed::Raster {
                path,
                manning_raster,
                ..
            } => {
                add(path);
                if let Some(m) = manning_raster {
                    add(m);
                }
            }
            _ => {}
        }
        for r in &self.fluid {
            match r {
                FluidRegion::LevelFill {
                    polygon_file: Some(p),
                    ..
                } => add(p),
                FluidRegion::SurfaceRaster { path, .. } => add(path),
                _ => {}
            }
        }
        for b in &self.open_boundaries {
            match b.values() {
                BoundaryValues::Series(path)
                | BoundaryValues::Discharge { path, .. }
                | BoundaryValues::Stage { path } => add(path),
                BoundaryValues::Steady { .. } => {}
            }
        }
        files
    }
}

/// SHA-256 over the scene's canonical JSON and the bytes of every file it references, so a
/// checkpoint is never resumed under a changed scene or bed file.
pub fn scene_hash(scene: &Scene, base: &Path) -> Result<[u8; 32], SceneError> {
    let mut h = Sha256::new();
    h.update(serde_json::to_vec(scene).expect("a scene always serialises"));
    for rel in scene.referenced_files() {
        let p = base.join(&rel);
        let bytes = std::fs::read(&p).map_err(|source| SceneError::Read { path: p, source })?;
        h.update((rel.len() as u64).to_le_bytes());
        h.update(rel.as_bytes());
        h.update(bytes);
    }
    Ok(h.finalize().into())
}

/// Why a path named in a scene is not allowed (absolute, or climbing out with `..`), or `None`.
pub fn unsafe_relative_path(path: &str) -> Option<String> {
    let p = Path::new(path);
    if path.is_empty() {
        return Some("must name a file relative to the scene's folder".into());
    }
    if p.is_absolute() {
        return Some("must be relative to the scene's folder, not absolute".into());
    }
    if p.components().any(|c| matches!(c, Component::ParentDir)) {
        return Some("must stay inside the scene's folder (`..` is not allowed)".into());
    }
    None
}
