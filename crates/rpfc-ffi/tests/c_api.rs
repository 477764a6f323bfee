//! The C API from C, for each controller (PFC, PFC + NDO, SDRE, IOL + ESO):
//! * the C closed loop of `examples/c` (closed_loop.c, plant.c), compiled with the system
//!   C compiler against the static library and the committed header, gives the commands
//!   of the same loop written in Rust, bit for bit (one dropped sample included);
//! * `tests/c/api_checks.c` checks the contract from C (every refusal, the telemetry
//!   counters, the timing contract, the schedule, the reset);
//! * from Rust: scheduling through the C functions is the core controller built at the
//!   told condition, storage that is misaligned is refused, the header declares every
//!   function.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use rpfc_core::control::{IolEso, IolEsoParams, Pfc, PfcParams, Sdre, SdreParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, AirframeParams, Controller, Measurement, Telemetry, Vector3};
use rpfc_ffi::*;

const HERE: &str = env!("CARGO_MANIFEST_DIR");

/// The static library: `cargo test` builds only the rlib, so the test runs `cargo build
/// -p rpfc-ffi` itself (once per test binary), into a target directory of its own (no
/// contention with the running cargo's lock), and returns the path of `librpfc_ffi.a`.
fn static_library() -> &'static Path {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        // target/<profile>/deps/c_api-<hash> -> target
        let exe = std::env::current_exe().unwrap();
        let target = exe.parent().unwrap().parent().unwrap().parent().unwrap().to_path_buf();
        let dir = target.join("c-api-test");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let st = Command::new(cargo)
            .args(["build", "--offline", "-p", "rpfc-ffi", "--target-dir"])
            .arg(&dir)
            .current_dir(HERE)
            .output()
            .expect("cargo");
        assert!(st.status.success(), "building the static library failed:\n{}", String::from_utf8_lossy(&st.stderr));
        let lib = dir.join("debug").join("librpfc_ffi.a");
        assert!(lib.is_file(), "static library not built at {}", lib.display());
        lib
    })
}

/// Compile C `sources` against the header and the static library as examples/c/Makefile
/// does (plus -Werror), into a temporary executable.
fn compile(name: &str, sources: &[PathBuf]) -> PathBuf {
    let exe = std::env::temp_dir().join(format!("rpfc-c-{name}-{}", std::process::id()));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let st = Command::new(&cc)
        .args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-I"])
        .arg(Path::new(HERE).join("include"))
        .args(sources)
        .arg(static_library())
        .args(["-lgcc_s", "-lutil", "-lrt", "-lpthread", "-lm", "-ldl", "-lc", "-o"])
        .arg(&exe)
        .output()
        .expect("a C compiler (cc)");
    assert!(st.status.success(), "C build of {name} failed:\n{}", String::from_utf8_lossy(&st.stderr));
    exe
}

/// The example's closed loop, built once.
fn example() -> &'static Path {
    static EXE: OnceLock<PathBuf> = OnceLock::new();
    EXE.get_or_init(|| {
        let dir = Path::new(HERE).join("../../examples/c");
        compile("closed-loop", &[dir.join("closed_loop.c"), dir.join("plant.c")])
    })
}

/// examples/c/plant.c in Rust, operation for operation (the same libm `cos`, `sin` as
/// the C program's), so that the two loops are the same arithmetic.
struct Plant {
    k1: f64,
    k2: f64,
    an: f64,
    bn: f64,
    cn: f64,
    dn: f64,
    am: f64,
    bm: f64,
    cm: f64,
    dm: f64,
    tau: f64,
    d: [f64; 3],
}

const PI: f64 = std::f64::consts::PI;

impl Plant {
    fn paper(d: [f64; 3]) -> Self {
        let (rho, v, s, m, iyy, diam, mach) = (0.654, 947.6, 4.087e-2, 4410.0, 247.44, 0.229, 3.0);
        let q = 0.5 * rho * v * v;
        Self {
            k1: 180.0 * q * s / (PI * m * v),
            k2: 180.0 * q * s * diam / (PI * iyy),
            an: 1.03e-4,
            bn: -9.45e-3,
            cn: -1.7e-1 * (2.0 - mach / 3.0),
            dn: -3.4e-2,
            am: 2.15e-4,
            bm: -1.95e-2,
            cm: 5.1e-2 * (-7.0 + 8.0 * mach / 3.0),
            dm: -2.06e-1,
            tau: 0.1,
            d,
        }
    }

    fn derivative(&self, x: &[f64; 3], u: f64) -> [f64; 3] {
        let (al, c) = (x[0], (x[0] * PI / 180.0).cos());
        let f1 = self.k1 * (self.an * al * al * al + self.bn * al.abs() * al + self.cn * al) * c;
        let b1 = self.k1 * self.dn * c;
        let f2 = self.k2 * (self.am * al * al * al + self.bm * al.abs() * al + self.cm * al);
        let b2 = self.k2 * self.dm;
        [f1 + x[1] + b1 * x[2] + self.d[0], f2 + b2 * x[2] + self.d[1], (u - x[2]) / self.tau + self.d[2]]
    }

    fn rk4(&self, x: &mut [f64; 3], u: f64, h: f64) {
        let along = |k: &[f64; 3], s: f64| std::array::from_fn::<f64, 3, _>(|i| x[i] + s * k[i]);
        let k1 = self.derivative(x, u);
        let k2 = self.derivative(&along(&k1, 0.5 * h), u);
        let k3 = self.derivative(&along(&k2, 0.5 * h), u);
        let k4 = self.derivative(&along(&k3, h), u);
        for i in 0..3 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// The reference of plant.c (eq 27).
fn eq27(t: f64) -> f64 {
    if t < 2.0 {
        15.0
    } else if t < 4.0 {
        -10.0
    } else if t < 6.0 {
        0.0
    } else {
        10.0 * (2.0 * PI * t / 3.0).sin()
    }
}

/// The loop of examples/c/closed_loop.c in Rust: 300 periods of 10 ms, 10 RK4 steps
/// each, the angle of attack of period 150 NaN.
fn rust_loop(c: &mut dyn Controller) -> (Vec<f64>, Telemetry) {
    let plant = Plant::paper([0.1, 50.0, 1.0]);
    let mut x = [0.0; 3];
    let mut us = Vec::new();
    for k in 0..300 {
        let t = k as f64 * 0.01;
        let alpha = if k == 150 { f64::NAN } else { x[0] };
        let u = c.update(t, &Measurement { alpha, q: x[1], delta: x[2] }, &eq27);
        us.push(u);
        for _ in 0..10 {
            plant.rk4(&mut x, u, 0.01 / 10.0);
        }
    }
    (us, c.telemetry())
}

/// Run the C loop of controller `name` and compare it with the Rust loop of `rust`:
/// every command and the telemetry, bit for bit.
fn bit_for_bit(name: &str, mut rust: impl Controller) -> Telemetry {
    let out = Command::new(example()).args(["--trace", name]).output().unwrap();
    assert!(out.status.success(), "{name}: the C loop exited with {:?}", out.status.code());
    let text = String::from_utf8(out.stdout).unwrap();
    let (commands, telemetry) = text.trim_end().rsplit_once('\n').unwrap();
    let c_us: Vec<f64> = commands.lines().map(|l| l.parse().unwrap()).collect();
    let (rust_us, tel) = rust_loop(&mut rust);
    assert_eq!(c_us.len(), 300);
    for (k, (a, b)) in c_us.iter().zip(&rust_us).enumerate() {
        assert_eq!(a.to_bits(), b.to_bits(), "{name}, period {k}: C {a:e} vs Rust {b:e}");
    }
    let fields: Vec<&str> = telemetry.split(' ').collect();
    assert_eq!((fields[0], fields.len()), ("telemetry", 7), "{name}: {telemetry}");
    let counts: Vec<u32> = fields[1..4].iter().map(|v| v.parse().unwrap()).collect();
    assert_eq!(counts, [tel.fallbacks, tel.bad_measurements, tel.timing_faults], "{name}: counters");
    let d_hat: Vec<u64> = fields[4..].iter().map(|v| v.parse::<f64>().unwrap().to_bits()).collect();
    let d = tel.d_hat.unwrap_or_default();
    assert_eq!(d_hat, [d.x.to_bits(), d.y.to_bits(), d.z.to_bits()], "{name}: d_hat");
    let umax = rust_us.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    println!("{name}: 300 commands, C == Rust bit for bit (max |u| {umax:.3} deg); {telemetry}");
    assert_eq!(tel.bad_measurements, 1, "{name}: the dropped sample is counted");
    tel
}

#[test]
fn c_closed_loop_pfc_equals_rust_bit_for_bit() {
    bit_for_bit("pfc", Pfc::new(Airframe::default(), PfcParams::default(), None).unwrap());
}

#[test]
fn c_closed_loop_pfc_ndo_equals_rust_bit_for_bit() {
    let tel = bit_for_bit(
        "pfc-ndo",
        Pfc::new(Airframe::default(), PfcParams::default(), Some(NdoParams::default())).unwrap(),
    );
    // and the NDO found the constant external disturbance (the plant is the nominal one)
    let d = tel.d_hat.unwrap();
    assert!((d[1] - 50.0).abs() < 1.0, "d2 estimate {}", d[1]);
}

#[test]
fn c_closed_loop_sdre_equals_rust_bit_for_bit() {
    bit_for_bit("sdre", Sdre::new(Airframe::default(), SdreParams::default()).unwrap());
}

#[test]
fn c_closed_loop_iol_eso_equals_rust_bit_for_bit() {
    bit_for_bit("iol-eso", IolEso::new(Airframe::default(), IolEsoParams::default()).unwrap());
}

/// The Rust transcription of plant.c is the paper's airframe (the core's model, with its
/// own libm), to rounding.
#[test]
fn the_example_plant_is_the_paper_airframe() {
    let plant = Plant::paper([0.0; 3]);
    let af = Airframe::default();
    for (x, u) in [([0.0, 0.0, 0.0], 1.0), ([15.0, -20.0, 3.0], -5.0), ([-7.5, 40.0, -12.0], 20.0)] {
        let want = af.derivative(&Vector3::from(x), u);
        let got = plant.derivative(&x, u);
        for i in 0..3 {
            assert!((got[i] - want[i]).abs() <= 1e-12 * (1.0 + want[i].abs()), "{x:?}: {got:?} vs {want}");
        }
    }
}

/// The C program of the contract's checks (tests/c/api_checks.c) passes.
#[test]
fn c_api_contract_checks_pass() {
    let exe = compile("api-checks", &[Path::new(HERE).join("tests/c/api_checks.c")]);
    let out = Command::new(&exe).output().unwrap();
    let _ = std::fs::remove_file(&exe);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// One controller's C functions, for the tests below.
struct Api<S, P> {
    default_params: extern "C" fn() -> P,
    init: unsafe extern "C" fn(*mut S, usize, *const P) -> i32,
    step: unsafe extern "C" fn(*mut S, f64, f64, f64, f64, RpfcReferenceFn, *mut std::ffi::c_void) -> f64,
    schedule: unsafe extern "C" fn(*mut S, f64, f64) -> i32,
    telemetry: unsafe extern "C" fn(*const S, *mut RpfcTelemetry) -> i32,
}

macro_rules! api {
    ($default_params:ident, $init:ident, $step:ident, $schedule:ident, $telemetry:ident) => {
        Api { default_params: $default_params, init: $init, step: $step, schedule: $schedule, telemetry: $telemetry }
    };
}

/// Zeroed storage of type `S` (a `[u64; N]` struct).
fn zeroed<S>() -> Box<S> {
    // SAFETY: every storage type is an array of integers, for which zero is valid.
    Box::new(unsafe { std::mem::zeroed() })
}

extern "C" fn r(t: f64, _: *mut std::ffi::c_void) -> f64 {
    eq27(t)
}

/// Through the C functions: the design condition from the atmosphere is the Rust
/// controller built at `AirframeParams::at_condition`; scheduled at that condition it
/// flies bit for bit as the unscheduled one; told another condition, as the one built there.
fn schedule_matches_rust<S, P, C: Controller>(
    api: Api<S, P>,
    atmosphere: impl Fn(&mut P),
    build: impl Fn(Airframe) -> C,
) {
    let mut p = (api.default_params)();
    atmosphere(&mut p);
    let at = |mach: f64, alt: f64| build(Airframe::new(AirframeParams::default().at_condition(mach, alt).unwrap()));
    let x = Measurement { alpha: 0.5, q: 1.0, delta: -0.2 };
    let step = |c: &mut S, t: f64| unsafe { (api.step)(c, t, x.alpha, x.q, x.delta, Some(r), std::ptr::null_mut()) };
    for (mach, alt) in [(3.0, 6096.0), (2.0, 12_000.0)] {
        let mut storage = zeroed::<S>();
        assert_eq!(unsafe { (api.init)(&mut *storage, std::mem::size_of::<S>(), &p) }, RPFC_OK);
        let mut rust = at(mach, alt);
        for k in 0..20 {
            let t = k as f64 * 0.01;
            assert_eq!(unsafe { (api.schedule)(&mut *storage, mach, alt) }, RPFC_OK);
            assert_eq!(step(&mut storage, t).to_bits(), rust.update(t, &x, &eq27).to_bits(), "M {mach}, step {k}");
        }
        let mut tel = RpfcTelemetry::default();
        assert_eq!(unsafe { (api.telemetry)(&*storage, &mut tel) }, RPFC_OK);
        assert_eq!(tel.timing_faults, rust.telemetry().timing_faults);
    }
}

#[test]
fn scheduling_through_the_c_api_matches_rust() {
    let pfc = api! { rpfc_pfc_default_params, rpfc_pfc_init, rpfc_pfc_step, rpfc_pfc_schedule, rpfc_pfc_telemetry };
    let ndo = api! { rpfc_pfc_ndo_default_params, rpfc_pfc_ndo_init, rpfc_pfc_ndo_step, rpfc_pfc_ndo_schedule, rpfc_pfc_ndo_telemetry };
    let sdre =
        api! { rpfc_sdre_default_params, rpfc_sdre_init, rpfc_sdre_step, rpfc_sdre_schedule, rpfc_sdre_telemetry };
    let iol = api! { rpfc_iol_eso_default_params, rpfc_iol_eso_init, rpfc_iol_eso_step, rpfc_iol_eso_schedule, rpfc_iol_eso_telemetry };
    let pfc_atmosphere = |p: &mut RpfcPfcNdoParams| {
        assert_eq!((p.use_atmosphere, p.n_rise_time_table, p.altitude), (0, 0, 6096.0));
        p.use_atmosphere = 1;
    };
    let design_atmosphere = |d: &mut RpfcDesign| {
        assert_eq!((d.use_atmosphere, d.altitude), (0, 6096.0));
        d.use_atmosphere = 1;
    };
    schedule_matches_rust(pfc, pfc_atmosphere, |af| Pfc::new(af, PfcParams::default(), None).unwrap());
    schedule_matches_rust(ndo, pfc_atmosphere, |af| {
        Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap()
    });
    schedule_matches_rust(
        sdre,
        |p| design_atmosphere(&mut p.design),
        |af| Sdre::new(af, SdreParams::default()).unwrap(),
    );
    schedule_matches_rust(
        iol,
        |p| design_atmosphere(&mut p.design),
        |af| IolEso::new(af, IolEsoParams::default()).unwrap(),
    );
}

/// Misaligned storage is refused by every entry point (and init leaves it untouched).
#[test]
fn misaligned_storage_is_refused() {
    let mut words = vec![0u64; RPFC_IOL_ESO_WORDS + 1];
    let p = rpfc_iol_eso_default_params();
    let odd = unsafe { (words.as_mut_ptr() as *mut u8).add(4) } as *mut RpfcIolEso;
    let mut tel = RpfcTelemetry::default();
    unsafe {
        assert_eq!(rpfc_iol_eso_init(odd, 8 * RPFC_IOL_ESO_WORDS, &p), RPFC_ERR_STORAGE);
        assert_eq!(rpfc_iol_eso_telemetry(odd, &mut tel), RPFC_ERR_STORAGE);
        assert_eq!(rpfc_iol_eso_reset(odd), RPFC_ERR_STORAGE);
        assert_eq!(rpfc_iol_eso_step(odd, 0.0, 1.0, 0.0, 0.0, Some(r), std::ptr::null_mut()), 0.0);
    }
    assert!(words.iter().all(|w| *w == 0));
}

#[test]
fn header_declares_every_function_and_constant() {
    let h = std::fs::read_to_string(Path::new(HERE).join("include/rpfc.h")).unwrap();
    for (words, value, size) in [
        ("RPFC_PFC_WORDS", RPFC_PFC_WORDS, rpfc_pfc_size()),
        ("RPFC_PFC_NDO_WORDS", RPFC_PFC_NDO_WORDS, rpfc_pfc_ndo_size()),
        ("RPFC_SDRE_WORDS", RPFC_SDRE_WORDS, rpfc_sdre_size()),
        ("RPFC_IOL_ESO_WORDS", RPFC_IOL_ESO_WORDS, rpfc_iol_eso_size()),
    ] {
        assert!(h.contains(&format!("#define {words} {value}\n")), "{words} in the header");
        assert!(size <= 8 * value, "{words}");
    }
    let storage = [("pfc", "RpfcPfc"), ("pfc_ndo", "RpfcPfcNdo"), ("sdre", "RpfcSdre"), ("iol_eso", "RpfcIolEso")];
    for (name, ty) in storage {
        for decl in [
            format!("{ty}Params rpfc_{name}_default_params(void);"),
            format!("size_t rpfc_{name}_size(void);"),
            format!("size_t rpfc_{name}_align(void);"),
            format!("int32_t rpfc_{name}_init(struct {ty} *storage"),
            format!("double rpfc_{name}_step(struct {ty} *ctrl,"),
            format!("int32_t rpfc_{name}_schedule(struct {ty} *ctrl, double mach, double altitude);"),
            format!("int32_t rpfc_{name}_set_grid(struct {ty} *ctrl, uint32_t key, const struct RpfcGrid *grid);"),
            format!("int32_t rpfc_{name}_telemetry(const struct {ty} *ctrl, struct RpfcTelemetry *out);"),
            format!("int32_t rpfc_{name}_reset(struct {ty} *ctrl);"),
        ] {
            assert!(h.contains(&decl), "{decl} missing from the header");
        }
    }
    for decl in [
        "int32_t rpfc_sdre_gain(const struct RpfcSdre *ctrl, double *out);",
        "int32_t rpfc_iol_eso_estimate(const struct RpfcIolEso *ctrl, double *out);",
        "typedef struct RpfcPfcNdoParams RpfcPfcParams;",
        "double rise_time_table[8][2];",
        "uint32_t use_atmosphere;",
        "#define RPFC_ERR_STATE -4",
        "#define RPFC_ERR_INTERNAL -5",
    ] {
        assert!(h.contains(decl), "{decl} missing from the header");
    }
    // every field of the telemetry struct, in the order of the Rust one
    let fields = ["double d_hat[3];", "uint32_t fallbacks;", "uint32_t bad_measurements;", "uint32_t timing_faults;"];
    let start = h.find("typedef struct RpfcTelemetry {").expect("RpfcTelemetry in the header");
    let body = &h[start..start + h[start..].find("} RpfcTelemetry;").unwrap()];
    let found: Vec<&str> = body.lines().map(str::trim).filter(|l| !l.starts_with("//") && l.ends_with(';')).collect();
    assert_eq!(found, fields);
    assert_eq!(std::mem::size_of::<RpfcTelemetry>(), 40);
}

/// Through the Rust side of the C API: a jittered call and a time that does not advance
/// are counted in the telemetry struct's `timing_faults`.
#[test]
fn timing_faults_reach_the_c_telemetry() {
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
