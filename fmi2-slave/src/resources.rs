//! `fmuResourceLocation` and other `file:` URIs as paths.
//!
//! FMI 2.0 passes the FMU's `resources/` folder as a URI (RFC 3986), in practice
//! `file:///abs/path`, `file:/abs/path` or `file://localhost/abs/path`, percent-encoded
//! (a space is `%20`), on Windows `file:///C:/path`. A string without a scheme is
//! taken as a plain path.

use std::path::PathBuf;

/// Why a URI names no local path.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    #[error("\"{uri}\": only file: URIs (or plain paths) can be read")]
    Scheme { uri: String },
    #[error("\"{uri}\": file URI of host \"{host}\": only local files can be read")]
    Host { uri: String, host: String },
    #[error("\"{uri}\": the percent-escapes do not decode to UTF-8")]
    Escape { uri: String },
}

/// The path of a `file:` URI, or of a plain path; `Err` for another scheme, another
/// host or a malformed escape.
pub fn path_of(uri_or_path: &str) -> Result<PathBuf, Error> {
    let s = uri_or_path.trim();
    let Some(rest) = strip_scheme(s) else {
        if let Some(colon) = s.find(':') {
            let scheme = &s[..colon];
            // A URI of another scheme (but not a Windows drive letter C:\ or C:/).
            if scheme.len() > 1
                && scheme.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
                && s[colon..].starts_with("://")
            {
                return Err(Error::Scheme { uri: s.to_owned() });
            }
        }
        return Ok(PathBuf::from(s));
    };
    // file://host/path: only an empty host or localhost name this machine.
    let path = if let Some(after) = rest.strip_prefix("//") {
        let slash = after.find('/').unwrap_or(after.len());
        let host = &after[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(Error::Host { uri: s.to_owned(), host: host.to_owned() });
        }
        &after[slash..]
    } else {
        rest
    };
    let decoded =
        percent_encoding::percent_decode_str(path).decode_utf8().map_err(|_| Error::Escape { uri: s.to_owned() })?;
    let mut p = decoded.into_owned();
    // /C:/dir on Windows is C:/dir.
    let b = p.as_bytes();
    if cfg!(windows) && b.len() >= 3 && b[0] == b'/' && b[1].is_ascii_alphabetic() && b[2] == b':' {
        p.remove(0);
    }
    Ok(PathBuf::from(p))
}

fn strip_scheme(s: &str) -> Option<&str> {
    let (scheme, rest) = s.split_at_checked(5)?;
    scheme.eq_ignore_ascii_case("file:").then_some(rest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_uris_and_paths() {
        assert_eq!(path_of("file:///tmp/a%20b/resources/").unwrap(), PathBuf::from("/tmp/a b/resources/"));
        assert_eq!(path_of("file:/tmp/x").unwrap(), PathBuf::from("/tmp/x"));
        assert_eq!(path_of("FILE://localhost/tmp/x").unwrap(), PathBuf::from("/tmp/x"));
        assert_eq!(path_of("/plain/path.toml").unwrap(), PathBuf::from("/plain/path.toml"));
        assert_eq!(path_of("relative/ref.toml").unwrap(), PathBuf::from("relative/ref.toml"));
        let e = path_of("file://server/share/x").unwrap_err();
        assert_eq!(
            e.to_string(),
            "\"file://server/share/x\": file URI of host \"server\": only local files can be read"
        );
        assert!(matches!(path_of("http://example.com/ref.toml"), Err(Error::Scheme { .. })));
        assert!(matches!(path_of("file:///tmp/%FF%FE"), Err(Error::Escape { .. })));
    }
}
