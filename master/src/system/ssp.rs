//! Connections from an SSP 1.0 `SystemStructure.ssd` (`--system FILE.ssd`), the ecosystem's way to describe a
//! system of FMUs.
//!
//! The system has two components, the controller (the one whose `name` is `controller` or whose `source` is a
//! `HevController.fmu`) and the plant (the other one), and `<ssd:Connection>`s between them or with the system's
//! own connectors, which carry our names (`speed_ref` for the cycle reference, `fuel_mass`, `distance`, ... for
//! plant outputs the controller does not read):
//!
//! ```xml
//! <ssd:SystemStructureDescription version="1.0" name="hev"
//!     xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
//!     xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
//!   <ssd:System name="hev">
//!     <ssd:Elements>
//!       <ssd:Component name="plant" source="ThirdPartyCar.fmu"/>
//!       <ssd:Component name="controller" source="HevController.fmu"/>
//!     </ssd:Elements>
//!     <ssd:Connections>
//!       <ssd:Connection startConnector="speed_ref" endElement="plant" endConnector="v_ref_kmh"/>
//!       <ssd:Connection startElement="controller" startConnector="em_torque_cmd" endElement="plant" endConnector="motor_torque"/>
//!       <ssd:Connection startElement="plant" startConnector="pbatt_kw" endElement="controller" endConnector="battery_power">
//!         <ssc:LinearTransformation factor="1000"/>
//!       </ssd:Connection>
//!       <ssd:Connection startElement="plant" startConnector="odometer_m" endConnector="distance"/>
//!     </ssd:Connections>
//!   </ssd:System>
//! </ssd:SystemStructureDescription>
//! ```
//!
//! A `LinearTransformation` (SSP: end = factor * start + offset) becomes the mapping's factor; offsets are not
//! supported. Component sources are relative to the .ssd file's folder.

use std::path::{Path, PathBuf};

use super::mapping::{Mapping, Target};
use crate::bail;
use crate::error::{io_error, Error, Result};

/// What an .ssd file gives: the two FMU files and the mapping.
#[derive(Debug, Clone)]
pub struct SspSystem {
    pub plant: PathBuf,
    pub controller: PathBuf,
    pub mapping: Mapping,
}

fn is_controller(name: &str, source: &str) -> bool {
    name == "controller"
        || Path::new(source)
            .file_stem()
            .is_some_and(|s| s == "HevController")
}

/// The first child element named `tag` (any namespace).
fn child<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

/// Read an .ssd file.
pub fn read(path: &Path) -> Result<SspSystem> {
    let text = std::fs::read_to_string(path).map_err(|e| io_error(path, "cannot read", e))?;
    let at = |what: String| Error::new(format!("{}: {what}", path.display()));
    let opts = roxmltree::ParsingOptions {
        allow_dtd: false,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(&text, opts)
        .map_err(|e| at(format!("not valid XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "SystemStructureDescription" {
        return Err(at(format!(
            "<{}> is not an SSP SystemStructureDescription",
            root.tag_name().name()
        )));
    }
    let system = root
        .children()
        .find(|n| n.is_element() && n.tag_name().name() == "System")
        .ok_or_else(|| at("no <ssd:System>".into()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut components = Vec::new();
    if let Some(elements) = child(system, "Elements") {
        for c in elements
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == "Component")
        {
            let name = c
                .attribute("name")
                .ok_or_else(|| at("a <ssd:Component> has no name".into()))?;
            let source = c
                .attribute("source")
                .ok_or_else(|| at(format!("component {name:?} has no source")))?;
            components.push((name.to_string(), source.to_string()));
        }
    }
    if components.len() != 2 {
        bail!(
            "{}: expected two components (a plant and the controller), found {}",
            path.display(),
            components.len()
        );
    }
    let ci = match components
        .iter()
        .position(|(n, s)| is_controller(n, s))
    {
        Some(i) => i,
        None => bail!(
            "{}: no component is the controller (name it \"controller\" or use HevController.fmu as its source)",
            path.display()
        ),
    };
    let (controller, plant) = (&components[ci], &components[1 - ci]);
    let resolve = |s: &str| {
        let s = s.strip_prefix("file:").unwrap_or(s);
        let p = Path::new(s);
        if p.is_relative() {
            base.join(p)
        } else {
            p.to_path_buf()
        }
    };
    let mut mapping = Mapping::default();
    if let Some(conns) = child(system, "Connections") {
        for c in conns
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == "Connection")
        {
            let line = doc.text_pos_at(c.range().start).row;
            let origin = format!("{}, line {line}", path.display());
            let get = |a: &str| c.attribute(a).filter(|v| !v.is_empty());
            let (se, sc) = (get("startElement"), get("startConnector"));
            let (ee, ec) = (get("endElement"), get("endConnector"));
            let (Some(sc), Some(ec)) = (sc, ec) else {
                bail!("{origin}: a connection needs startConnector and endConnector");
            };
            let mut factor = None;
            if let Some(t) = child(c, "LinearTransformation") {
                let num = |a: &str, default: f64| -> Result<f64> {
                    match t.attribute(a) {
                        None => Ok(default),
                        Some(v) => v.parse().map_err(|_| {
                            Error::new(format!("{origin}: {a}={v:?} is not a number"))
                        }),
                    }
                };
                if num("offset", 0.0)? != 0.0 {
                    bail!(
                        "{origin}: LinearTransformation offsets are not supported (factors only)"
                    );
                }
                factor = Some(num("factor", 1.0)?);
            }
            let is = |e: Option<&str>, who: &(String, String)| e == Some(who.0.as_str());
            // (our name, their name, theirs = f * ours)
            let (ours, theirs, f) = if is(se, controller) && is(ee, plant) {
                (sc, ec, factor)
            } else if is(se, plant) && (is(ee, controller) || ee.is_none()) {
                // ours = factor * theirs
                (ec, sc, factor.map(|f| 1.0 / f))
            } else if se.is_none() && is(ee, plant) {
                (sc, ec, factor)
            } else {
                bail!(
                    "{origin}: connection {}.{sc} -> {}.{ec} is not between the plant {:?}, the controller {:?} and \
                     the system",
                    se.unwrap_or("(system)"),
                    ee.unwrap_or("(system)"),
                    plant.0,
                    controller.0
                );
            };
            mapping.insert(
                ours,
                Target::Variable {
                    name: theirs.to_string(),
                    factor: f,
                },
                &origin,
            )?;
        }
    }
    Ok(SspSystem {
        plant: resolve(&plant.1),
        controller: resolve(&controller.1),
        mapping,
    })
}
