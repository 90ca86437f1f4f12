//! SSP 1.0 archives (`.ssp`): a system packaged with its FMUs, for any SSP tool, and read back by
//! `--system FILE.ssp`.
//!
//! The archive `hevsim export-ssp` writes holds:
//!
//! - `SystemStructure.ssd`: the system `HevSystem` with the components `plant` and `controller` (sources
//!   `resources/<plant file>`, `resources/<controller file>`), their connectors (every connected variable, by the
//!   plant's own names), the system's input `speed_ref` and outputs for the connected plant outputs the controller
//!   does not read (`fuel_mass`, `distance`, ...), the connections (a user-given factor as a
//!   `LinearTransformation`), a parameter binding to the parameter set and the default experiment (the cycle's
//!   start and end times);
//! - `resources/HevSystem.ssv`: the parameter set, `plant.NAME` and `controller.NAME` for every `--set` (typed as
//!   the FMU declares the variable);
//! - the two FMUs, as they are.
//!
//! The communication step (1 s) and the drive cycle are not part of SSP 1.0: a tool that runs the archive supplies
//! them (the default experiment gives the times).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::signals::{Direction, CONTROLLER_INPUTS, SIGNALS};
use super::{LoadedSystem, SystemSpec};
use crate::bail;
use crate::error::{io_error, Error, Result};
use crate::fmi::connections::ScaleSource;
use crate::fmi::{ParsedModelDescription, ScalarType};

/// The parameter set's path in the archive.
pub const PARAMETER_SET: &str = "resources/HevSystem.ssv";

const NS: &str = "xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" \
                  xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\"";

/// XML text with `&`, `<`, `>` and `"` escaped (attribute values).
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            _ => o.push(c),
        }
    }
    o
}

/// A number in the shortest form that reads back to the same bits.
fn num(x: f64) -> String {
    format!("{x:?}")
}

fn ssc_type(ty: ScalarType) -> &'static str {
    match ty {
        ScalarType::Real => "Real",
        ScalarType::Integer | ScalarType::Enumeration => "Integer",
        ScalarType::Boolean => "Boolean",
        ScalarType::String => "String",
    }
}

fn connector(out: &mut String, name: &str, kind: &str, ty: &str) {
    out.push_str(&format!(
        "          <ssd:Connector name=\"{}\" kind=\"{kind}\"><ssc:{ty}/></ssd:Connector>\n",
        esc(name)
    ));
}

/// The SystemStructure.ssd of `sys` (component sources `plant_src`, `controller_src`), from `t0` to `stop`.
pub fn ssd_text(
    sys: &LoadedSystem,
    plant_src: &str,
    controller_src: &str,
    t0: f64,
    stop: f64,
) -> String {
    let conns = &sys.wiring.plant.connections;
    let is_ctrl_input = |s: usize| CONTROLLER_INPUTS.contains(&s);
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str(&format!(
        "<ssd:SystemStructureDescription version=\"1.0\" name=\"HevSystem\" generationTool=\"hevsim {}\" {NS}>\n",
        env!("CARGO_PKG_VERSION")
    ));
    x.push_str("  <ssd:System name=\"HevSystem\">\n    <ssd:Connectors>\n");
    for c in conns {
        let sig = &SIGNALS[c.signal];
        if sig.direction == Direction::PlantInput && sig.name == "speed_ref" {
            x.push_str(&format!(
                "      <ssd:Connector name=\"{}\" kind=\"input\"><ssc:Real/></ssd:Connector>\n",
                sig.name
            ));
        } else if sig.direction == Direction::PlantOutput && !is_ctrl_input(c.signal) {
            x.push_str(&format!(
                "      <ssd:Connector name=\"{}\" kind=\"output\"><ssc:{}/></ssd:Connector>\n",
                sig.name,
                ssc_type(c.ty)
            ));
        }
    }
    x.push_str("    </ssd:Connectors>\n");
    x.push_str(&format!(
        "    <ssd:ParameterBindings>\n      <ssd:ParameterBinding source=\"{PARAMETER_SET}\"/>\n    </ssd:ParameterBindings>\n"
    ));
    x.push_str("    <ssd:Elements>\n");
    x.push_str(&format!(
        "      <ssd:Component name=\"plant\" type=\"application/x-fmu-sharedlibrary\" source=\"{}\">\n        <ssd:Connectors>\n",
        esc(plant_src)
    ));
    for c in conns {
        let kind = match SIGNALS[c.signal].direction {
            Direction::PlantInput => "input",
            Direction::PlantOutput => "output",
        };
        connector(&mut x, &c.theirs, kind, ssc_type(c.ty));
    }
    x.push_str("        </ssd:Connectors>\n      </ssd:Component>\n");
    x.push_str(&format!(
        "      <ssd:Component name=\"controller\" type=\"application/x-fmu-sharedlibrary\" source=\"{}\">\n        <ssd:Connectors>\n",
        esc(controller_src)
    ));
    for &s in &CONTROLLER_INPUTS {
        connector(&mut x, SIGNALS[s].name, "input", "Real");
    }
    connector(&mut x, "em_torque_cmd", "output", "Real");
    x.push_str("        </ssd:Connectors>\n      </ssd:Component>\n    </ssd:Elements>\n");
    x.push_str("    <ssd:Connections>\n");
    for c in conns {
        let sig = &SIGNALS[c.signal];
        // SSP: end = factor * start. Only a factor the user gave is written: one from units is found again by the
        // reader from the FMUs' unit definitions.
        let user = c.scale.source == ScaleSource::User && c.scale.factor != 1.0;
        let transform = |f: f64| format!("<ssc:LinearTransformation factor=\"{}\"/>", num(f));
        let theirs = esc(&c.theirs);
        let line = match sig.direction {
            Direction::PlantInput if sig.name == "speed_ref" => format!(
                "<ssd:Connection startConnector=\"speed_ref\" endElement=\"plant\" endConnector=\"{theirs}\""
            ),
            Direction::PlantInput => format!(
                "<ssd:Connection startElement=\"controller\" startConnector=\"{}\" endElement=\"plant\" endConnector=\"{theirs}\"",
                sig.name
            ),
            Direction::PlantOutput if is_ctrl_input(c.signal) => format!(
                "<ssd:Connection startElement=\"plant\" startConnector=\"{theirs}\" endElement=\"controller\" endConnector=\"{}\"",
                sig.name
            ),
            Direction::PlantOutput => format!(
                "<ssd:Connection startElement=\"plant\" startConnector=\"{theirs}\" endConnector=\"{}\"",
                sig.name
            ),
        };
        let factor = match sig.direction {
            Direction::PlantInput => c.scale.factor,
            Direction::PlantOutput => 1.0 / c.scale.factor,
        };
        if user {
            x.push_str(&format!(
                "      {line}>{}</ssd:Connection>\n",
                transform(factor)
            ));
        } else {
            x.push_str(&format!("      {line}/>\n"));
        }
    }
    x.push_str("    </ssd:Connections>\n  </ssd:System>\n");
    x.push_str(&format!(
        "  <ssd:DefaultExperiment startTime=\"{}\" stopTime=\"{}\"/>\n",
        num(t0),
        num(stop)
    ));
    x.push_str("</ssd:SystemStructureDescription>\n");
    x
}

/// The SSP type element of a variable's value.
fn ssv_type(md: &ParsedModelDescription, name: &str, fmu: &Path) -> Result<&'static str> {
    match md.variable(name) {
        Some(v) => Ok(ssc_type(v.ty)),
        None => bail!("{}: no variable {name:?}", fmu.display()),
    }
}

/// The parameter set of `spec`'s assignments.
pub fn ssv_text(sys: &LoadedSystem, spec: &SystemSpec) -> Result<String> {
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str(
        "<ssv:ParameterSet version=\"1.0\" name=\"HevSystem\" \
         xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\">\n  <ssv:Parameters>\n",
    );
    let sets = [
        (
            "plant",
            sys.plant.description(),
            &spec.plant_params,
            &spec.plant,
        ),
        (
            "controller",
            sys.controller.description(),
            &spec.controller_params,
            &spec.controller,
        ),
    ];
    for (component, md, params, fmu) in sets {
        for (name, value) in params {
            let ty = ssv_type(md, name, fmu)?;
            x.push_str(&format!(
                "    <ssv:Parameter name=\"{component}.{}\"><ssv:{ty} value=\"{}\"/></ssv:Parameter>\n",
                esc(name),
                esc(value.trim())
            ));
        }
    }
    x.push_str("  </ssv:Parameters>\n</ssv:ParameterSet>\n");
    Ok(x)
}

/// The components' sources in the archive: `resources/<file name>` of each FMU (they must differ).
pub fn sources(spec: &SystemSpec) -> Result<(String, String)> {
    let file_name = |p: &Path| -> Result<String> {
        p.file_name()
            .and_then(|n| n.to_str())
            .map(String::from)
            .ok_or_else(|| Error::new(format!("{}: not a file name", p.display())))
    };
    let (pn, cn) = (file_name(&spec.plant)?, file_name(&spec.controller)?);
    if pn == cn {
        bail!(
            "{} and {}: the plant and the controller FMU need different file names in an SSP archive",
            spec.plant.display(),
            spec.controller.display()
        );
    }
    Ok((format!("resources/{pn}"), format!("resources/{cn}")))
}

/// Write `sys` (loaded from `spec`) as the SSP archive `out`, atomically (a temporary file renamed over it).
pub fn write(out: &Path, spec: &SystemSpec, sys: &LoadedSystem, t0: f64, stop: f64) -> Result<()> {
    let (plant_src, controller_src) = sources(spec)?;
    let ssd = ssd_text(sys, &plant_src, &controller_src, t0, stop);
    let ssv = ssv_text(sys, spec)?;
    let mut tmp = out.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let werr =
        |e: &dyn std::fmt::Display| Error::new(format!("{}: cannot write: {e}", out.display()));
    let file = std::fs::File::create(&tmp).map_err(|e| io_error(out, "cannot write", e))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let mut add = |name: &str, bytes: &[u8]| -> Result<()> {
        zip.start_file(name, opts).map_err(|e| werr(&e))?;
        zip.write_all(bytes).map_err(|e| werr(&e))
    };
    add("SystemStructure.ssd", ssd.as_bytes())?;
    add(PARAMETER_SET, ssv.as_bytes())?;
    for (src, path) in [
        (&plant_src, &spec.plant),
        (&controller_src, &spec.controller),
    ] {
        let bytes = std::fs::read(path).map_err(|e| io_error(path, "cannot read", e))?;
        add(src, &bytes)?;
    }
    let file = zip.finish().map_err(|e| werr(&e))?;
    file.sync_all()
        .map_err(|e| io_error(out, "cannot write", e))?;
    std::fs::rename(&tmp, out).map_err(|e| io_error(out, "cannot write", e))
}

/// An unpacked .ssp archive: its folder lives as long as this value (the system's FMUs are loaded from it).
#[derive(Debug)]
pub struct Unpacked {
    dir: tempfile::TempDir,
}

impl Unpacked {
    pub fn ssd(&self) -> PathBuf {
        self.dir.path().join("SystemStructure.ssd")
    }
}

/// Unpack `path` (refusing entries that leave the folder); it must hold a SystemStructure.ssd.
pub fn unpack(path: &Path) -> Result<Arc<Unpacked>> {
    let at = |what: String| Error::new(format!("{}: {what}", path.display()));
    let file = std::fs::File::open(path).map_err(|e| io_error(path, "cannot read", e))?;
    let mut z = zip::ZipArchive::new(file).map_err(|e| at(format!("not a zip archive: {e}")))?;
    let dir = tempfile::Builder::new()
        .prefix("hevsim-ssp-")
        .tempdir()
        .map_err(|e| at(format!("cannot create a folder to unpack it: {e}")))?;
    for i in 0..z.len() {
        let mut e = z.by_index(i).map_err(|e| at(format!("entry {i}: {e}")))?;
        let ename = e.name().map(|n| n.to_string()).unwrap_or_default();
        let Some(rel) = e.enclosed_name() else {
            bail!(
                "{}: entry {ename:?} leaves the archive's folder",
                path.display()
            );
        };
        let dest = dir.path().join(rel);
        if e.is_dir() {
            std::fs::create_dir_all(&dest).map_err(|e| io_error(&dest, "cannot create", e))?;
            continue;
        }
        if let Some(p) = dest.parent() {
            std::fs::create_dir_all(p).map_err(|e| io_error(p, "cannot create", e))?;
        }
        let mut bytes = Vec::new();
        e.read_to_end(&mut bytes)
            .map_err(|err| at(format!("entry {ename:?}: {err}")))?;
        std::fs::write(&dest, bytes).map_err(|e| io_error(&dest, "cannot write", e))?;
    }
    let u = Unpacked { dir };
    if !u.ssd().is_file() {
        bail!(
            "{}: no SystemStructure.ssd at the archive's root",
            path.display()
        );
    }
    Ok(Arc::new(u))
}
