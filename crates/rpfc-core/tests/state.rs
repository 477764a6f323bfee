//! Snapshots: `import_state(export_state())` into a fresh controller continues exactly as
//! the original, bit for bit, for every controller; bad vectors are refused.

use rpfc_core::control::{
    InternalState, IolEso, IolEsoParams, Pfc, PfcParams, Sdre, SdreParams, StateError, StateRole,
};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, Controller, Measurement};

fn reference(t: f64) -> f64 {
    if t < 0.5 {
        8.0
    } else {
        -3.0 + 2.0 * (5.0 * t).sin()
    }
}

fn meas(k: usize) -> Measurement {
    let t = k as f64 * 0.01;
    Measurement { alpha: 6.0 * (2.0 * t).sin(), q: 12.0 * (3.0 * t).cos(), delta: -2.0 + (7.0 * t).sin() }
}

fn check_round_trip<C: Controller + InternalState + Clone>(make: impl Fn() -> C, name: &str, memories: bool) {
    // plain PFC has no memory to set: its (auxiliary) held command starts at 0
    assert_eq!(make().export_state().is_none(), memories, "{name}: a fresh controller's memories are unset");
    for split in [2usize, 17, 60] {
        let mut a = make();
        for k in 0..split {
            a.update(k as f64 * 0.01, &meas(k), &reference);
        }
        let s = a.export_state().expect("state after two updates");
        assert_eq!(s.len(), a.state_layout().len(), "{name}");
        let mut b = make();
        b.import_state(s.as_slice()).unwrap();
        assert_eq!(b.export_state().unwrap(), s, "{name}: export of the import");
        for k in split..split + 80 {
            let t = k as f64 * 0.01;
            let (ua, ub) = (a.update(t, &meas(k), &reference), b.update(t, &meas(k), &reference));
            assert_eq!(ua.to_bits(), ub.to_bits(), "{name}: step {k} after a snapshot at {split}");
        }
        assert_eq!(a.export_state(), b.export_state(), "{name}");
    }
    // refused vectors leave the controller as it was
    let mut c = make();
    for k in 0..3 {
        c.update(k as f64 * 0.01, &meas(k), &reference);
    }
    let before = c.export_state().unwrap();
    let n = before.len();
    assert_eq!(c.import_state(&vec![0.0; n + 1]), Err(StateError::Length { expected: n, found: n + 1 }));
    let mut bad = before.as_slice().to_vec();
    bad[n - 1] = f64::NAN;
    assert_eq!(c.import_state(&bad), Err(StateError::NonFinite { index: n - 1 }));
    assert_eq!(c.export_state().unwrap(), before, "{name}");
}

#[test]
fn every_controller_round_trips() {
    let af = Airframe::default();
    check_round_trip(|| Pfc::new(af, PfcParams::default(), None).unwrap(), "pfc", false);
    check_round_trip(|| Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap(), "pfc-ndo", true);
    check_round_trip(|| Sdre::new(af, SdreParams::default()).unwrap(), "sdre", true);
    check_round_trip(|| IolEso::new(af, IolEsoParams::default()).unwrap(), "iol-eso", true);
}

#[test]
fn layouts() {
    let af = Airframe::default();
    let pfc = Pfc::new(af, PfcParams::default(), None).unwrap();
    let ndo = Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap();
    let sdre = Sdre::new(af, SdreParams::default()).unwrap();
    let iol = IolEso::new(af, IolEsoParams::default()).unwrap();
    let dynamic = |l: &[rpfc_core::control::StateEntry]| l.iter().filter(|e| e.role == StateRole::Dynamic).count();
    assert_eq!((pfc.state_layout().len(), dynamic(pfc.state_layout())), (1, 0));
    assert_eq!((ndo.state_layout().len(), dynamic(ndo.state_layout())), (10, 10));
    assert_eq!((sdre.state_layout().len(), dynamic(sdre.state_layout())), (13, 0));
    assert_eq!((iol.state_layout().len(), dynamic(iol.state_layout())), (8, 8));
    for l in [pfc.state_layout(), ndo.state_layout(), sdre.state_layout(), iol.state_layout()] {
        assert!(l.len() <= rpfc_core::control::MAX_STATE);
    }
}
