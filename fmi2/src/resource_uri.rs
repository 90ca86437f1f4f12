//! `fmuResourceLocation`, the `file:` URI of an FMU's resources folder, to a path of the platform the FMU runs on.

use std::path::PathBuf;

/// The path of a `file:` URI (`fmuResourceLocation`) on this platform; `None` when it is not a local `file:` URI.
/// See [`resource_path_on`].
pub fn resource_path(uri: &str) -> Option<PathBuf> {
    resource_path_on(uri, cfg!(windows)).map(PathBuf::from)
}

/// The path of a `file:` URI as the platform's file functions want it, Windows' (`windows`) or a Unix one: a
/// function of the text only, so that both parsings are tested on any build machine.
///
/// Accepted forms, as importers write them: `file:///a/b%20c` and `file:/a/b` (RFC 8089), `file://localhost/a/b`;
/// on Windows also `file:///C:/a/b` and `file:/C:/a/b` (the drive letter after the path's first slash, which must
/// go: `/C:/a` is no Windows path), `file://C:/a` and the `C|` drive of old URIs, backslashes instead of slashes
/// (some Windows importers build the URI by gluing a native path to `file:///`), and `file://server/share/a`, a
/// network share, read as `\\server\share\a`. Percent escapes are decoded as UTF-8 (spaces, non-ASCII names);
/// an escape that is not two hex digits or bytes that are not UTF-8 give `None`. No URI crate is in the
/// dependency tree, and this small decoder is all the two FMUs need.
pub fn resource_path_on(uri: &str, windows: bool) -> Option<String> {
    let scheme = uri.get(..5)?;
    if !scheme.eq_ignore_ascii_case("file:") {
        return None;
    }
    let glued;
    let mut rest = &uri[5..];
    if windows {
        glued = rest.replace('\\', "/");
        rest = &glued;
    }
    let mut host = "";
    if let Some(after) = rest.strip_prefix("//") {
        let end = after.find('/').unwrap_or(after.len());
        host = &after[..end];
        rest = &after[end..];
        if windows && is_drive(host) {
            // `file://C:/a`: the "host" is the drive.
            rest = after;
            host = "";
        }
    }
    let local = host.is_empty() || host.eq_ignore_ascii_case("localhost");
    let path = percent_decode(rest)?;
    if !windows {
        return (local && !path.is_empty()).then_some(path);
    }
    let path = path.replace('/', "\\");
    if !local {
        return Some(format!("\\\\{host}{path}"));
    }
    // `\C:\a` (from `/C:/a`) loses its leading separator; `C|` becomes `C:`.
    let trimmed = path.strip_prefix('\\').unwrap_or(&path);
    let drive = trimmed.get(..2).filter(|d| is_drive(d));
    Some(match drive {
        Some(d) => format!("{}:{}", &d[..1], &trimmed[2..]),
        None if path.is_empty() => return None,
        None => path,
    })
}

/// `C:` or `c|`: a drive letter as a URI may write it.
fn is_drive(s: &str) -> bool {
    let b = s.as_bytes();
    b.len() == 2 && b[0].is_ascii_alphabetic() && (b[1] == b':' || b[1] == b'|')
}

/// `%XX` escapes decoded, the result read as UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::resource_path_on;

    fn win(uri: &str) -> Option<String> {
        resource_path_on(uri, true)
    }
    fn unix(uri: &str) -> Option<String> {
        resource_path_on(uri, false)
    }

    #[test]
    fn unix_paths() {
        assert_eq!(unix("file:///a/b%20c/").as_deref(), Some("/a/b c/"));
        assert_eq!(unix("file:/x").as_deref(), Some("/x"));
        assert_eq!(unix("file://localhost/x/y").as_deref(), Some("/x/y"));
        assert_eq!(unix("FILE:///x").as_deref(), Some("/x"));
        assert_eq!(
            unix("file:///caf%C3%A9/r%C3%A9s").as_deref(),
            Some("/café/rés")
        );
        assert_eq!(unix("file:///déjà vu").as_deref(), Some("/déjà vu"));
        // A backslash is an ordinary file-name character on Unix.
        assert_eq!(unix("file:///a\\b").as_deref(), Some("/a\\b"));
    }

    #[test]
    fn windows_drive_paths() {
        assert_eq!(
            win("file:///C:/Program%20Files/HevPlant/resources").as_deref(),
            Some("C:\\Program Files\\HevPlant\\resources")
        );
        assert_eq!(
            win("file:///Z:/some/dir/resources").as_deref(),
            Some("Z:\\some\\dir\\resources")
        );
        assert_eq!(win("file:/C:/a/").as_deref(), Some("C:\\a\\"));
        assert_eq!(win("file://C:/a").as_deref(), Some("C:\\a"));
        assert_eq!(win("file:///c|/a").as_deref(), Some("c:\\a"));
        assert_eq!(win("file://localhost/D:/x").as_deref(), Some("D:\\x"));
        assert_eq!(
            win("file:///C:/Users/J%C3%BCrgen/%E8%BB%8A/resources").as_deref(),
            Some("C:\\Users\\Jürgen\\車\\resources")
        );
    }

    #[test]
    fn windows_backslashes_and_shares() {
        assert_eq!(
            win("file:///C:\\Users\\A B\\resources").as_deref(),
            Some("C:\\Users\\A B\\resources")
        );
        assert_eq!(
            win("file://C:\\tmp\\fmu\\resources").as_deref(),
            Some("C:\\tmp\\fmu\\resources")
        );
        assert_eq!(
            win("file://server/share/fmu%20x/resources").as_deref(),
            Some("\\\\server\\share\\fmu x\\resources")
        );
        // A path without a drive stays on the current drive.
        assert_eq!(win("file:///tmp/r").as_deref(), Some("\\tmp\\r"));
    }

    #[test]
    fn not_a_local_file_uri() {
        for uri in [
            "http://x/y",
            "file",
            "",
            "fil:///x",
            "file://server/share/x",
            "file:///a%2",
            "file:///a%zz",
            "file:///%FF",
            "file://",
        ] {
            assert_eq!(unix(uri), None, "{uri:?}");
        }
        for uri in [
            "http://x/y",
            "file:///a%zz/",
            "file:///%C3",
            "file://",
            "file:",
        ] {
            assert_eq!(win(uri), None, "{uri:?}");
        }
    }
}
