//! The one mechanism behind every controller's C functions: a storage type implements
//! [`CApi`] (which core controller it holds, its parameter struct, how to build it), the
//! generic functions here do the checks and the work, and the [`c_api!`] macro writes a
//! controller's eight `extern "C"` functions as one-line calls to them.
//!
//! What the storage holds: a [`Slot`], a tag naming the controller kind, then the core
//! controller. Every entry point checks the pointer (null, alignment) and the tag before
//! it touches the controller, so storage that was never initialized (or holds another
//! kind) is refused with [`RPFC_ERR_STATE`] instead of being read as a controller. The
//! work runs inside [`guard`]: on a panic (none is known: the core denies the panicking
//! constructs) the call returns an error and leaves the controller as it was.

use core::ffi::c_void;
use core::mem::{align_of, size_of, MaybeUninit};
use std::panic::{catch_unwind, AssertUnwindSafe};

use rpfc_core::schedule::AirData;
use rpfc_core::{Controller, Measurement, Reference};

use crate::{
    RpfcReferenceFn, RpfcTelemetry, RPFC_ERR_INTERNAL, RPFC_ERR_NULL, RPFC_ERR_PARAM, RPFC_ERR_STATE, RPFC_ERR_STORAGE,
    RPFC_OK,
};

/// A controller behind the C API, implemented by its opaque storage type.
pub(crate) trait CApi: Sized {
    /// The core controller the storage holds.
    type Controller: Controller + Copy;
    /// The C parameter struct.
    type Params;
    /// The tag written in front of the controller (one per kind).
    const TAG: u64;
    /// The controller the parameters describe, `None` for a parameter out of range.
    fn build(p: &Self::Params) -> Option<Self::Controller>;
}

/// What the storage holds once initialized.
#[repr(C)]
pub(crate) struct Slot<C> {
    tag: u64,
    controller: C,
}

/// Bytes of storage a controller of kind `S` needs.
pub(crate) const fn size<S: CApi>() -> usize {
    size_of::<Slot<S::Controller>>()
}

/// The alignment that storage needs.
pub(crate) const fn align<S: CApi>() -> usize {
    align_of::<Slot<S::Controller>>()
}

/// `true` when `words` 64-bit words hold a controller of kind `S` (checked at compile time
/// for every storage type).
pub(crate) const fn fits<S: CApi>(words: usize) -> bool {
    size::<S>() <= 8 * words && align::<S>() <= 8
}

/// Run `f`; a panic becomes `on_panic` (no unwinding into C).
pub(crate) fn guard<T>(on_panic: T, f: impl FnOnce() -> T) -> T {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(on_panic)
}

/// The slot behind `ptr`, or the status code that refuses it.
///
/// # Safety
/// A non-null, aligned `ptr` must point to at least one readable 64-bit word (the tag),
/// and a tagged one to an initialized slot.
unsafe fn slot<S: CApi>(ptr: *const S) -> Result<*mut Slot<S::Controller>, i32> {
    if ptr.is_null() {
        return Err(RPFC_ERR_NULL);
    }
    if !(ptr as usize).is_multiple_of(align::<S>()) {
        return Err(RPFC_ERR_STORAGE);
    }
    // SAFETY: aligned (to at least 8: `fits`), non-null, and at least a tag long.
    if unsafe { (ptr as *const u64).read() } != S::TAG {
        return Err(RPFC_ERR_STATE);
    }
    Ok(ptr as *mut Slot<S::Controller>)
}

/// Run `f` on a copy of the controller behind `ptr` and store the copy back when `f`
/// returned: `Err` with the status code when the storage is refused or `f` panicked (the
/// controller is then left as it was).
///
/// # Safety
/// As [`slot`].
unsafe fn with_controller<S: CApi, T>(ptr: *mut S, f: impl FnOnce(&mut S::Controller) -> T) -> Result<T, i32> {
    let slot = unsafe { slot(ptr) }?;
    // SAFETY: the tag says the slot holds an initialized controller (plain data, `Copy`).
    let mut work = unsafe { (*slot).controller };
    let out = guard(Err(RPFC_ERR_INTERNAL), || Ok(f(&mut work)))?;
    // SAFETY: as above; the storage is the caller's, writable.
    unsafe { (*slot).controller = work };
    Ok(out)
}

/// See the `_init` functions of the header.
///
/// # Safety
/// `storage` must point to `len` writable bytes; `params` to a valid parameter struct.
pub(crate) unsafe fn init<S: CApi>(storage: *mut S, len: usize, params: *const S::Params) -> i32 {
    if storage.is_null() || params.is_null() {
        return RPFC_ERR_NULL;
    }
    if len < size::<S>() || !(storage as usize).is_multiple_of(align::<S>()) {
        return RPFC_ERR_STORAGE;
    }
    // SAFETY: checked non-null; the caller guarantees validity.
    let p = unsafe { &*params };
    match guard(Err(RPFC_ERR_INTERNAL), || S::build(p).ok_or(RPFC_ERR_PARAM)) {
        Ok(controller) => {
            let slot = Slot { tag: S::TAG, controller };
            // SAFETY: size and alignment checked above; written whole, so a failed init
            // leaves the storage untouched.
            unsafe { (storage as *mut MaybeUninit<Slot<S::Controller>>).write(MaybeUninit::new(slot)) };
            RPFC_OK
        }
        Err(code) => code,
    }
}

/// A C reference signal.
struct CReference {
    f: unsafe extern "C" fn(f64, *mut c_void) -> f64,
    user: *mut c_void,
}

impl Reference for CReference {
    fn value(&self, t: f64) -> f64 {
        // SAFETY: the caller of the step function guarantees the function is callable.
        unsafe { (self.f)(t, self.user) }
    }
}

/// See the `_step` functions of the header: the command, or 0 when refused.
///
/// # Safety
/// `ctrl` as the header says; `reference` callable with `user`.
pub(crate) unsafe fn step<S: CApi>(
    ctrl: *mut S,
    t: f64,
    meas: Measurement,
    reference: RpfcReferenceFn,
    user: *mut c_void,
) -> f64 {
    let Some(f) = reference else { return 0.0 };
    let r = CReference { f, user };
    unsafe { with_controller(ctrl, |c| c.update(t, &meas, &r)) }.unwrap_or(0.0)
}

/// See the `_schedule` functions of the header.
///
/// # Safety
/// `ctrl` as the header says.
pub(crate) unsafe fn schedule<S: CApi>(ctrl: *mut S, mach: f64, altitude: f64) -> i32 {
    let air = AirData { mach, altitude };
    let told = if air.is_finite() { RPFC_OK } else { RPFC_ERR_PARAM };
    unsafe { with_controller(ctrl, |c| c.schedule(&air)) }.map_or_else(|code| code, |()| told)
}

/// Apply `f` to the controller (kept only when `f` succeeds): `RPFC_OK` or `f`'s code
/// (or `RPFC_ERR_NULL`, `RPFC_ERR_STATE`, `RPFC_ERR_INTERNAL`).
///
/// # Safety
/// `ctrl` as the header says.
pub(crate) unsafe fn modify<S: CApi>(ctrl: *mut S, f: impl FnOnce(&mut S::Controller) -> Result<(), i32>) -> i32 {
    let r = unsafe {
        with_controller(ctrl, |c| {
            let mut work = *c;
            let r = f(&mut work);
            if r.is_ok() {
                *c = work;
            }
            r
        })
    };
    match r {
        Ok(Ok(())) => RPFC_OK,
        Ok(Err(code)) | Err(code) => code,
    }
}

/// See the `_reset` functions of the header.
///
/// # Safety
/// `ctrl` as the header says.
pub(crate) unsafe fn reset<S: CApi>(ctrl: *mut S) -> i32 {
    unsafe { with_controller(ctrl, |c| c.reset()) }.map_or_else(|code| code, |()| RPFC_OK)
}

/// Write `read(controller)` to `out` (the controller is only read: `ctrl` may be const).
///
/// # Safety
/// `ctrl` as the header says; `out` null or writable.
pub(crate) unsafe fn read<S: CApi, T>(ctrl: *const S, out: *mut T, read: impl FnOnce(&S::Controller) -> T) -> i32 {
    if out.is_null() {
        return RPFC_ERR_NULL;
    }
    let value = unsafe { slot(ctrl) }.and_then(|slot| {
        // SAFETY: the tag says the slot holds an initialized controller.
        let c = unsafe { &(*slot).controller };
        guard(Err(RPFC_ERR_INTERNAL), || Ok(read(c)))
    });
    match value {
        Ok(v) => {
            // SAFETY: checked non-null; the caller guarantees it is writable.
            unsafe { out.write(v) };
            RPFC_OK
        }
        Err(code) => code,
    }
}

/// See the `_telemetry` functions of the header.
///
/// # Safety
/// `ctrl` as the header says; `out` writable.
pub(crate) unsafe fn telemetry<S: CApi>(ctrl: *const S, out: *mut RpfcTelemetry) -> i32 {
    unsafe {
        read(ctrl, out, |c| {
            let t = c.telemetry();
            let d = t.d_hat.unwrap_or_default();
            RpfcTelemetry {
                d_hat: [d.x, d.y, d.z],
                fallbacks: t.fallbacks,
                bad_measurements: t.bad_measurements,
                timing_faults: t.timing_faults,
            }
        })
    }
}

/// Each controller's storage type and its eight C functions, each a call to the generic
/// function of the same name above. An entry a controller: the paragraph of the step
/// function's docs on time (doc comments), then on one line the controller's label (for
/// the docs), its storage type and words constant (`NAME = words`), its parameter struct,
/// the core controller, its tag, its default and build functions, and the eight function
/// names.
macro_rules! c_api {
    ($(
        $(#[$timing:meta])+
        $label:literal, $storage:ident, $words:ident = $n:literal, $params:ident, $controller:ty, $tag:literal,
        $defaults:path, $build:path, [$default_params:ident, $size:ident, $align:ident, $init:ident, $step:ident,
        $schedule:ident, $telemetry:ident, $reset:ident];
    )+) => {$(
        #[doc = concat!(" 64-bit words of ", $label, " storage (checked against the Rust type at compile time).")]
        pub const $words: usize = $n;

        #[doc = concat!(" Storage for one ", $label, " controller, to declare statically or on the stack: opaque, at")]
        /// least the size of the Rust type and 8-byte aligned (64-bit words). Do not touch its
        #[doc = concat!(" contents; [`", stringify!($init), "`] fills it.")]
        #[repr(C)]
        pub struct $storage {
            /// Opaque.
            pub opaque: [u64; $words],
        }

        const _: () = assert!($crate::api::fits::<$storage>($words));

        impl $crate::api::CApi for $storage {
            type Controller = $controller;
            type Params = $params;
            const TAG: u64 = u64::from_le_bytes(*$tag);
            fn build(p: &$params) -> Option<$controller> {
                $build(p)
            }
        }

        #[doc = concat!(" The default parameters of ", $label, " (the paper's values; see its parameter struct).")]
        #[no_mangle]
        pub extern "C" fn $default_params() -> $params {
            $defaults()
        }

        #[doc = concat!(" Bytes of storage one ", $label, " controller needs.")]
        #[no_mangle]
        pub extern "C" fn $size() -> usize {
            $crate::api::size::<$storage>()
        }

        /// Alignment the storage needs.
        #[no_mangle]
        pub extern "C" fn $align() -> usize {
            $crate::api::align::<$storage>()
        }

        #[doc = concat!(" Initialize one ", $label, " controller in `storage` (`len` bytes, aligned to")]
        #[doc = concat!(" [`", stringify!($align), "`]). Returns [`RPFC_OK`], or an error code and leaves the storage")]
        /// untouched: [`RPFC_ERR_NULL`], [`RPFC_ERR_STORAGE`] (too small or misaligned),
        /// [`RPFC_ERR_PARAM`] (a parameter out of range).
        ///
        /// # Safety
        /// `storage` must point to `len` writable bytes; `params` to a valid parameter struct.
        #[no_mangle]
        pub unsafe extern "C" fn $init(storage: *mut $storage, len: usize, params: *const $params) -> i32 {
            unsafe { $crate::api::init(storage, len, params) }
        }

        /// One control period: the command u (deg) from the measured state at time `t` (s).
        /// `reference(t, user)` gives alpha_c (deg) at any time (the controller may read it
        /// ahead or at past instants). Returns 0 on a null pointer, or storage that holds no
        #[doc = concat!(" initialized ", $label, " controller.")]
        ///
        /// Timing contract: one call per control period, `t` on a clock that advances.
        $(#[$timing])+
        ///
        /// # Safety
        #[doc = concat!(" `ctrl` must point to storage passed to [`", stringify!($init), "`] (or to at least")]
        /// 8 readable bytes); `reference` must be callable with `user`.
        #[no_mangle]
        pub unsafe extern "C" fn $step(
            ctrl: *mut $storage,
            t: f64,
            alpha: f64,
            q: f64,
            delta: f64,
            reference: $crate::RpfcReferenceFn,
            user: *mut core::ffi::c_void,
        ) -> f64 {
            unsafe { $crate::api::step(ctrl, t, rpfc_core::Measurement { alpha, q, delta }, reference, user) }
        }

        /// Tell the controller the flight condition (air data: Mach number, geometric altitude
        #[doc = concat!(" in m), before its [`", stringify!($step), "`]: the design model is re-evaluated there when")]
        /// the condition moved, with the standard atmosphere; told the condition it was designed
        /// for, the controller is unchanged. A condition outside the envelope is clamped into it
        /// (Mach to [0.1, 20], altitude to [-2000, 32161] m). Returns [`RPFC_OK`],
        /// [`RPFC_ERR_NULL`], [`RPFC_ERR_STATE`], or [`RPFC_ERR_PARAM`] for a value that is not
        /// finite (ignored, and counted in `bad_measurements`).
        ///
        /// # Safety
        #[doc = concat!(" `ctrl` as for [`", stringify!($step), "`].")]
        #[no_mangle]
        pub unsafe extern "C" fn $schedule(ctrl: *mut $storage, mach: f64, altitude: f64) -> i32 {
            unsafe { $crate::api::schedule(ctrl, mach, altitude) }
        }

        /// Read the telemetry. Returns [`RPFC_OK`], [`RPFC_ERR_NULL`] or [`RPFC_ERR_STATE`].
        ///
        /// # Safety
        #[doc = concat!(" `ctrl` as for [`", stringify!($step), "`]; `out` writable.")]
        #[no_mangle]
        pub unsafe extern "C" fn $telemetry(ctrl: *const $storage, out: *mut $crate::RpfcTelemetry) -> i32 {
            unsafe { $crate::api::telemetry(ctrl, out) }
        }

        /// Reset the controller to its initial state (observers and memories cleared, counters
        /// zeroed; the scheduled model kept). Returns [`RPFC_OK`], [`RPFC_ERR_NULL`] or
        /// [`RPFC_ERR_STATE`].
        ///
        /// # Safety
        #[doc = concat!(" `ctrl` as for [`", stringify!($step), "`].")]
        #[no_mangle]
        pub unsafe extern "C" fn $reset(ctrl: *mut $storage) -> i32 {
            unsafe { $crate::api::reset(ctrl) }
        }
    )+};
}

#[cfg(test)]
mod tests {
    use super::*;

    use rpfc_core::Telemetry;

    #[test]
    fn a_panic_becomes_the_fallback_value() {
        assert_eq!(guard(RPFC_ERR_INTERNAL, || panic!("inside the C API")), RPFC_ERR_INTERNAL);
        assert_eq!(guard(RPFC_ERR_INTERNAL, || RPFC_OK), RPFC_OK);
    }

    /// A controller that counts its steps and panics on a negative angle of attack or a
    /// non-finite told Mach number, behind the generic functions.
    #[derive(Clone, Copy)]
    struct Fragile {
        steps: u32,
    }

    impl Controller for Fragile {
        fn update(&mut self, _t: f64, meas: &Measurement, _reference: &dyn Reference) -> f64 {
            self.steps += 1;
            assert!(meas.alpha >= 0.0, "a test panic");
            self.steps as f64
        }
        fn reset(&mut self) {
            self.steps = 0;
        }
        fn telemetry(&self) -> Telemetry {
            Telemetry { fallbacks: self.steps, ..Telemetry::default() }
        }
        fn schedule(&mut self, air: &AirData) {
            self.steps += 100;
            assert!(air.mach.is_finite(), "a test panic");
        }
    }

    #[repr(C)]
    struct FragileStorage([u64; 2]);

    impl CApi for FragileStorage {
        type Controller = Fragile;
        type Params = u32;
        const TAG: u64 = u64::from_le_bytes(*b"rpfc:tst");
        fn build(p: &u32) -> Option<Fragile> {
            (*p < 10).then_some(Fragile { steps: *p })
        }
    }

    extern "C" fn zero(_t: f64, _user: *mut c_void) -> f64 {
        0.0
    }

    /// A panic inside a step, a schedule or a build returns its error and leaves the
    /// controller (or the storage) as it was.
    #[test]
    fn a_panic_leaves_the_controller_as_it_was() {
        let mut s = FragileStorage([0; 2]);
        let steps = |s: &FragileStorage| {
            let mut tel = RpfcTelemetry::default();
            assert_eq!(unsafe { telemetry(s, &mut tel) }, RPFC_OK);
            tel.fallbacks
        };
        let meas = |alpha| Measurement { alpha, q: 0.0, delta: 0.0 };
        unsafe {
            assert_eq!(init(&mut s, 16, &10), RPFC_ERR_PARAM);
            assert_eq!(s.0, [0, 0]);
            assert_eq!(step(&mut s, 0.0, meas(1.0), Some(zero), core::ptr::null_mut()), 0.0);
            assert_eq!(init(&mut s, 16, &3), RPFC_OK);
            assert_eq!(step(&mut s, 0.0, meas(1.0), Some(zero), core::ptr::null_mut()), 4.0);
            assert_eq!(step(&mut s, 0.01, meas(-1.0), Some(zero), core::ptr::null_mut()), 0.0);
            assert_eq!(steps(&s), 4);
            assert_eq!(schedule(&mut s, f64::NAN, 0.0), RPFC_ERR_INTERNAL);
            assert_eq!(steps(&s), 4);
            assert_eq!(schedule(&mut s, 3.0, 0.0), RPFC_OK);
            assert_eq!(steps(&s), 104);
            assert_eq!(reset(&mut s), RPFC_OK);
            assert_eq!(steps(&s), 0);
        }
    }
}
