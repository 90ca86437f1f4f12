//! Hostile or broken archives and XML: refused with a message naming the entry, and nothing written outside
//! the private extraction folder (which is removed again).

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};

use common::*;
use hevsim_fmi_import::LoadOptions;
use hevsim_fmi_import::{ExtractLimits, Fmu, ImportError};

struct Sandbox {
    _dir: tempfile::TempDir,
    root: PathBuf,
    /// Where the extraction folder is created.
    extract: PathBuf,
}

fn sandbox() -> Sandbox {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let extract = root.join("a/b/extract");
    std::fs::create_dir_all(&extract).unwrap();
    Sandbox {
        _dir: dir,
        root,
        extract,
    }
}

fn load_in(sb: &Sandbox, fmu: &Path) -> Result<Fmu, ImportError> {
    Fmu::load_with(
        fmu,
        &LoadOptions {
            temp_parent: Some(sb.extract.clone()),
            ..LoadOptions::default()
        },
    )
}

/// Load must fail with UnsafeEntry naming `entry`, and leave the sandbox as it was (only the .fmu and the
/// empty extract folder chain).
fn assert_refused(sb: &Sandbox, fmu: &Path, entry: &str, reason_part: &str) {
    let before = tree(&sb.root);
    let e = load_in(sb, fmu).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(e, ImportError::UnsafeEntry { .. }),
        "expected UnsafeEntry, got: {text}"
    );
    assert!(text.contains(entry), "entry {entry:?} not named in: {text}");
    assert!(text.contains(reason_part), "{reason_part:?} not in: {text}");
    assert!(text.contains(&fmu.display().to_string()), "{text}");
    assert_eq!(tree(&sb.root), before, "something was left behind");
    assert!(tree(&sb.extract).is_empty());
}

fn md_entry() -> RawEntry {
    RawEntry::file("modelDescription.xml", model_description(GUID).as_bytes())
}

#[test]
fn path_traversal_is_refused() {
    let sb = sandbox();
    let fmu = sb.root.join("dotdot.fmu");
    write_raw_zip(
        &fmu,
        &[
            md_entry(),
            RawEntry::file("resources/../../evil.txt", b"pwned"),
        ],
    );
    assert_refused(&sb, &fmu, "resources/../../evil.txt", "..");
    assert!(!sb.extract.join("evil.txt").exists());
    assert!(!sb.root.join("a/b/evil.txt").exists());
}

#[test]
fn absolute_path_is_refused() {
    let sb = sandbox();
    let target = sb.root.join("abs-evil.txt");
    let fmu = sb.root.join("abs.fmu");
    write_raw_zip(
        &fmu,
        &[
            md_entry(),
            RawEntry::file(target.to_str().unwrap(), b"pwned"),
        ],
    );
    assert_refused(&sb, &fmu, target.to_str().unwrap(), "absolute path");
    assert!(!target.exists());
}

#[test]
fn drive_letter_and_backslash_are_refused() {
    let sb = sandbox();
    let fmu = sb.root.join("drive.fmu");
    write_raw_zip(&fmu, &[md_entry(), RawEntry::file("C:/evil.txt", b"x")]);
    assert_refused(&sb, &fmu, "C:/evil.txt", "drive letter");

    let fmu = sb.root.join("backslash.fmu");
    write_raw_zip(&fmu, &[md_entry(), RawEntry::file("..\\evil.txt", b"x")]);
    assert_refused(&sb, &fmu, "evil.txt", "backslash");
}

#[test]
fn symlink_is_refused() {
    let sb = sandbox();
    let fmu = sb.root.join("symlink.fmu");
    write_raw_zip(
        &fmu,
        &[
            md_entry(),
            RawEntry::symlink("resources/escape", sb.root.to_str().unwrap()),
            RawEntry::file("resources/escape/evil.txt", b"x"),
        ],
    );
    assert_refused(&sb, &fmu, "resources/escape", "symbolic link");
    assert!(!sb.root.join("evil.txt").exists());
}

#[test]
fn duplicates_are_refused() {
    let sb = sandbox();
    let fmu = sb.root.join("dup.fmu");
    write_raw_zip(
        &fmu,
        &[
            md_entry(),
            RawEntry::file("resources/data.txt", b"1"),
            RawEntry::file("resources/data.txt", b"2"),
        ],
    );
    assert_refused(&sb, &fmu, "resources/data.txt", "duplicate");

    // the same path spelled differently
    let fmu = sb.root.join("dup2.fmu");
    write_raw_zip(
        &fmu,
        &[
            md_entry(),
            RawEntry::file("resources/data.txt", b"1"),
            RawEntry::file("resources/./data.txt", b"2"),
        ],
    );
    assert_refused(&sb, &fmu, "resources/./data.txt", "duplicate");
}

#[test]
fn zip_bomb_ratio_is_refused() {
    let sb = sandbox();
    let fmu = sb.root.join("bomb.fmu");
    // 16 MiB of zeros deflates about 1000:1
    let f = std::fs::File::create(&fmu).unwrap();
    let mut z = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    z.start_file("modelDescription.xml", opts).unwrap();
    z.write_all(model_description(GUID).as_bytes()).unwrap();
    z.start_file("resources/zeros.bin", opts).unwrap();
    let block = vec![0u8; 1 << 20];
    for _ in 0..16 {
        z.write_all(&block).unwrap();
    }
    z.finish().unwrap();
    assert!(std::fs::metadata(&fmu).unwrap().len() < 1 << 20);
    assert_refused(&sb, &fmu, "resources/zeros.bin", "zip bomb");
}

#[test]
fn huge_declared_size_is_refused() {
    let sb = sandbox();
    let fmu = sb.root.join("huge.fmu");
    let mut big = RawEntry::file("resources/big.bin", b"small");
    big.declared_size = Some(3 << 30); // 3 GiB declared
    write_raw_zip(&fmu, &[md_entry(), big]);
    assert_refused(&sb, &fmu, "resources/big.bin", "over the limit");

    // the total of several entries, each under the limit
    let fmu = sb.root.join("total.fmu");
    let mut all = vec![RawEntry::file("modelDescription.xml", b"<x/>")];
    all.extend((0..3).map(|i| RawEntry::file(&format!("resources/part{i}.bin"), &[1u8; 4000])));
    write_raw_zip(&fmu, &all);
    let before = tree(&sb.root);
    let e = Fmu::load_with(
        &fmu,
        &LoadOptions {
            limits: ExtractLimits {
                max_total_size: 10_000,
                ..ExtractLimits::default()
            },
            temp_parent: Some(sb.extract.clone()),
        },
    )
    .unwrap_err();
    assert!(matches!(e, ImportError::ArchiveTooLarge { .. }), "{e}");
    assert!(e.to_string().contains("resources/part2.bin"), "{e}");
    assert_eq!(tree(&sb.root), before);
}

#[test]
fn entry_larger_than_declared_is_cut_off() {
    let sb = sandbox();
    let fmu = sb.root.join("liar.fmu");
    let f = std::fs::File::create(&fmu).unwrap();
    let mut z = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    z.start_file("modelDescription.xml", opts).unwrap();
    z.write_all(model_description(GUID).as_bytes()).unwrap();
    z.start_file("resources/liar.bin", opts).unwrap();
    z.write_all(&vec![7u8; 200_000]).unwrap();
    z.finish().unwrap();
    // Patch the declared uncompressed size of resources/liar.bin (local and central headers) to 1000.
    let mut bytes = std::fs::read(&fmu).unwrap();
    let name = b"resources/liar.bin";
    let mut patched = 0;
    for i in 0..bytes.len() - 4 {
        let sig = &bytes[i..i + 4];
        let (size_at, name_at) = if sig == [0x50, 0x4b, 0x03, 0x04] {
            (i + 22, i + 30)
        } else if sig == [0x50, 0x4b, 0x01, 0x02] {
            (i + 24, i + 46)
        } else {
            continue;
        };
        if bytes.get(name_at..name_at + name.len()) == Some(&name[..]) {
            bytes[size_at..size_at + 4].copy_from_slice(&1000u32.to_le_bytes());
            patched += 1;
        }
    }
    assert_eq!(patched, 2);
    std::fs::write(&fmu, bytes).unwrap();
    let before = tree(&sb.root);
    let e = load_in(&sb, &fmu).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, ImportError::UnsafeEntry { .. }), "{text}");
    assert!(text.contains("resources/liar.bin"), "{text}");
    assert_eq!(tree(&sb.root), before);
}

#[test]
fn custom_limits_apply() {
    let sb = sandbox();
    let fmu = gain_fmu(&sb.root);
    let e = Fmu::load_with(
        &fmu,
        &LoadOptions {
            limits: ExtractLimits {
                max_total_size: 1000,
                ..ExtractLimits::default()
            },
            temp_parent: Some(sb.extract.clone()),
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("limit of 1000 bytes"), "{e}");
    assert!(tree(&sb.extract).is_empty());
}

fn fmu_with_md(dir: &Path, file: &str, md: &str) -> PathBuf {
    gain_fmu_with(dir, file, md, gain_so())
}

#[test]
fn doctype_and_entities_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let md = model_description(GUID);
    let body = md.trim_start_matches(r#"<?xml version="1.0" encoding="UTF-8"?>"#);

    let laughs = format!(
        r#"<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>
{}"#,
        body.replace(r#"modelName="Gain""#, r#"modelName="&lol2;""#)
    );
    let xxe = format!(
        r#"<?xml version="1.0"?>
<!DOCTYPE foo [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>
{}"#,
        body.replace(r#"modelName="Gain""#, r#"modelName="&xxe;""#)
    );
    for (file, xml) in [("laughs.fmu", laughs), ("xxe.fmu", xxe)] {
        let path = fmu_with_md(dir.path(), file, &xml);
        let e = Fmu::load(&path).unwrap_err();
        assert!(matches!(e, ImportError::ModelDescription { .. }), "{e}");
        let text = e.to_string();
        assert!(text.contains(file) && text.contains("DOCTYPE"), "{text}");
    }

    // an entity reference without a DTD
    let undefined = md.replace(r#"modelName="Gain""#, r#"modelName="&undefined;""#);
    let path = fmu_with_md(dir.path(), "undef.fmu", &undefined);
    let e = Fmu::load(&path).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("undef.fmu") && text.contains("entit"),
        "{text}"
    );
}

#[test]
fn wrong_version_and_model_exchange_only_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let md = model_description(GUID);
    let path = fmu_with_md(
        dir.path(),
        "fmi3.fmu",
        &md.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="3.0""#),
    );
    // An FMI 2.0 description labelled 3.0 is read as FMI 3.0, whose root has no guid but an instantiationToken.
    let e = Fmu::load(&path).unwrap_err();
    assert!(e.to_string().contains("instantiationToken"), "{e}");
    let path = fmu_with_md(
        dir.path(),
        "fmi1.fmu",
        &md.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="1.0""#),
    );
    let e = Fmu::load(&path).unwrap_err();
    assert!(e.to_string().contains("imports FMI 2.0 and 3.0"), "{e}");

    let path = fmu_with_md(
        dir.path(),
        "me.fmu",
        &md.replace("<CoSimulation", "<ModelExchange"),
    );
    let e = Fmu::load(&path).unwrap_err();
    assert!(e.to_string().contains("CoSimulation"), "{e}");

    let path = fmu_with_md(dir.path(), "broken.fmu", "<fmiModelDescription");
    let e = Fmu::load(&path).unwrap_err();
    assert!(e.to_string().contains("malformed XML"), "{e}");
}
