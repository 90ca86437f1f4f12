//! Where things are: the default FMU folder and the output folder.

use std::path::{Path, PathBuf};

use crate::bail;
use crate::error::{io_error, Result};

/// Environment variable naming the folder with HevPlant.fmu and HevController.fmu.
pub const FMU_DIR_ENV: &str = "HEVSIM_FMU_DIR";

/// The default FMU folder: `$HEVSIM_FMU_DIR`, else the `fmu` folder next to the executable's folder
/// (`target/release/hevsim` -> `target/fmu`, where `cargo xtask fmus` writes them), else `./target/fmu`.
pub fn default_fmu_dir() -> PathBuf {
    if let Some(d) = std::env::var_os(FMU_DIR_ENV) {
        return PathBuf::from(d);
    }
    if let Ok(exe) = std::env::current_exe() {
        // target/release/hevsim, or target/release/deps/<test> for the crate's own tests.
        for up in exe.ancestors().skip(2).take(2) {
            let d = up.join("fmu");
            if d.join("HevPlant.fmu").is_file() {
                return d;
            }
        }
    }
    PathBuf::from("target/fmu")
}

/// `given`, or `file` in the default FMU folder; a missing file is an error saying how to build it.
pub fn fmu_path(given: Option<&Path>, file: &str) -> Result<PathBuf> {
    let p = match given {
        Some(p) => p.to_path_buf(),
        None => default_fmu_dir().join(file),
    };
    if !p.is_file() {
        if given.is_some() {
            bail!("{}: no such FMU file", p.display());
        }
        bail!(
            "{}: no such FMU file; build the FMUs with `cargo xtask fmus` (writes target/fmu/), or set {FMU_DIR_ENV} \
             or pass the path explicitly",
            p.display()
        );
    }
    Ok(p)
}

/// Create the output folder (and its parents).
pub fn output_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| io_error(dir, "cannot create the output folder", e))
}
