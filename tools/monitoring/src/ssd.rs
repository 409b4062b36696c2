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

fn conn(a: &str, b: &str, c: &str, d: &str) -> Connection {
    Connection { from: (a.into(), b.into()), to: (c.into(), d.into()) }
}

/// A BogieTrack element at `speed` with its failure degrees and track seed bound (and
/// the `more` bindings after them).
fn bogie_element(name: &str, speed: f64, more: Vec<(String, Value)>) -> Component {
    let mut parameters = vec![
        ("V".into(), Value::Real(speed)),
        ("damper1_failure".into(), Value::Real(start::DAMPER1_FAILURE)),
        ("damper2_failure".into(), Value::Real(start::DAMPER2_FAILURE)),
        ("track.seed".into(), Value::Integer(start::TRACK_SEED)),
    ];
    parameters.extend(more);
    Component { name: name.into(), source: "resources/BogieTrack.fmu".into(), parameters }
}

/// A CccDetector element at `speed`.
fn detector_element(name: &str, speed: f64) -> Component {
    Component {
        name: name.into(),
        source: "resources/CccDetector.fmu".into(),
        parameters: vec![("V".into(), Value::Real(speed))],
    }
}

/// The monitoring system (the connections users' masters rely on).
pub fn monitoring_system(speed: f64) -> Ssd {
    Ssd {
        name: "BogieMonitoring".into(),
        components: vec![bogie_element("bogie", speed, vec![]), detector_element("detector", speed)],
        connections: vec![conn("bogie", "a_b1", "detector", "a1"), conn("bogie", "a_b2", "detector", "a2")],
        start: 0.0,
        stop: 20.0,
        step: Some(crate::DEFAULT_STEP),
        generator: "bogie pack".into(),
    }
}

/// The whole vehicle, `WholeVehicle` (written as `WholeVehicle.ssp` by `bogie pack`):
/// element `carbody` (CarBody) on the secondary suspensions of `front` and `rear`
/// (two BogieTracks on the same track, the rear one 2 a_c behind: `track.x0` of the
/// front bogie is 2 a_c, of the rear one 0), each bogie's accelerations to its own
/// detector, `front_detector` and `rear_detector`. The loop: each bogie's `z_b`, `v_b` to
/// the carbody, the carbody's `front.F_s`, `rear.F_s` back to the bogies' `F_s`.
pub fn whole_vehicle_system(speed: f64) -> Ssd {
    let bogie = |name: &str, x0: f64| bogie_element(name, speed, vec![("track.x0".into(), Value::Real(x0))]);
    let detector = |name: &str| detector_element(name, speed);
    let a_c = carbody_core::variables::start::A_C;
    let mut connections = Vec::new();
    for (b, d) in [("front", "front_detector"), ("rear", "rear_detector")] {
        connections.push(conn(b, "z_b", "carbody", &format!("{b}.z_b")));
        connections.push(conn(b, "v_b", "carbody", &format!("{b}.v_b")));
        connections.push(conn("carbody", &format!("{b}.F_s"), b, "F_s"));
        connections.push(conn(b, "a_b1", d, "a1"));
        connections.push(conn(b, "a_b2", d, "a2"));
    }
    Ssd {
        name: "WholeVehicle".into(),
        components: vec![
            Component { name: "carbody".into(), source: "resources/CarBody.fmu".into(), parameters: vec![] },
            bogie("front", 2.0 * a_c + start::TRACK_X0),
            bogie("rear", start::TRACK_X0),
            detector("front_detector"),
            detector("rear_detector"),
        ],
        connections,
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
