//! A detector reference for shipping: checked, named by its filter setting, and put
//! into a packed CccDetector.fmu.

use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// Reads and checks a reference file for shipping: its resource name (by its filter
/// setting) and bytes.
pub fn shipped_reference(path: &Path) -> Result<(String, Vec<u8>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let r = detector_core::reference::Reference::parse(&text, &path.display().to_string())
        .map_err(|e| anyhow::anyhow!(e))?;
    let name = if r.file.made_for.filter {
        detector_core::reference::SHIPPED
    } else {
        detector_core::reference::SHIPPED_FILTER_OFF
    };
    Ok((name.to_string(), text.into_bytes()))
}

/// Writes `out`: the packed CccDetector.fmu `src` (of `bogie pack`) with `reference` as
/// its shipped reference (what a supplier ships for a customer's vehicle).
pub fn detector_with_reference(src: &Path, reference: &Path, out: &Path) -> Result<()> {
    let (name, bytes) = shipped_reference(reference)?;
    let entry = format!("resources/{name}");
    let mut zin = zip::ZipArchive::new(
        std::fs::File::open(src).with_context(|| format!("reading {} (run `bogie pack` first)", src.display()))?,
    )?;
    let tmp = out.with_extension("fmu.tmp");
    {
        let mut zout =
            zip::ZipWriter::new(std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(0o644);
        for i in 0..zin.len() {
            let mut f = zin.by_index(i)?;
            let n = f.name()?.to_string();
            if n == entry {
                continue;
            }
            let mut data = Vec::new();
            std::io::Read::read_to_end(&mut f, &mut data)?;
            zout.start_file(n, opts)?;
            zout.write_all(&data)?;
        }
        zout.start_file(entry, opts)?;
        zout.write_all(&bytes)?;
        zout.finish()?;
    }
    std::fs::rename(&tmp, out)?;
    Ok(())
}
