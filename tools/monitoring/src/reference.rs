//! The detector's reference: the shipped ones, compiled in, or a file.
//!
//! The shipped references are the files of `fmu-detector/resources/` (the ones `bogie
//! pack` puts in CccDetector.fmu's `resources/`), embedded at build time: the one copy
//! in the source tree stays the source of truth, and the command needs no checkout to
//! find them.

use anyhow::{anyhow, bail, Context, Result};
use detector_core::reference::{Reference, SHIPPED, SHIPPED_FILTER_OFF};
use detector_core::Config;
use std::path::Path;
use std::sync::Arc;

/// The shipped reference for `filter = true`, as packed ([`SHIPPED`]).
pub const SHIPPED_TEXT: &str = include_str!("../../../fmu-detector/resources/reference.toml");
/// The shipped reference for `filter = false` ([`SHIPPED_FILTER_OFF`]).
pub const SHIPPED_FILTER_OFF_TEXT: &str = include_str!("../../../fmu-detector/resources/reference-filter-off.toml");

/// The shipped reference for the detector's `filter` setting: its resource name and text.
pub fn shipped(filter: bool) -> (&'static str, &'static str) {
    if filter {
        (SHIPPED, SHIPPED_TEXT)
    } else {
        (SHIPPED_FILTER_OFF, SHIPPED_FILTER_OFF_TEXT)
    }
}

/// Reads a reference file (checked, and made for `cfg`), the shipped one for `None`,
/// or nothing for "none".
pub fn load(spec: Option<&str>, cfg: &Config) -> Result<Option<Arc<Reference>>> {
    load_checked(spec, cfg, true)
}

/// [`load`], with the check that it was made for `cfg` optional.
pub fn load_checked(spec: Option<&str>, cfg: &Config, fits: bool) -> Result<Option<Arc<Reference>>> {
    let (name, r) = match spec {
        Some(s) if s.eq_ignore_ascii_case("none") => return Ok(None),
        Some(s) => (s.to_string(), read(Path::new(s))?),
        None => {
            let (file, text) = shipped(cfg.filter);
            let name = format!("the shipped reference ({file})");
            (name.clone(), Reference::parse(text, &name).map_err(|e| anyhow!(e))?)
        }
    };
    if let (Err(m), true) = (r.check_fits(cfg), fits) {
        bail!(
            "{name} was made for {}; calibrate one for this detector (bogie calibrate) or use its parameters",
            m.0.join(", ")
        );
    }
    Ok(Some(Arc::new(r)))
}

/// Reads and parses a reference file.
pub fn read(path: &Path) -> Result<Reference> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read the reference {}", path.display()))?;
    Reference::parse(&text, &path.display().to_string()).map_err(|e| anyhow!(e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The compiled-in references are the files in fmu-detector/resources/ under the
    /// names the FMU looks for, and each was made for its filter setting.
    #[test]
    fn the_embedded_references_are_the_shipped_files() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fmu-detector/resources");
        for filter in [true, false] {
            let (name, text) = shipped(filter);
            assert_eq!(std::fs::read_to_string(dir.join(name)).unwrap(), text, "{name}");
            let r = Reference::parse(text, name).unwrap();
            assert_eq!(r.file.made_for.filter, filter, "{name}");
        }
        let mut cfg = Config::of(&detector_core::Params::DEFAULT);
        assert!(load(None, &cfg).unwrap().is_some());
        cfg.filter = false;
        assert!(load(None, &cfg).unwrap().is_some());
        assert!(load(Some("NONE"), &cfg).unwrap().is_none());
        cfg.window *= 2.0;
        let e = format!("{:#}", load(None, &cfg).unwrap_err());
        assert!(e.starts_with("the shipped reference (reference-filter-off.toml) was made for"), "{e}");
    }
}
