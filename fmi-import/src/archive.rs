//! Unzip a `.fmu` into a private temporary folder, refusing archives that could write outside it or exhaust the
//! disk.
//!
//! Refused, with the entry named: names that are absolute (`/x`), carry a drive letter (`C:`), contain a
//! backslash or a NUL, or have a `..` component; symlinks and other non-regular entries; encrypted entries;
//! duplicates (also after normalising `./` and `//`); an entry whose declared size is over the total limit or
//! whose compression ratio is a zip bomb's; an entry that inflates beyond its declared size (reading stops there).
//! Since no symlink is ever created, no later entry can be redirected through one.

use std::collections::{BTreeSet, HashSet};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use tempfile::TempDir;

use crate::ImportError;

/// Limits applied while extracting.
#[derive(Debug, Clone)]
pub struct ExtractLimits {
    /// Largest sum of uncompressed sizes, declared and actual (default 1 GiB).
    pub max_total_size: u64,
    /// Largest number of entries (default 100 000).
    pub max_entries: usize,
    /// Largest uncompressed/compressed ratio of one entry (default 200) ...
    pub max_ratio: u64,
    /// ... checked for entries whose uncompressed size is above this (default 1 MiB), so that small, very
    /// compressible files (XML, sparse tables) still pass.
    pub ratio_min_size: u64,
}

impl Default for ExtractLimits {
    fn default() -> Self {
        ExtractLimits {
            max_total_size: 1 << 30,
            max_entries: 100_000,
            max_ratio: 200,
            ratio_min_size: 1 << 20,
        }
    }
}

/// An extracted FMU. The folder is private (mode 0700) and removed on drop.
#[derive(Debug)]
pub struct ExtractedFmu {
    dir: TempDir,
    source: PathBuf,
    files: BTreeSet<String>,
}

const S_IFMT: u32 = 0o170000;
const S_IFREG: u32 = 0o100000;
const S_IFDIR: u32 = 0o040000;
const S_IFLNK: u32 = 0o120000;

impl ExtractedFmu {
    /// Extract into a new folder under the system temp dir.
    pub fn extract(fmu: &Path, limits: &ExtractLimits) -> Result<ExtractedFmu, ImportError> {
        let dir = tempfile::Builder::new()
            .prefix("hevsim-fmu-")
            .tempdir()
            .map_err(|source| ImportError::Io {
                path: std::env::temp_dir(),
                action: "creating a temporary folder for the FMU".into(),
                source,
            })?;
        Self::extract_into(fmu, dir, limits)
    }

    /// Extract into a new folder under `parent`.
    pub fn extract_in(
        fmu: &Path,
        parent: &Path,
        limits: &ExtractLimits,
    ) -> Result<ExtractedFmu, ImportError> {
        let dir = tempfile::Builder::new()
            .prefix("hevsim-fmu-")
            .tempdir_in(parent)
            .map_err(|source| ImportError::Io {
                path: parent.to_path_buf(),
                action: "creating a temporary folder for the FMU".into(),
                source,
            })?;
        Self::extract_into(fmu, dir, limits)
    }

    /// The extraction folder.
    pub fn root(&self) -> &Path {
        self.dir.path()
    }

    /// The `.fmu` file.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// Relative paths (with `/`) of every regular file extracted.
    pub fn files(&self) -> impl Iterator<Item = &str> {
        self.files.iter().map(String::as_str)
    }

    /// Whether the archive held the regular file `rel` (relative path with `/`).
    pub fn has_file(&self, rel: &str) -> bool {
        self.files.contains(rel)
    }

    fn extract_into(
        fmu: &Path,
        dir: TempDir,
        limits: &ExtractLimits,
    ) -> Result<ExtractedFmu, ImportError> {
        // On any error `dir` is dropped here and the partial extraction removed.
        let files = extract_all(fmu, dir.path(), limits)?;
        Ok(ExtractedFmu {
            dir,
            source: fmu.to_path_buf(),
            files,
        })
    }
}

fn unsafe_entry(fmu: &Path, entry: &str, reason: impl Into<String>) -> ImportError {
    ImportError::UnsafeEntry {
        fmu: fmu.to_path_buf(),
        entry: entry.to_string(),
        reason: reason.into(),
    }
}

/// Check an entry name and split it into safe components (empty for names that denote the root itself).
pub fn safe_components(name: &str) -> Result<Vec<&str>, &'static str> {
    if name.contains('\0') {
        return Err("the name contains a NUL character");
    }
    if name.contains('\\') {
        return Err("the name contains a backslash (Windows path separator)");
    }
    if name.starts_with('/') {
        return Err("absolute path");
    }
    let mut parts = Vec::new();
    for part in name.split('/') {
        match part {
            "" | "." => {}
            ".." => return Err("the path has a '..' component and would escape the folder"),
            p => parts.push(p),
        }
    }
    // After "./" is normalised away, so that "./C:x" is refused like "C:x".
    let b = parts.first().map_or(&[][..], |p| p.as_bytes());
    if b.len() >= 2 && b[0].is_ascii_alphabetic() && b[1] == b':' {
        return Err("the name starts with a drive letter");
    }
    Ok(parts)
}

fn extract_all(
    fmu: &Path,
    root: &Path,
    limits: &ExtractLimits,
) -> Result<BTreeSet<String>, ImportError> {
    let file = File::open(fmu).map_err(|source| ImportError::Io {
        path: fmu.to_path_buf(),
        action: "opening the FMU".into(),
        source,
    })?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| ImportError::NotAZip {
        path: fmu.to_path_buf(),
        reason: e.to_string(),
    })?;
    if zip.has_duplicate_names() {
        let cd_start = zip.central_directory_start();
        let entry = find_duplicate_name(fmu, cd_start).unwrap_or_else(|| "?".into());
        return Err(unsafe_entry(
            fmu,
            &entry,
            "duplicate entry: the archive holds two entries with this name",
        ));
    }
    if zip.len() > limits.max_entries {
        return Err(ImportError::ArchiveTooLarge {
            fmu: fmu.to_path_buf(),
            reason: format!("{} entries (limit {})", zip.len(), limits.max_entries),
        });
    }

    // First pass: names, types and declared sizes, before anything is written.
    struct Plan {
        index: usize,
        name: String,
        rel: String,
        is_dir: bool,
        size: u64,
    }
    let mut plans = Vec::with_capacity(zip.len());
    let mut seen = HashSet::new();
    let mut declared_total: u64 = 0;
    for index in 0..zip.len() {
        let entry = zip.by_index_raw(index).map_err(|e| ImportError::NotAZip {
            path: fmu.to_path_buf(),
            reason: format!("entry #{index}: {e}"),
        })?;
        let name = match entry.name() {
            Ok(n) => n.into_owned(),
            Err(_) => String::from_utf8_lossy(entry.name_raw()).into_owned(),
        };
        let parts = safe_components(&name).map_err(|r| unsafe_entry(fmu, &name, r))?;
        let mode = entry.unix_mode().unwrap_or(0);
        let kind = mode & S_IFMT;
        if kind == S_IFLNK || entry.is_symlink() {
            return Err(unsafe_entry(
                fmu,
                &name,
                "symbolic link entries are not allowed",
            ));
        }
        if kind != 0 && kind != S_IFREG && kind != S_IFDIR {
            return Err(unsafe_entry(
                fmu,
                &name,
                format!("not a regular file or folder (file type {kind:o})"),
            ));
        }
        if entry.encrypted() {
            return Err(unsafe_entry(
                fmu,
                &name,
                "encrypted entries are not supported",
            ));
        }
        let is_dir = entry.is_dir() || kind == S_IFDIR;
        if parts.is_empty() {
            if is_dir {
                continue; // "./" or similar: the root itself
            }
            return Err(unsafe_entry(fmu, &name, "empty file name"));
        }
        let rel = parts.join("/");
        if !seen.insert((rel.clone(), is_dir)) {
            return Err(unsafe_entry(
                fmu,
                &name,
                format!("duplicate entry: {rel:?} appears twice in the archive"),
            ));
        }
        let size = entry.size();
        let compressed = entry.compressed_size();
        if size > limits.max_total_size {
            return Err(unsafe_entry(
                fmu,
                &name,
                format!(
                    "declared size {size} bytes is over the limit of {} bytes",
                    limits.max_total_size
                ),
            ));
        }
        if size > limits.ratio_min_size && size > compressed.saturating_mul(limits.max_ratio) {
            return Err(unsafe_entry(
                fmu,
                &name,
                format!(
                    "compression ratio {size}/{compressed} is over {}:1 (zip bomb?)",
                    limits.max_ratio
                ),
            ));
        }
        declared_total = declared_total.saturating_add(size);
        if declared_total > limits.max_total_size {
            return Err(ImportError::ArchiveTooLarge {
                fmu: fmu.to_path_buf(),
                reason: format!(
                    "the declared uncompressed size is over the limit of {} bytes (at entry {name:?})",
                    limits.max_total_size
                ),
            });
        }
        plans.push(Plan {
            index,
            name,
            rel,
            is_dir,
            size,
        });
    }
    // A file and a folder with the same path cannot both exist.
    for p in plans.iter().filter(|p| p.is_dir) {
        if seen.contains(&(p.rel.clone(), false)) {
            return Err(unsafe_entry(
                fmu,
                &p.name,
                "duplicate entry: a file and a folder have this name",
            ));
        }
    }

    // Second pass: write. Folders first, created one level at a time inside `root`.
    let mut files = BTreeSet::new();
    let mut actual_total: u64 = 0;
    for plan in &plans {
        let target = root.join(&plan.rel);
        let parent = if plan.is_dir {
            target.as_path()
        } else {
            target.parent().unwrap_or(root)
        };
        fs::create_dir_all(parent).map_err(|e| {
            unsafe_entry(
                fmu,
                &plan.name,
                format!("cannot create its folder (a file of the same name?): {e}"),
            )
        })?;
        if plan.is_dir {
            continue;
        }
        let mut entry = zip
            .by_index(plan.index)
            .map_err(|e| unsafe_entry(fmu, &plan.name, format!("cannot read the entry: {e}")))?;
        let mut out = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&target)
            .map_err(|e| {
                unsafe_entry(
                    fmu,
                    &plan.name,
                    format!("cannot create the file (duplicate?): {e}"),
                )
            })?;
        let written = copy_limited(&mut entry, &mut out, plan.size).map_err(|e| match e {
            CopyError::Io(e) => unsafe_entry(fmu, &plan.name, format!("extraction failed: {e}")),
            CopyError::TooLong => unsafe_entry(
                fmu,
                &plan.name,
                format!(
                    "the entry inflates to more than its declared size of {} bytes",
                    plan.size
                ),
            ),
        })?;
        if written != plan.size {
            return Err(unsafe_entry(
                fmu,
                &plan.name,
                format!(
                    "the entry inflates to {written} bytes, not its declared {} bytes",
                    plan.size
                ),
            ));
        }
        actual_total += written;
        if actual_total > limits.max_total_size {
            return Err(ImportError::ArchiveTooLarge {
                fmu: fmu.to_path_buf(),
                reason: format!(
                    "the uncompressed content is over the limit of {} bytes",
                    limits.max_total_size
                ),
            });
        }
        files.insert(plan.rel.clone());
    }
    Ok(files)
}

enum CopyError {
    Io(io::Error),
    TooLong,
}

/// Copy at most `limit` bytes; reading one byte more than `limit` is an error (nothing beyond is read).
fn copy_limited(src: &mut impl Read, dst: &mut impl Write, limit: u64) -> Result<u64, CopyError> {
    let mut buf = vec![0u8; 64 * 1024];
    let mut total: u64 = 0;
    let mut limited = src.take(limit.saturating_add(1));
    loop {
        let n = match limited.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(CopyError::Io(e)),
        };
        total += n as u64;
        if total > limit {
            return Err(CopyError::TooLong);
        }
        dst.write_all(&buf[..n]).map_err(CopyError::Io)?;
    }
    Ok(total)
}

/// The zip crate folds duplicate names into one; walk the central directory to name the duplicate.
fn find_duplicate_name(fmu: &Path, cd_start: u64) -> Option<String> {
    let mut f = File::open(fmu).ok()?;
    f.seek(SeekFrom::Start(cd_start)).ok()?;
    let mut cd = Vec::new();
    f.take(64 << 20).read_to_end(&mut cd).ok()?;
    let mut seen = HashSet::new();
    let mut pos = 0usize;
    while pos + 46 <= cd.len() && cd[pos..pos + 4] == [0x50, 0x4b, 0x01, 0x02] {
        let le16 = |o: usize| u16::from_le_bytes([cd[pos + o], cd[pos + o + 1]]) as usize;
        let (n, m, k) = (le16(28), le16(30), le16(32));
        let name = cd.get(pos + 46..pos + 46 + n)?;
        let name = String::from_utf8_lossy(name).into_owned();
        if !seen.insert(name.clone()) {
            return Some(name);
        }
        pos += 46 + n + m + k;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components() {
        assert_eq!(safe_components("a/./b//c").unwrap(), vec!["a", "b", "c"]);
        assert!(safe_components("../x").is_err());
        assert!(safe_components("a/../../x").is_err());
        assert!(safe_components("/etc/passwd").is_err());
        assert!(safe_components("C:/x").is_err());
        assert!(safe_components("c:x").is_err());
        assert!(safe_components("a\\..\\x").is_err());
        assert!(safe_components("binaries/linux64/x.so").is_ok());
        assert!(safe_components("./").unwrap().is_empty());
    }
}
