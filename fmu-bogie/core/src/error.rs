//! What the model refuses or fails at. The `Display` of each is the message the FMU
//! logs (its adapter hands the plumbing the text).

/// An error of [`crate::BogieTrack`] or [`crate::track::Track`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// Parameters out of their ranges, one message each (`m_b = -1 kg must be
    /// positive`), `"; "`-joined.
    #[error("{}", .0.join("; "))]
    Params(Vec<String>),
    /// A communication step of more than 2^24 internal steps.
    #[error(
        "communication step {h:e} s is too long ({steps:e} internal steps of at most 1/2048 s; the limit is 2^24, 8192 s)"
    )]
    StepTooLong { h: f64, steps: f64 },
    /// A step made the state non-finite; the model kept the state before it.
    #[error("the state became non-finite")]
    NonFinite,
    /// A saved state that is not finite, not consistent, or of other coordinates.
    #[error("{0}")]
    SavedState(String),
}

/// The message, for a caller that speaks in text (the FMU's adapter).
impl From<Error> for String {
    fn from(e: Error) -> String {
        e.to_string()
    }
}

#[cfg(test)]
mod tests {
    use crate::{BogieTrack, Error, Inputs, Params};

    #[test]
    fn each_refusal_says_what_is_wrong() {
        let p = Params { m_b: -1.0, c_b: -2.0, ..Params::DEFAULT };
        let Err(e) = BogieTrack::new(&p, &Inputs::DEFAULT) else { panic!("m_b = -1 accepted") };
        assert!(matches!(&e, Error::Params(v) if v.len() == 2), "{e:?}");
        assert_eq!(e.to_string(), "m_b = -1 kg must be positive; c_b = -2 N.s/m must not be negative");
        let mut m = BogieTrack::new(&Params::DEFAULT, &Inputs::DEFAULT).unwrap();
        let e = m.step(&Inputs::DEFAULT, 1e4).unwrap_err();
        assert_eq!(e, Error::StepTooLong { h: 1e4, steps: 2.048e7 });
        assert_eq!(
            e.to_string(),
            "communication step 1e4 s is too long (2.048e7 internal steps of at most 1/2048 s; the limit is 2^24, 8192 s)"
        );
        let e: String = Error::NonFinite.into();
        assert_eq!(e, "the state became non-finite");
    }
}
