//! `CarBody.fmu`'s binary: the FMI 2.0 Co-Simulation adapter of [`carbody_core`].
//! No physics here, and no FMI mechanics either: those are in `fmi2-slave`.

use carbody_core::variables::{Inputs, Params};
use carbody_core::SavedState;
use fmi2_slave::{Logger, Model, ModelInfo, Reader, Store, Writer};

mod model_info {
    include!(concat!(env!("OUT_DIR"), "/model_info.rs"));
}
use model_info::MODEL;

#[derive(Clone)]
pub struct CarBody(carbody_core::CarBody);

impl Model for CarBody {
    fn info() -> &'static ModelInfo {
        &MODEL
    }

    fn new(store: &Store, _log: &Logger) -> Result<Self, String> {
        Ok(CarBody(carbody_core::CarBody::new(&Params::from_store(store))?))
    }

    fn outputs(&mut self, store: &mut Store) {
        self.0.outputs(&Inputs::from_store(store)).write(store);
    }

    fn tune(&mut self, _store: &Store, _log: &Logger) -> Result<(), String> {
        // No tunable parameters.
        Ok(())
    }

    fn step(&mut self, store: &Store, t: f64, h: f64, log: &Logger) -> Result<(), String> {
        let inp = Inputs::from_store(store);
        let first = !self.0.started();
        self.0.step(&inp, h)?;
        if first {
            log.event(&format!(
                "t = {t} s: the carbody starts from its equilibrium on bogies at z_b = {:.4} / {:.4} m (static load {:.1} kN per bogie)",
                inp.front_z_b,
                inp.rear_z_b,
                self.0.static_load() / 1000.0
            ));
        }
        Ok(())
    }

    /// Layout 1: z_c, θ_c, ż_c, θ̇_c, then whether the first step has taken them.
    const STATE_LAYOUT: u8 = 1;

    fn load_layout(&mut self, layout: u8, r: &mut Reader) -> Result<(), String> {
        match layout {
            1 => self.load(r),
            _ => Err(Self::unreadable_layout(layout, &[1])),
        }
    }

    fn save(&self, w: &mut Writer) {
        let st = self.0.save();
        w.f64s(&st.x);
        w.u8(st.started as u8);
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        let mut st = SavedState::default();
        r.f64s_into(&mut st.x, "carbody state")?;
        st.started = match r.u8()? {
            0 => false,
            1 => true,
            n => return Err(format!("carbody state: started flag {n} is neither 0 nor 1")),
        };
        Ok(self.0.load(&st)?)
    }
}

fmi2_slave::export_fmi2!(crate::CarBody);
// The FMI 3.0 edition, from the same binary (`bogie pack` writes its model description).
fmi2_slave::export_fmi3!(crate::CarBody);
