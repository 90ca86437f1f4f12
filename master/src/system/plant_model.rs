//! The quasi-static model of the plant that runs (for the DP bound, its replay and the SOC correction), and what
//! the controller is told of it.
//!
//! The model of our HevPlant is its own parameters on its own maps: the folder its `maps_dir` parameter names, else
//! the `resources/` folder of the plant FMU file itself (so a plant repacked with other maps is modelled with
//! those). Another plant has no model unless the user names one (`--plant-model`): the commands that need one
//! refuse, saying why, rather than bound another vehicle with ours.
//!
//! The controller keeps the nominal model unless told otherwise ([`ControllerModel`]): by default only the plant's
//! modelling modes ([`MODE_PARAMETERS`]) reach it, never its physical constants or maps.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::bail;
use crate::error::{io_error, Error, Result};
use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::powertrain::Powertrain;

/// The plant parameters that choose how the powertrain is modelled, not what it is: copied to our controller by
/// default so that its model computes the same quantities the plant does. Only those the controller has are copied.
pub const MODE_PARAMETERS: &[&str] = &["split", "arbitration", "em_no_load_loss", "shift_logic"];

/// What our controller is told of the plant (`--controller-model`, the system file's `controller_model`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerModel {
    /// The controller's own constants and maps (the nominal vehicle): only the plant's modelling modes are copied.
    #[default]
    Nominal,
    /// The controller given the true model: every powertrain constant of the plant, and its maps folder.
    Plant,
}

impl ControllerModel {
    pub fn as_str(self) -> &'static str {
        match self {
            ControllerModel::Nominal => "nominal",
            ControllerModel::Plant => "plant",
        }
    }
}

/// The plant model file of `--plant-model`: `maps` (a folder with the file names of data/maps, relative to this
/// file) and `[params]`, any [`PlantParams`] fields (the others keep the default vehicle's values).
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    maps: PathBuf,
    #[serde(default)]
    params: toml::Table,
}

/// A model the user named: a maps folder (with the default vehicle's constants), or a TOML [`ModelFile`].
pub fn read_model(path: &Path) -> Result<(PlantParams, PathBuf)> {
    if path.is_dir() {
        return Ok((PlantParams::default(), path.to_path_buf()));
    }
    let what = || format!("plant model {}", path.display());
    let text = std::fs::read_to_string(path).map_err(|e| {
        io_error(
            path,
            "cannot read the plant model (a maps folder or a TOML file)",
            e,
        )
    })?;
    let f: ModelFile = toml::from_str(&text).map_err(|e| Error::new(format!("{}: {e}", what())))?;
    let mut table = toml::Table::try_from(PlantParams::default())
        .map_err(|e| Error::new(format!("internal: {e}")))?;
    for (k, v) in f.params {
        if !table.contains_key(&k) {
            let known: Vec<&str> = table.keys().map(String::as_str).collect();
            bail!(
                "{}: params.{k} is not a plant parameter (one of {})",
                what(),
                known.join(", ")
            );
        }
        table.insert(k, v);
    }
    let params: PlantParams = table
        .try_into()
        .map_err(|e| Error::new(format!("{}: params: {e}", what())))?;
    params
        .validate()
        .map_err(|e| Error::new(format!("{}: {e}", what())))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let maps = if f.maps.is_relative() {
        base.join(&f.maps)
    } else {
        f.maps
    };
    Ok((params, maps))
}

/// The quasi-static powertrain of `params` on the maps of `dir`; the error names the file and line.
pub fn build(params: PlantParams, dir: &Path, origin: &str) -> Result<Arc<Powertrain>> {
    params.validate().map_err(|e| {
        Error::new(format!(
            "the quasi-static model of the plant (for the DP and the SOC correction): {e}"
        ))
    })?;
    if !dir.is_dir() {
        bail!(
            "{origin}: the maps folder {} is not a folder",
            dir.display()
        );
    }
    let maps = Maps::cached_from_dir(dir).map_err(|e| Error::new(format!("{origin}: {e}")))?;
    Ok(Arc::new(Powertrain::new(params, maps)))
}
