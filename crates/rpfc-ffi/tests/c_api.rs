//! The C API from C: a closed loop written in C (tests/c/closed_loop.c), compiled with the
//! system C compiler against the static library and the committed header, run, and
//! checked against the same loop in Rust (one dropped sample included; the C program
//! checks the telemetry counters and the timing contract itself).

use std::path::PathBuf;
use std::process::Command;

use rpfc_core::control::{Pfc, PfcParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, Controller, Measurement, Vector3};

/// Build the static library: `cargo test` builds only the rlib, so the test runs
/// `cargo build -p rpfc-ffi` itself, into a target directory of its own (no contention
/// with the running cargo's lock), and returns the path of `librpfc_ffi.a`.
fn static_library() -> PathBuf {
    // target/<profile>/deps/c_api-<hash> -> target
    let exe = std::env::current_exe().unwrap();
    let target = exe.parent().unwrap().parent().unwrap().parent().unwrap().to_path_buf();
    let dir = target.join("c-api-test");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let st = Command::new(cargo)
        .args(["build", "--offline", "-p", "rpfc-ffi", "--target-dir"])
        .arg(&dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo");
    assert!(st.status.success(), "building the static library failed:\n{}", String::from_utf8_lossy(&st.stderr));
    dir.join("debug").join("librpfc_ffi.a")
}

fn eq27(t: f64) -> f64 {
    if t < 2.0 {
        15.0
    } else if t < 4.0 {
        -10.0
    } else if t < 6.0 {
        0.0
    } else {
        10.0 * (2.0 * std::f64::consts::PI * t / 3.0).sin()
    }
}

/// The same loop in Rust (the plant written as in the C file).
fn rust_loop() -> (Vec<f64>, Vector3) {
    let af = Airframe::default();
    let mut c = Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap();
    let d = Vector3::new(0.1, 50.0, 1.0);
    let f = |x: &Vector3, u: f64| af.derivative(x, u) + d;
    let mut x = Vector3::zeros();
    let mut us = Vec::new();
    for k in 0..300 {
        let t = k as f64 * 0.01;
        // one dropped sample, as in the C file
        let alpha = if k == 150 { f64::NAN } else { x[0] };
        let u = c.update(t, &Measurement { alpha, ..Measurement::from_vector(&x) }, &eq27);
        us.push(u);
        for _ in 0..10 {
            let h = 0.001;
            let k1 = f(&x, u);
            let k2 = f(&(x + k1 * (0.5 * h)), u);
            let k3 = f(&(x + k2 * (0.5 * h)), u);
            let k4 = f(&(x + k3 * h), u);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
    }
    (us, c.telemetry().d_hat.unwrap())
}

#[test]
fn c_program_matches_rust() {
    let lib = static_library();
    assert!(lib.is_file(), "static library not built at {}", lib.display());
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let exe = std::env::temp_dir().join(format!("rpfc-c-loop-{}", std::process::id()));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let st = Command::new(&cc)
        .args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off"])
        .arg("-I")
        .arg(here.join("include"))
        .arg(here.join("tests/c/closed_loop.c"))
        .arg(&lib)
        .args(["-lm", "-lpthread", "-ldl", "-o"])
        .arg(&exe)
        .output()
        .expect("a C compiler (cc)");
    assert!(st.status.success(), "C build failed:\n{}", String::from_utf8_lossy(&st.stderr));
    let out = Command::new(&exe).output().unwrap();
    let _ = std::fs::remove_file(&exe);
    assert!(out.status.success(), "C program exited with {:?}", out.status.code());
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    let c_us: Vec<f64> = lines.by_ref().take(300).map(|l| l.parse().unwrap()).collect();
    let dhat: Vec<f64> = lines.next().unwrap().split_whitespace().skip(1).map(|v| v.parse().unwrap()).collect();
    let (rust_us, rust_dhat) = rust_loop();
    assert_eq!(c_us.len(), 300);
    for (k, (a, b)) in c_us.iter().zip(&rust_us).enumerate() {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "step {k}: C {a} vs Rust {b}");
    }
    for i in 0..3 {
        assert!((dhat[i] - rust_dhat[i]).abs() <= 1e-8 * (1.0 + rust_dhat[i].abs()));
    }
    // and the NDO found the constant external disturbance (the plant is the nominal one)
    assert!((dhat[1] - 50.0).abs() < 1.0, "d2 estimate {}", dhat[1]);
}

/// Through the C API: the design condition from the atmosphere is the Rust controller
/// built at `AirframeParams::at_condition`, and scheduled at that condition it flies bit
/// for bit as the unscheduled one; told another condition, as the one built there.
#[test]
fn scheduling_through_the_c_api_matches_rust() {
    use rpfc_core::AirframeParams;
    use rpfc_ffi::*;
    let mut p = rpfc_pfc_ndo_default_params();
    assert_eq!((p.use_atmosphere, p.n_rise_time_table, p.altitude), (0, 0, 6096.0));
    p.use_atmosphere = 1;
    let build = |mach: f64, alt: f64| {
        let af = Airframe::new(AirframeParams::default().at_condition(mach, alt).unwrap());
        Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap()
    };
    let mut storage = RpfcPfcNdo { opaque: [0; RPFC_PFC_NDO_WORDS] };
    assert_eq!(unsafe { rpfc_pfc_ndo_init(&mut storage, std::mem::size_of::<RpfcPfcNdo>(), &p) }, RPFC_OK);
    extern "C" fn r(t: f64, _: *mut std::ffi::c_void) -> f64 {
        eq27(t)
    }
    let x = Measurement { alpha: 0.5, q: 1.0, delta: -0.2 };
    let step = |c: &mut RpfcPfcNdo, t: f64| unsafe {
        rpfc_pfc_ndo_step(c, t, x.alpha, x.q, x.delta, Some(r), std::ptr::null_mut())
    };
    // at the design condition
    let mut design = build(3.0, 6096.0);
    for k in 0..20 {
        let t = k as f64 * 0.01;
        assert_eq!(unsafe { rpfc_pfc_ndo_schedule(&mut storage, 3.0, 6096.0) }, RPFC_OK);
        assert_eq!(step(&mut storage, t).to_bits(), design.update(t, &x, &eq27).to_bits(), "step {k}");
    }
    // a fresh controller told another condition is the one built there
    let mut fresh = RpfcPfcNdo { opaque: [0; RPFC_PFC_NDO_WORDS] };
    assert_eq!(unsafe { rpfc_pfc_ndo_init(&mut fresh, std::mem::size_of::<RpfcPfcNdo>(), &p) }, RPFC_OK);
    assert_eq!(unsafe { rpfc_pfc_ndo_schedule(&mut fresh, 2.0, 12_000.0) }, RPFC_OK);
    let mut there = build(2.0, 12_000.0);
    for k in 0..5 {
        let t = k as f64 * 0.01;
        assert_eq!(step(&mut fresh, t).to_bits(), there.update(t, &x, &eq27).to_bits(), "step {k}");
    }
}

#[test]
fn header_is_up_to_date_with_the_constants() {
    let h = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/include/rpfc.h")).unwrap();
    assert!(h.contains(&format!("#define RPFC_PFC_NDO_WORDS {}", rpfc_ffi::RPFC_PFC_NDO_WORDS)));
    for f in [
        "rpfc_pfc_ndo_init",
        "rpfc_pfc_ndo_step",
        "rpfc_pfc_ndo_telemetry",
        "rpfc_pfc_ndo_reset",
        "rpfc_pfc_ndo_default_params",
        "rpfc_pfc_ndo_schedule",
        "double rise_time_table[8][2];",
        "uint32_t use_atmosphere;",
    ] {
        assert!(h.contains(f), "{f} missing from the header");
    }
    assert!(rpfc_ffi::rpfc_pfc_ndo_size() <= 8 * rpfc_ffi::RPFC_PFC_NDO_WORDS);
    // every field of the telemetry struct, in the order of the Rust one
    let fields = ["double d_hat[3];", "uint32_t fallbacks;", "uint32_t bad_measurements;", "uint32_t timing_faults;"];
    let start = h.find("typedef struct RpfcTelemetry {").expect("RpfcTelemetry in the header");
    let body = &h[start..start + h[start..].find("} RpfcTelemetry;").unwrap()];
    let found: Vec<&str> = body.lines().map(str::trim).filter(|l| !l.starts_with("//") && l.ends_with(';')).collect();
    assert_eq!(found, fields);
    assert_eq!(std::mem::size_of::<rpfc_ffi::RpfcTelemetry>(), 40);
}

/// Through the Rust side of the C API: a jittered call and a time that does not advance
/// are counted in the telemetry struct's `timing_faults`.
#[test]
fn timing_faults_reach_the_c_telemetry() {
    use rpfc_ffi::*;
    unsafe extern "C" fn zero(_t: f64, _user: *mut std::ffi::c_void) -> f64 {
        0.0
    }
    let mut storage = RpfcPfcNdo { opaque: [0; RPFC_PFC_NDO_WORDS] };
    let p = rpfc_pfc_ndo_default_params();
    let mut tel = RpfcTelemetry::default();
    // SAFETY: storage and params are valid, the reference is callable with a null user.
    unsafe {
        assert_eq!(rpfc_pfc_ndo_init(&mut storage, std::mem::size_of_val(&storage), &p), RPFC_OK);
        for t in [0.0, 0.01, 0.02, 0.0305, 0.0305] {
            rpfc_pfc_ndo_step(&mut storage, t, 1.0, 0.0, 0.0, Some(zero), std::ptr::null_mut());
        }
        assert_eq!(rpfc_pfc_ndo_telemetry(&storage, &mut tel), RPFC_OK);
    }
    assert_eq!((tel.timing_faults, tel.bad_measurements), (2, 0));
}
