//! FMI 2.0 Co-Simulation plumbing shared by the project's FMUs, and Model Exchange for
//! a model that has it ([`me`]).
//!
//! A model crate supplies physics only: it implements [`Model`] and calls
//! [`export_fmi2!`] once. This crate provides the exported `fmi2*` C functions, the
//! state machine of the standard (FMI 2.0.4, section 4.2.4), the logger, value
//! dispatch by value reference (with type, state, range and finiteness checks driven by
//! the model description), FMU-state get/set and serialisation.
//!
//! Rules every exported function follows:
//! - no panic crosses the C boundary (each call runs under `catch_unwind`; a caught
//!   panic is logged and the instance becomes `Fatal`);
//! - a call in the wrong state, or with bad arguments, returns `fmi2Error` with a
//!   message naming the function, and changes nothing (setters are all-or-nothing);
//! - instances own all their data: there is no global mutable state, so any number of
//!   instances may live in any number of threads.
//!
//! It may not hold model words (no bogie, no detector): what a model is comes from its
//! [`ModelInfo`] and its [`Model`] implementation.

#![deny(clippy::missing_safety_doc)]

mod api;
mod error;
pub mod export;
pub mod export3;
pub mod instance;
pub mod logger;
pub mod me;
pub mod resources;
pub mod serial;

pub use api::Api;
pub use error::Error;
pub use export::Component;
pub use fmi_sys::fmi2 as sys;
pub use fmi_sys::fmi3 as sys3;
pub use instance::{FmiState, Instance};
pub use logger::Logger;
/// Re-exported for generated code and the export macro.
pub use model_description as model_description_types;
pub use model_description::{ModelInfo, ScalarVariable};
pub use model_description::{Store, Value};
pub use serial::{Reader, Writer};

/// The physics side of an FMU.
///
/// The plumbing keeps every variable's value in a [`Store`] (value reference =
/// index); a model reads parameters and inputs from it and writes its outputs into it.
pub trait Model: Sized + Clone + Send + 'static {
    /// The model description, generated from the XML at build time.
    fn info() -> &'static ModelInfo;

    /// Builds the model from the parameter values in `store`: called when
    /// initialisation ends (and when outputs are read during initialisation). An
    /// `Err` is a message for the user, e.g. which parameter is out of range.
    fn new(store: &Store, log: &Logger) -> Result<Self, String>;

    /// [`Model::new`] for a model that reads files of its FMU: `resources` is the
    /// `fmuResourceLocation` of `fmi2Instantiate` as a path (`None` if the master gave
    /// none, or not a `file:` URI). The plumbing calls this one; the default ignores it.
    fn new_in(store: &Store, log: &Logger, resources: Option<&std::path::Path>) -> Result<Self, String> {
        let _ = resources;
        Self::new(store, log)
    }

    /// Writes every output for the current state and the inputs in `store`.
    fn outputs(&mut self, store: &mut Store);

    /// With `LAZY_OUTPUTS`, `fmi2DoStep` does not compute the outputs: they are computed
    /// when read, by [`Model::outputs_for`]. Without it (the default) every step ends
    /// with [`Model::outputs`].
    const LAZY_OUTPUTS: bool = false;

    /// Writes at least the outputs among `vrs` (the value references about to be
    /// read); returns whether it wrote every output. The default writes all of them.
    fn outputs_for(&mut self, store: &mut Store, vrs: &[u32]) -> bool {
        let _ = vrs;
        self.outputs(store);
        true
    }

    /// Tunable parameters were changed between steps: check and apply them.
    fn tune(&mut self, store: &Store, log: &Logger) -> Result<(), String>;

    /// Advances the model from `t` to `t + h`, inputs held at their values in `store`.
    /// On `Err` the model must be left as it was before the call.
    fn step(&mut self, store: &Store, t: f64, h: f64, log: &Logger) -> Result<(), String>;

    /// [`Model::step`] when the master allows early return (FMI 3.0's
    /// `earlyReturnAllowed`): the model may stop at an event inside the step and return
    /// its time t_e, t ≤ t_e < t + h (t_e = t: the event is at the step's start); the
    /// instance's time is then t_e and the next step starts there. `Ok(None)`: the
    /// step went to t + h. The default never stops early. On `Err` the model must be
    /// left as it was before the call.
    fn step_to_event(&mut self, store: &Store, t: f64, h: f64, log: &Logger) -> Result<Option<f64>, String> {
        self.step(store, t, h, log).map(|()| None)
    }

    /// Writes the FMI 3.0 array output `vr` (one of [`ModelInfo::arrays`]) into `out`,
    /// its length. Called with the model built and its outputs current. The default has
    /// none.
    fn array(&mut self, store: &Store, vr: u32, out: &mut [f64]) -> Result<(), String> {
        let _ = (store, out);
        Err(format!("value reference {vr} is not an array of this model"))
    }

    /// Checks an input value beyond the min/max of the model description
    /// (called before a setter changes anything).
    fn check_input(_vr: u32, _value: &Value) -> Result<(), String> {
        Ok(())
    }

    /// Value references of Real inputs that may take NaN or an infinity: data whose
    /// gaps the model itself handles (a sensor that reads no number), not an error of the
    /// caller. Every other Real must be finite.
    const NON_FINITE_INPUTS: &'static [u32] = &[];

    /// Appends the dynamic state (whatever [`Model::new`] does not rebuild from the
    /// parameters) for FMU-state serialisation.
    fn save(&self, w: &mut Writer);

    /// Restores what [`Model::save`] wrote, into a model freshly built by
    /// [`Model::new`] from the same parameters. Must reject inconsistent data.
    fn load(&mut self, r: &mut Reader) -> Result<(), String>;

    /// The layout of what [`Model::save`] writes: a version byte every serialised
    /// state carries (see [`serial`]). Raise it when `save` changes, and say in
    /// [`Model::load_layout`] what becomes of the older layouts. 0, the default, is the
    /// layout of every state saved before the byte existed.
    const STATE_LAYOUT: u8 = 0;

    /// What the model calls its layout `layout` in messages (the default: "layout N").
    fn layout_name(layout: u8) -> String {
        format!("layout {layout}")
    }

    /// Restores a state whose model part is in `layout`: [`Model::load`] for
    /// [`Model::STATE_LAYOUT`]; another layout (an older binary's, or a newer one) is
    /// refused by name, unless the model overrides this to read it.
    fn load_layout(&mut self, layout: u8, r: &mut Reader) -> Result<(), String> {
        if layout == Self::STATE_LAYOUT {
            self.load(r)
        } else {
            Err(Self::unreadable_layout(layout, &[Self::STATE_LAYOUT]))
        }
    }

    // ---- Model Exchange (FMI 2.0 chapter 3). The defaults: a Co-Simulation model only.

    /// Whether the model has a Model Exchange interface: `fmi2Instantiate` with
    /// `fmi2ModelExchange` makes an instance that the host's solver integrates, through
    /// [`Model::derivatives`] and the other methods below (all of which must then be
    /// implemented); without it, such an instantiation is refused.
    const MODEL_EXCHANGE: bool = false;

    /// The value references of the continuous states, in the order of the state vector
    /// (`ModelStructure/Derivatives`).
    const STATES: &'static [u32] = &[];

    /// The value references of their derivatives, in the same order.
    const DERIVATIVES: &'static [u32] = &[];

    /// The states' nominal values, in the same order (`fmi2GetNominalsOfContinuousStates`).
    const NOMINALS: &'static [f64] = &[];

    /// Whether [`Model::directional_derivative`] is implemented
    /// (`providesDirectionalDerivative` of the ModelExchange element).
    const DIRECTIONAL_DERIVATIVES: bool = false;

    /// The continuous states when initialisation ends (or when they are read during it),
    /// from the model just built by [`Model::new_in`]: `x` has [`Model::STATES`]' length.
    fn initial_states(&mut self, store: &Store, x: &mut [f64]) {
        let _ = (store, x);
    }

    /// The state derivatives `dx` at time `t` and states `x` (finite, both of
    /// [`Model::STATES`]' length), with the inputs and parameters in `store`.
    fn derivatives(&mut self, store: &Store, t: f64, x: &[f64], dx: &mut [f64]) {
        let _ = (store, t, x);
        dx.fill(f64::NAN);
    }

    /// Writes every output and local variable (the states among them, and their
    /// derivatives) for time `t` and states `x` into `store`: a Model Exchange
    /// instance's [`Model::outputs`].
    fn continuous_outputs(&mut self, store: &mut Store, t: f64, x: &[f64]) {
        let _ = (t, x);
        self.outputs(store);
    }

    /// `dz = (∂unknowns/∂knowns) dv` at time `t`, states `x`: `unknowns` are value
    /// references of outputs and of [`Model::DERIVATIVES`], `knowns` of inputs and of
    /// [`Model::STATES`] (the plumbing checked both lists and that `dv` is finite).
    #[allow(clippy::too_many_arguments)]
    fn directional_derivative(
        &mut self,
        store: &Store,
        t: f64,
        x: &[f64],
        unknowns: &[u32],
        knowns: &[u32],
        dv: &[f64],
        dz: &mut [f64],
    ) -> Result<(), String> {
        let _ = (store, t, x, unknowns, knowns, dv, dz);
        Err("no directional derivatives".into())
    }

    /// The message refusing a state in `layout`, naming the layouts this binary
    /// `reads` (for [`Model::load_layout`], the default's and a model's own).
    fn unreadable_layout(layout: u8, reads: &[u8]) -> String {
        let reads: Vec<String> = reads.iter().map(|&l| Self::layout_name(l)).collect();
        format!(
            "the model state of {} is in {}; this binary reads {}",
            Self::info().model_name,
            Self::layout_name(layout),
            reads.join(" and ")
        )
    }
}
