//! modelDescription.xml as other exporting tools write it: every variant here is valid FMI 2.0 and must be read,
//! with what a Co-Simulation master needs taken from it; DTDs and entities must be refused whatever else the
//! document holds.

use hevsim_fmi_import::{Causality, ParsedModelDescription, StartValue};

/// A small valid description; `edit` puts a variant into it.
fn description(edit: impl Fn(String) -> String) -> String {
    edit(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{abc}">
  <CoSimulation modelIdentifier="Gain"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="on" valueReference="0" causality="parameter" variability="fixed">
      <Boolean start="true"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2"/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"#
        .to_string(),
    )
}

/// A named change to the small description.
type Variant = (&'static str, Box<dyn Fn(String) -> String>);

fn parses(name: &str, xml: &str) -> ParsedModelDescription {
    match ParsedModelDescription::parse(xml) {
        Ok(md) => {
            assert_eq!(md.model_variables.len(), 3, "{name}");
            assert_eq!(md.co_simulation.model_identifier, "Gain", "{name}");
            assert_eq!(
                md.variable("y").map(|v| v.causality),
                Some(Causality::Output),
                "{name}"
            );
            md
        }
        Err(e) => panic!("{name}: a valid FMI 2.0 description is refused: {e}"),
    }
}

#[test]
fn variants_other_tools_write_are_read() {
    let with = |at: &'static str, text: &'static str| {
        move |s: String| s.replacen(at, &format!("{at}{text}"), 1)
    };
    let cases: Vec<Variant> = vec![
        (
            "XML Schema instance attributes on the root",
            Box::new(with(
                r#"guid="{abc}""#,
                r#" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="fmi2ModelDescription.xsd""#,
            )),
        ),
        (
            "vendor annotations",
            Box::new(with(
                "</ModelStructure>",
                r#"<VendorAnnotations><Tool name="SomeTool"><Settings a="1"/></Tool></VendorAnnotations>"#,
            )),
        ),
        (
            "annotations of a variable",
            Box::new(with(
                r#"<Real start="0"/>"#,
                r#"<Annotations><Tool name="SomeTool"><Hint/></Tool></Annotations>"#,
            )),
        ),
        (
            "an attribute of a later version on a variable",
            Box::new(with(r#"causality="input""#, r#" vendorHint="x""#)),
        ),
        (
            "an attribute of a later version on CoSimulation",
            Box::new(with(r#"modelIdentifier="Gain""#, r#" vendorFlag="true""#)),
        ),
        (
            "an element of a later version at the top",
            Box::new(with(
                "<CoSimulation modelIdentifier=\"Gain\"/>",
                "<VendorExtension/>",
            )),
        ),
        (
            "a Model Exchange interface beside Co-Simulation",
            Box::new(with(
                "<CoSimulation modelIdentifier=\"Gain\"/>",
                r#"<ModelExchange modelIdentifier="GainMe"/>"#,
            )),
        ),
        (
            "source files of the Co-Simulation interface",
            Box::new(|s: String| {
                s.replace(
                    r#"<CoSimulation modelIdentifier="Gain"/>"#,
                    r#"<CoSimulation modelIdentifier="Gain"><SourceFiles><File name="gain.c"/></SourceFiles></CoSimulation>"#,
                )
            }),
        ),
        (
            "comments and processing instructions",
            Box::new(with(
                "<ModelVariables>",
                "<!-- generated --><?vendor instruction?>",
            )),
        ),
        (
            "units, display units and a default experiment",
            Box::new(with(
                "<CoSimulation modelIdentifier=\"Gain\"/>",
                r#"<UnitDefinitions><Unit name="m/s"><BaseUnit m="1" s="-1"/><DisplayUnit name="km/h" factor="3.6"/></Unit></UnitDefinitions><DefaultExperiment startTime="0" stopTime="10" stepSize="1"/>"#,
            )),
        ),
        (
            "fmiVersion of a 2.0.x maintenance release",
            Box::new(|s: String| s.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="2.0.4""#)),
        ),
        (
            "no optional attribute or element at all",
            Box::new(|s: String| s),
        ),
    ];
    for (name, edit) in &cases {
        parses(name, &description(edit));
    }
}

#[test]
fn xs_lexical_forms_of_values_are_read() {
    // xs:boolean allows 1/0, xs:double exponents and surrounding whitespace (attribute values are collapsed).
    let md = parses(
        "xs lexical forms",
        &description(|s| {
            s.replace(r#"<Boolean start="true"/>"#, r#"<Boolean start="1"/>"#)
                .replace(r#"<Real start="0"/>"#, r#"<Real start=" 1E3 "/>"#)
        }),
    );
    assert_eq!(
        md.variable("on").unwrap().start,
        Some(StartValue::Boolean(true))
    );
    assert_eq!(
        md.variable("u").unwrap().start,
        Some(StartValue::Real(1000.0))
    );
}

#[test]
fn dtds_and_entities_are_refused() {
    let doctype = description(|s| {
        s.replacen(
            "<fmiModelDescription",
            "<!DOCTYPE fmiModelDescription [<!ENTITY name \"Gain\">]>\n<fmiModelDescription",
            1,
        )
        .replace(r#"modelName="Gain""#, r#"modelName="&name;""#)
    });
    let e = ParsedModelDescription::parse(&doctype)
        .unwrap_err()
        .to_string();
    assert!(e.contains("DOCTYPE"), "{e}");
    // An entity reference without any declaration is refused too, naming the line.
    let undeclared = description(|s| s.replace(r#"modelName="Gain""#, r#"modelName="&name;""#));
    let e = ParsedModelDescription::parse(&undeclared)
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2") && e.contains("&name;"), "{e}");
}
