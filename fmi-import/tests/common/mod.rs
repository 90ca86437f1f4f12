//! Test helpers: build the C gain FMU (gain.c) with the system C compiler, write .fmu archives (good ones with
//! the zip crate, hostile ones with a tiny hand-written zip writer that lets a test set any name, mode or size).
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

pub const GUID: &str = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}";
pub const GAIN_C: &str = include_str!("gain.c");

pub fn model_description(guid: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{guid}" generationTool="hevsim tests"
    variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Gain" canHandleVariableCommunicationStepSize="true"
      canInterpolateInputs="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/></Unit>
  </UnitDefinitions>
  <LogCategories><Category name="logAll"/><Category name="logStatusError"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="1"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real unit="m/s" start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real unit="km/h"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="tunable"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="steps" valueReference="0" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="resource_value" valueReference="1" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="0" causality="parameter" variability="tunable"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="0" causality="parameter" variability="tunable"><String start="gain"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1 3"/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1 3"/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#
    )
}

/// A folder removed at the end of the test process.
fn build_dir() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().unwrap()).path()
}

/// Compile gain.c (written into a temp dir) into a shared library with extra `-D` defines.
pub fn compile_gain(defines: &[&str]) -> PathBuf {
    let tag = if defines.is_empty() {
        "plain".to_string()
    } else {
        defines
            .join("_")
            .replace(|c: char| !c.is_ascii_alphanumeric(), "_")
    };
    let dir = build_dir().join(&tag);
    std::fs::create_dir_all(&dir).unwrap();
    let src = dir.join("gain.c");
    std::fs::write(&src, GAIN_C).unwrap();
    let out = dir.join("Gain.so");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let mut cmd = Command::new(cc);
    cmd.args(["-shared", "-fPIC", "-O1", "-Wall", "-Wextra", "-o"])
        .arg(&out)
        .arg(&src);
    for d in defines {
        cmd.arg(format!("-D{d}"));
    }
    let res = cmd.output().expect("run the C compiler");
    assert!(
        res.status.success(),
        "compiling gain.c failed:\n{}",
        String::from_utf8_lossy(&res.stderr)
    );
    out
}

/// The plain gain library, compiled once per test binary.
pub fn gain_so() -> &'static [u8] {
    static SO: OnceLock<Vec<u8>> = OnceLock::new();
    SO.get_or_init(|| std::fs::read(compile_gain(&[])).unwrap())
}

/// Write a zip with the zip crate (deflate), entries in the given order.
pub fn write_zip(path: &Path, entries: &[(&str, &[u8])]) {
    let f = std::fs::File::create(path).unwrap();
    let mut z = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    for (name, data) in entries {
        z.start_file(*name, opts).unwrap();
        z.write_all(data).unwrap();
    }
    z.finish().unwrap();
}

/// A complete gain FMU: modelDescription.xml, binaries/linux64/Gain.so, resources/data.txt.
pub fn gain_fmu(dir: &Path) -> PathBuf {
    gain_fmu_with(dir, "Gain.fmu", &model_description(GUID), gain_so())
}

pub fn gain_fmu_with(dir: &Path, file: &str, md: &str, so: &[u8]) -> PathBuf {
    let path = dir.join(file);
    write_zip(
        &path,
        &[
            ("modelDescription.xml", md.as_bytes()),
            ("binaries/linux64/Gain.so", so),
            ("resources/data.txt", b"42\n"),
        ],
    );
    path
}

/// One entry of a hand-written zip.
pub struct RawEntry {
    pub name: Vec<u8>,
    pub data: Vec<u8>,
    /// Unix mode (type and permission bits) stored in the external attributes.
    pub mode: u32,
    /// Override the declared uncompressed size.
    pub declared_size: Option<u32>,
}

impl RawEntry {
    pub fn file(name: &str, data: &[u8]) -> RawEntry {
        RawEntry {
            name: name.as_bytes().to_vec(),
            data: data.to_vec(),
            mode: 0o100644,
            declared_size: None,
        }
    }
    pub fn symlink(name: &str, target: &str) -> RawEntry {
        RawEntry {
            name: name.as_bytes().to_vec(),
            data: target.as_bytes().to_vec(),
            mode: 0o120777,
            declared_size: None,
        }
    }
}

pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// A stored (uncompressed) zip exactly as described: no name checks, duplicates allowed.
pub fn write_raw_zip(path: &Path, entries: &[RawEntry]) {
    let mut out: Vec<u8> = Vec::new();
    let mut central: Vec<u8> = Vec::new();
    let p16 = |v: &mut Vec<u8>, x: u16| v.extend_from_slice(&x.to_le_bytes());
    let p32 = |v: &mut Vec<u8>, x: u32| v.extend_from_slice(&x.to_le_bytes());
    for e in entries {
        let offset = out.len() as u32;
        let crc = crc32(&e.data);
        let csize = e.data.len() as u32;
        let usize_ = e.declared_size.unwrap_or(csize);
        p32(&mut out, 0x0403_4b50);
        p16(&mut out, 20);
        p16(&mut out, 0x0800); // UTF-8 names
        p16(&mut out, 0); // stored
        p16(&mut out, 0);
        p16(&mut out, 0x21);
        p32(&mut out, crc);
        p32(&mut out, csize);
        p32(&mut out, usize_);
        p16(&mut out, e.name.len() as u16);
        p16(&mut out, 0);
        out.extend_from_slice(&e.name);
        out.extend_from_slice(&e.data);

        p32(&mut central, 0x0201_4b50);
        p16(&mut central, (3 << 8) | 20); // made by Unix
        p16(&mut central, 20);
        p16(&mut central, 0x0800);
        p16(&mut central, 0);
        p16(&mut central, 0);
        p16(&mut central, 0x21);
        p32(&mut central, crc);
        p32(&mut central, csize);
        p32(&mut central, usize_);
        p16(&mut central, e.name.len() as u16);
        p16(&mut central, 0);
        p16(&mut central, 0);
        p16(&mut central, 0);
        p16(&mut central, 0);
        p32(&mut central, e.mode << 16);
        p32(&mut central, offset);
        central.extend_from_slice(&e.name);
    }
    let cd_offset = out.len() as u32;
    let cd_size = central.len() as u32;
    out.extend_from_slice(&central);
    p32(&mut out, 0x0605_4b50);
    p16(&mut out, 0);
    p16(&mut out, 0);
    p16(&mut out, entries.len() as u16);
    p16(&mut out, entries.len() as u16);
    p32(&mut out, cd_size);
    p32(&mut out, cd_offset);
    p16(&mut out, 0);
    std::fs::write(path, out).unwrap();
}

/// Every path (files and folders) under `dir`, relative.
pub fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    fn walk(base: &Path, d: &Path, out: &mut Vec<String>) {
        if let Ok(rd) = std::fs::read_dir(d) {
            for e in rd.flatten() {
                let p = e.path();
                out.push(p.strip_prefix(base).unwrap().display().to_string());
                if p.is_dir() && !p.is_symlink() {
                    walk(base, &p, out);
                }
            }
        }
    }
    walk(dir, dir, &mut out);
    out.sort();
    out
}
