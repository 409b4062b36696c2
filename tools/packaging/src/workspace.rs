//! The source checkout that packing and benchmarking work in.
//!
//! `bogie pack` builds the FMU crates of the checkout and `bogie bench` runs its
//! packed FMUs and its Python rows; the other verbs need no checkout. The checkout is
//! found at run time, never compiled in: the one the running `bogie` was built in
//! (it is `<checkout>/target/<profile>/bogie`), else the one the current folder is in.
//! A `bogie` installed elsewhere (`cargo install --path tools/bogie`) and run outside
//! a checkout says so, with what to do.

use anyhow::{bail, Result};
use std::path::{Path, PathBuf};

/// A checkout: its root (the workspace's Cargo.toml) and its target folder.
#[derive(Clone, Debug, PartialEq)]
pub struct Workspace {
    pub root: PathBuf,
    pub target: PathBuf,
}

/// Whether `dir` is the root of this project's workspace.
fn is_root(dir: &Path) -> bool {
    dir.join("Cargo.toml").is_file()
        && dir.join("fmu-bogie/fmu/Cargo.toml").is_file()
        && dir.join("fmu-detector/fmu/Cargo.toml").is_file()
}

/// The nearest workspace root at or above `start`.
fn root_above(start: &Path) -> Option<PathBuf> {
    start.ancestors().find(|d| is_root(d)).map(Path::to_path_buf)
}

impl Workspace {
    /// The checkout of the running program, else of the current folder (see the
    /// module doc); `None` if there is none.
    pub fn find() -> Option<Workspace> {
        let exe = std::env::current_exe().ok().and_then(|e| e.canonicalize().ok());
        let cwd = std::env::current_dir().ok();
        let root = exe.iter().chain(cwd.iter()).find_map(|p| root_above(p))?;
        Some(Workspace::at(root))
    }

    /// The checkout at `root`: its target folder is `$CARGO_TARGET_DIR` if set, else
    /// `root/target`.
    pub fn at(root: PathBuf) -> Workspace {
        let target = std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| root.join("target"));
        Workspace { root, target }
    }

    /// [`Workspace::find`], or the error that `what` needs a checkout.
    pub fn need(what: &str) -> Result<Workspace> {
        match Workspace::find() {
            Some(w) => Ok(w),
            None => bail!(
                "{what} needs the project's source checkout (the workspace with fmu-bogie/ and fmu-detector/), and none was found above this program ({}) or the current folder ({}): run it inside the checkout",
                std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_default(),
                std::env::current_dir().map(|p| p.display().to_string()).unwrap_or_default()
            ),
        }
    }

    /// The packed FMUs, `<target>/fmu`.
    pub fn fmu_dir(&self) -> PathBuf {
        self.target.join("fmu")
    }
}

/// The folder of the packed FMUs for a verb that runs them: `given`, else the
/// checkout's `<target>/fmu`, else the error saying to give one.
pub fn fmu_dir(given: Option<&Path>, what: &str) -> Result<PathBuf> {
    if let Some(d) = given {
        return Ok(d.to_path_buf());
    }
    match Workspace::find() {
        Some(w) => Ok(w.fmu_dir()),
        None => bail!(
            "{what}: where are BogieTrack.fmu and CccDetector.fmu? Give --fmu-dir DIR (outside the source checkout there is no <target>/fmu to default to)"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The checkout is found from any folder in it, and not from one outside it.
    #[test]
    fn the_checkout_is_found_from_inside_and_not_from_outside() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap();
        assert_eq!(root_above(&root.join("tools/packaging/src")), Some(root.clone()));
        assert_eq!(root_above(&root), Some(root.clone()));
        let outside = tempfile::tempdir().unwrap();
        assert_eq!(root_above(outside.path()), None);
        assert_eq!(fmu_dir(Some(outside.path()), "x").unwrap(), outside.path());
    }
}
