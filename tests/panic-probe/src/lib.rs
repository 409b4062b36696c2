//! The panic probe: an FMU built with the same plumbing (`fmi2-slave`) and the same
//! cross toolchains as the real ones, whose `fmi2DoStep` panics when `x > 1`. The
//! hostile suite (`tests/hostile/tests/suite/panic_probe.rs`) loads the linux64 build
//! made by zig (which links its own unwinder statically) and checks that the panic is
//! caught at the C boundary: the call returns `fmi2Fatal` with the panic's text logged,
//! and the process goes on. A test fixture only: never packed into a shipped FMU, and
//! it holds no model of the product.

use fmi2_slave::{Logger, Model, ModelInfo, Reader, Store, Writer};

pub mod variables {
    include!(concat!(env!("OUT_DIR"), "/variables.rs"));
}
use variables::{vr, MODEL};

#[derive(Clone)]
pub struct Probe {
    steps: f64,
}

impl Model for Probe {
    fn info() -> &'static ModelInfo {
        &MODEL
    }
    fn new(_: &Store, _: &Logger) -> Result<Self, String> {
        Ok(Probe { steps: 0.0 })
    }
    fn outputs(&mut self, store: &mut Store) {
        store.set_real(vr::Y, self.steps);
    }
    fn tune(&mut self, _: &Store, _: &Logger) -> Result<(), String> {
        Ok(())
    }
    fn step(&mut self, store: &Store, _t: f64, _h: f64, _: &Logger) -> Result<(), String> {
        let x = store.real(vr::X);
        if x > 1.0 {
            panic!("panic probe: x = {x} > 1");
        }
        self.steps += 1.0;
        Ok(())
    }
    fn save(&self, w: &mut Writer) {
        w.f64(self.steps);
    }
    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        self.steps = r.f64()?;
        Ok(())
    }
}

fmi2_slave::export_fmi2!(crate::Probe);
// The FMI 3.0 edition, from the same binary (`bogie pack` writes its model description).
fmi2_slave::export_fmi3!(crate::Probe);
