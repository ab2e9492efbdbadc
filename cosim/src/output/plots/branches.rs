//! The `branches` plot of a tree: one panel per branch of the root, its
//! buildings' T_b drawn as in `temperatures`.

use std::path::{Path, PathBuf};

use super::lines::{Figure, Panel};
use super::{
    register, save, temperature_band, temperature_lines, PlotData, MAX_BUILDINGS_ONE_BY_ONE, SIZE,
};
use crate::output::OutputError;

/// A branch of a tree for [`draw_branches`]: its first building's name and
/// the positions of its buildings in [`PlotData::buildings`].
#[derive(Debug, Clone)]
pub struct Branch {
    /// The child of the root the branch starts at.
    pub root: String,
    /// Its buildings (pre-order).
    pub buildings: Vec<usize>,
}

/// Draws `branches.png` and `branches.svg` into `dir`: one panel per
/// branch; returns the files written.
pub fn draw_branches(
    dir: &Path,
    data: &PlotData<'_>,
    branches: &[Branch],
) -> Result<Vec<PathBuf>, OutputError> {
    register()?;
    let hours: Vec<f64> = data.time_s.iter().map(|t| t / 3600.0).collect();
    let panels = branches
        .iter()
        .map(|branch| {
            let sub = PlotData {
                buildings: branch
                    .buildings
                    .iter()
                    .filter_map(|&i| data.buildings.get(i).copied())
                    .collect(),
                ..data.clone()
            };
            let traces = if sub.buildings.len() > MAX_BUILDINGS_ONE_BY_ONE {
                temperature_band(&sub, &hours)
            } else {
                temperature_lines(&sub, &hours)
            };
            Panel {
                title: format!(
                    "Branch {} ({} buildings): building temperatures",
                    branch.root,
                    sub.buildings.len()
                ),
                y_label: "Temperature [°C]".to_owned(),
                traces,
                log_y: false,
            }
        })
        .collect();
    let figure = Figure {
        panels,
        x_max_h: data.duration_s / 3600.0,
    };
    // 400 px per panel.
    let height = 400 * u32::try_from(branches.len().max(1)).unwrap_or(1);
    save(&figure, dir, "branches", (SIZE.0, height))
}
