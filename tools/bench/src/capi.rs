//! FMUs loaded through the FMI 2.0 C API (the `fmi` crate: unzip, parse, dlopen),
//! exactly as any master would use them.

use anyhow::{anyhow, Context, Result};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{Common, InstanceCS};
use fmi::traits::FmiImport;
use std::collections::BTreeMap;
use std::path::Path;

/// An imported FMU (the unpacked archive and its variables by name).
pub(crate) struct Fmu {
    pub(crate) import: Fmi2Import,
    pub(crate) vrs: BTreeMap<String, u32>,
}

impl Fmu {
    pub(crate) fn load(path: &Path) -> Result<Fmu> {
        let import: Fmi2Import =
            fmi::import::from_path(path).with_context(|| format!("importing {}", path.display()))?;
        let vrs =
            import.model_description().get_model_variables().map(|v| (v.name.clone(), v.value_reference)).collect();
        Ok(Fmu { import, vrs })
    }

    pub(crate) fn vr(&self, name: &str) -> Result<u32> {
        self.vrs.get(name).copied().ok_or_else(|| anyhow!("no variable \"{name}\""))
    }

    pub(crate) fn has(&self, name: &str) -> bool {
        self.vrs.contains_key(name)
    }

    /// A new instance, parameters set, initialised at t = 0.
    pub(crate) fn start(&self, name: &str, reals: &[(&str, f64)]) -> Result<InstanceCS> {
        let mut inst =
            InstanceCS::new(&self.import, name, false, false).map_err(|e| anyhow!("instantiating {name}: {e}"))?;
        inst.setup_experiment(None, 0.0, None).map_err(|e| anyhow!("{name}: fmi2SetupExperiment: {e:?}"))?;
        for &(n, x) in reals {
            let vr = self.vr(n)?;
            inst.set_real(&[vr], &[x]).map_err(|e| anyhow!("{name}: setting {n} = {x}: {e:?}"))?;
        }
        inst.enter_initialization_mode().map_err(|e| anyhow!("{name}: fmi2EnterInitializationMode: {e:?}"))?;
        inst.exit_initialization_mode().map_err(|e| anyhow!("{name}: fmi2ExitInitializationMode: {e:?}"))?;
        Ok(inst)
    }
}

pub(crate) fn ok<T, E: std::fmt::Debug>(r: Result<T, E>, what: &str) -> Result<T> {
    r.map_err(|e| anyhow!("{what}: {e:?}"))
}
