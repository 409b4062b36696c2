//! The monitoring system's SSD, `BogieMonitoring` (written as `BogieMonitoring.ssp` by
//! `bogie pack`, run by `bogie simulate`): element `bogie` (BogieTrack) drives element
//! `detector` (CccDetector) with `a_b1 → a1`, `a_b2 → a2`; both get the same speed `V`,
//! given as a parameter binding (start value) of each element, so that any SSP master
//! runs the system as shipped; `bogie simulate` overrides it with
//! `--speed`/`--speed-profile`. The other bindings are BogieTrack's start values, bound
//! explicitly so that a user editing the system sees where the failure degrees and
//! the track seed are set.

use bogie_core::variables::start;
use cosim::{
    master::Connection,
    ssp::{Component, Ssd},
    variables::Value,
};

/// The monitoring system (the connections users' masters rely on).
pub fn monitoring_system(speed: f64) -> Ssd {
    let conn = |a: &str, b: &str, c: &str, d: &str| Connection { from: (a.into(), b.into()), to: (c.into(), d.into()) };
    Ssd {
        name: "BogieMonitoring".into(),
        components: vec![
            Component {
                name: "bogie".into(),
                source: "resources/BogieTrack.fmu".into(),
                parameters: vec![
                    ("V".into(), Value::Real(speed)),
                    ("damper1_failure".into(), Value::Real(start::DAMPER1_FAILURE)),
                    ("damper2_failure".into(), Value::Real(start::DAMPER2_FAILURE)),
                    ("track.seed".into(), Value::Integer(start::TRACK_SEED)),
                ],
            },
            Component {
                name: "detector".into(),
                source: "resources/CccDetector.fmu".into(),
                parameters: vec![("V".into(), Value::Real(speed))],
            },
        ],
        connections: vec![conn("bogie", "a_b1", "detector", "a1"), conn("bogie", "a_b2", "detector", "a2")],
        start: 0.0,
        stop: 20.0,
        step: Some(crate::DEFAULT_STEP),
        generator: "bogie pack".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cosim::ssp::{parse_ssd, ssd_xml, Connector};

    #[test]
    fn monitoring_system_round_trip() {
        let ssd = monitoring_system(30.0);
        let conns: Vec<Vec<Connector>> = vec![
            vec![("a_b1".into(), "Real", "output"), ("a_b2".into(), "Real", "output")],
            vec![("a1".into(), "Real", "input"), ("a2".into(), "Real", "input"), ("fault".into(), "Boolean", "output")],
        ];
        let xml = ssd_xml(&ssd, &conns);
        assert!(xml.contains("generationTool=\"bogie pack\""));
        let back = parse_ssd(&xml).unwrap();
        assert_eq!(back.name, "BogieMonitoring");
        assert_eq!(back.components[0].source, "resources/BogieTrack.fmu");
        assert_eq!(back.components[0].parameters, ssd.components[0].parameters);
        assert_eq!(back.components[1].parameters, vec![("V".to_string(), Value::Real(30.0))]);
        assert_eq!(back.step, Some(crate::DEFAULT_STEP));
        let pairs: Vec<_> = back.connections.iter().map(|c| (c.from.clone(), c.to.clone())).collect();
        assert_eq!(pairs, ssd.connections.iter().map(|c| (c.from.clone(), c.to.clone())).collect::<Vec<_>>());
    }
}
