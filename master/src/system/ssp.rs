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
//!
//! Parameter values come from the `<ssd:ParameterBinding>`s: a parameter set file (`source`, an `.ssv` relative to
//! the .ssd's folder) or values inline. On the system, a parameter is named after its component
//! (`plant.mass_kg`, `controller.s_dis`); on a component, by the component's own variable name. A binding's
//! `prefix` is prepended to the names. A `.ssp` archive is read through its `SystemStructure.ssd`
//! ([`super::ssp_archive`]).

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
    /// `(name, value)` from the parameter bindings, by the plant's own names.
    pub plant_params: Vec<(String, String)>,
    pub controller_params: Vec<(String, String)>,
}

/// The `(name, value text)` of every parameter of a parameter set (`<ssv:ParameterSet>`), `file` naming it.
fn parameter_set(set: roxmltree::Node, file: &str) -> Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    let Some(params) = child(set, "Parameters") else {
        return Ok(out);
    };
    for p in params
        .children()
        .filter(|c| c.is_element() && c.tag_name().name() == "Parameter")
    {
        let name = p
            .attribute("name")
            .ok_or_else(|| Error::new(format!("{file}: a <ssv:Parameter> has no name")))?;
        let Some(v) = p.children().find(|c| c.is_element()) else {
            bail!("{file}: parameter {name:?} has no value");
        };
        let ty = v.tag_name().name();
        if !matches!(
            ty,
            "Real" | "Integer" | "Boolean" | "String" | "Enumeration"
        ) {
            bail!("{file}: parameter {name:?}: values of type {ty} are not supported");
        }
        let value = v.attribute("value").ok_or_else(|| {
            Error::new(format!("{file}: parameter {name:?} has no value attribute"))
        })?;
        out.push((name.to_string(), value.to_string()));
    }
    Ok(out)
}

fn parse_xml<'i>(text: &'i str, file: &str) -> Result<roxmltree::Document<'i>> {
    let opts = roxmltree::ParsingOptions {
        allow_dtd: false,
        ..Default::default()
    };
    roxmltree::Document::parse_with_options(text, opts)
        .map_err(|e| Error::new(format!("{file}: not valid XML: {e}")))
}

/// The parameters of the `<ssd:ParameterBindings>` of `element` (the system or a component), with their prefix.
fn bindings(element: roxmltree::Node, base: &Path, origin: &str) -> Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    let Some(bs) = child(element, "ParameterBindings") else {
        return Ok(out);
    };
    for b in bs
        .children()
        .filter(|c| c.is_element() && c.tag_name().name() == "ParameterBinding")
    {
        let prefix = b.attribute("prefix").unwrap_or("");
        let mut found = Vec::new();
        if let Some(src) = b.attribute("source") {
            let p = base.join(src.strip_prefix("file:").unwrap_or(src));
            let file = p.display().to_string();
            let text = std::fs::read_to_string(&p).map_err(|e| {
                io_error(
                    &p,
                    &format!("cannot read (the parameter set of {origin})"),
                    e,
                )
            })?;
            let doc = parse_xml(&text, &file)?;
            found.extend(parameter_set(doc.root_element(), &file)?);
        }
        if let Some(values) = child(b, "ParameterValues") {
            for set in values
                .children()
                .filter(|c| c.is_element() && c.tag_name().name() == "ParameterSet")
            {
                found.extend(parameter_set(set, origin)?);
            }
        }
        out.extend(found.into_iter().map(|(n, v)| (format!("{prefix}{n}"), v)));
    }
    Ok(out)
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
    let doc = parse_xml(&text, &path.display().to_string())?;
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
    let origin = path.display().to_string();
    let mut components = Vec::new();
    let mut component_params = Vec::new();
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
            component_params.push(bindings(c, base, &format!("{origin}, component {name}"))?);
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
    let (mut plant_params, mut controller_params) = (
        component_params[1 - ci].clone(),
        component_params[ci].clone(),
    );
    for (name, value) in bindings(system, base, &origin)? {
        let split = name.split_once('.');
        match split {
            Some((c, n)) if c == plant.0 => plant_params.push((n.to_string(), value)),
            Some((c, n)) if c == controller.0 => controller_params.push((n.to_string(), value)),
            _ => bail!(
                "{origin}: parameter {name:?} of the system's parameter set names neither the plant {:?} nor the \
                 controller {:?} (expected {}.NAME or {}.NAME)",
                plant.0,
                controller.0,
                plant.0,
                controller.0
            ),
        }
    }
    Ok(SspSystem {
        plant: resolve(&plant.1),
        controller: resolve(&controller.1),
        mapping,
        plant_params,
        controller_params,
    })
}
