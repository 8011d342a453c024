//! DJI's Thermal SDK (`libdirp`), loaded at run time, for temperatures from
//! DJI R-JPEGs.
//!
//! # Method
//! DJI's count-to-temperature calibration lives only in its Thermal SDK,
//! which cannot be shipped. When the environment variable
//! [`DJI_TSDK_ENV`](super::dji::DJI_TSDK_ENV) names the SDK's `libdirp.so`
//! (unpacked with the `libv_*.so` it loads beside it), the library is opened
//! once with `libloading` and four functions of DJI's documented C API
//! (`dirp_api.h`) are called per file: `dirp_create_from_rjpeg` (the whole
//! file's bytes), `dirp_get_rjpeg_resolution`, `dirp_measure_ex` (one `float`
//! in deg C a pixel) and `dirp_destroy`. The file's own measurement
//! parameters are used: `dirp_set_measurement_params` is not called, because
//! its struct grew between SDK versions and a mismatch would be silent.
//!
//! The temperatures are DJI's model, not ours. Before they are used this
//! module checks what it can without DJI's model: the SDK's image has the raw
//! image's size, every value is finite and within the SDK's documented range
//! (-40 to 550 deg C), and the temperatures rise with the raw counts (Spearman
//! rank correlation at least [`MIN_RANK_CORRELATION`]). A file that fails any
//! check stays in raw counts with a warning saying why; nothing is guessed.
//!
//! Written by hand over `libloading` because no maintained crate binds
//! `libdirp` (DJI ships only the C header and the binaries).

use std::ffi::c_void;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Lowest Spearman rank correlation between the SDK's temperatures and the
/// raw counts for the temperatures to be used (counts are monotonic in
/// radiance, so a right calibration correlates at about 1.0; noise and the
/// SDK's distance/humidity terms keep it just below).
pub const MIN_RANK_CORRELATION: f64 = 0.95;

/// The SDK's documented measurement range, deg C.
const SDK_RANGE_C: std::ops::RangeInclusive<f32> = -40.0..=550.0;

/// `dirp_resolution_t`.
#[repr(C)]
#[derive(Default)]
struct Resolution {
    width: i32,
    height: i32,
}

type CreateFn = unsafe extern "C" fn(*const u8, i32, *mut *mut c_void) -> i32;
type ResolutionFn = unsafe extern "C" fn(*mut c_void, *mut Resolution) -> i32;
type MeasureExFn = unsafe extern "C" fn(*mut c_void, *mut f32, i32) -> i32;
type DestroyFn = unsafe extern "C" fn(*mut c_void) -> i32;

/// The opened SDK: the library (kept open) and its functions.
struct Sdk {
    _lib: libloading::Library,
    create: CreateFn,
    resolution: ResolutionFn,
    measure_ex: MeasureExFn,
    destroy: DestroyFn,
}

/// The SDK of the process: opened once, from the first path asked for.
static SDK: OnceLock<(PathBuf, Result<Sdk, String>)> = OnceLock::new();

#[allow(unsafe_code)]
fn open(path: &Path) -> Result<Sdk, String> {
    // SAFETY: loading a library runs its initialisers; the user named this
    // library as DJI's Thermal SDK. The symbols are looked up by DJI's
    // documented names and given the signatures of `dirp_api.h`.
    unsafe {
        let lib = libloading::Library::new(path).map_err(|e| e.to_string())?;
        let sym = |name: &[u8]| -> Result<*const c_void, String> {
            lib.get::<*const c_void>(name)
                .map(|s| *s)
                .map_err(|e| format!("{}: {e}", String::from_utf8_lossy(name)))
        };
        let create = sym(b"dirp_create_from_rjpeg")?;
        let resolution = sym(b"dirp_get_rjpeg_resolution")?;
        let measure_ex = sym(b"dirp_measure_ex")?;
        let destroy = sym(b"dirp_destroy")?;
        Ok(Sdk {
            create: std::mem::transmute::<*const c_void, CreateFn>(create),
            resolution: std::mem::transmute::<*const c_void, ResolutionFn>(resolution),
            measure_ex: std::mem::transmute::<*const c_void, MeasureExFn>(measure_ex),
            destroy: std::mem::transmute::<*const c_void, DestroyFn>(destroy),
            _lib: lib,
        })
    }
}

impl Sdk {
    /// Temperatures (deg C, row-major) of one R-JPEG's bytes.
    #[allow(unsafe_code)]
    fn measure(&self, bytes: &[u8]) -> Result<(u32, u32, Vec<f32>), String> {
        let size = i32::try_from(bytes.len()).map_err(|_| "file too large for the SDK")?;
        let mut handle: *mut c_void = std::ptr::null_mut();
        // SAFETY: `bytes` outlives the call; `handle` is an out-pointer.
        let rc = unsafe { (self.create)(bytes.as_ptr(), size, &mut handle) };
        if rc != 0 || handle.is_null() {
            return Err(format!("dirp_create_from_rjpeg returned {rc}"));
        }
        let result = (|| {
            let mut res = Resolution::default();
            // SAFETY: a live handle and an out-struct of the header's layout.
            let rc = unsafe { (self.resolution)(handle, &mut res) };
            if rc != 0 {
                return Err(format!("dirp_get_rjpeg_resolution returned {rc}"));
            }
            let (w, h) = (
                u32::try_from(res.width).map_err(|_| "negative width")?,
                u32::try_from(res.height).map_err(|_| "negative height")?,
            );
            let n = w as usize * h as usize;
            if n == 0 || n > 1 << 24 {
                return Err(format!("the SDK reports a {w}x{h} image"));
            }
            let mut data = vec![0f32; n];
            let bytes_out = i32::try_from(n * std::mem::size_of::<f32>())
                .map_err(|_| "image too large for the SDK")?;
            // SAFETY: `data` holds exactly `bytes_out` bytes of f32.
            let rc = unsafe { (self.measure_ex)(handle, data.as_mut_ptr(), bytes_out) };
            if rc != 0 {
                return Err(format!("dirp_measure_ex returned {rc}"));
            }
            Ok((w, h, data))
        })();
        // SAFETY: the handle came from dirp_create_from_rjpeg and is freed once.
        unsafe { (self.destroy)(handle) };
        result
    }
}

/// Temperatures in deg C from DJI's Thermal SDK at `sdk_path` for the R-JPEG
/// `bytes` whose raw image is `raw` (`width` x `height`), checked as the
/// module docs say.
///
/// # Errors
/// A message saying why the temperatures cannot be used (the library does
/// not open or lacks a function, an SDK call fails, or a check fails); the
/// caller keeps the raw counts and warns.
pub fn temperatures_c(
    sdk_path: &Path,
    bytes: &[u8],
    raw: &[u16],
    width: u32,
    height: u32,
) -> Result<Vec<f32>, String> {
    let (opened, sdk) = SDK.get_or_init(|| (sdk_path.to_path_buf(), open(sdk_path)));
    if opened != sdk_path {
        return Err(format!(
            "the Thermal SDK {} is already loaded in this process",
            opened.display()
        ));
    }
    let sdk = sdk
        .as_ref()
        .map_err(|e| format!("DJI's Thermal SDK {} cannot be used: {e}", opened.display()))?;
    let (w, h, t) = sdk.measure(bytes)?;
    if (w, h) != (width, height) {
        return Err(format!(
            "the SDK's image is {w}x{h}, the raw image {width}x{height}"
        ));
    }
    if let Some(v) = t.iter().find(|v| !SDK_RANGE_C.contains(v)) {
        return Err(format!(
            "the SDK gave {v} deg C, outside its documented -40 to 550 deg C"
        ));
    }
    // Every 7th pixel is plenty for a rank check of a 640x512 image.
    let a: Vec<f64> = raw.iter().step_by(7).map(|&v| f64::from(v)).collect();
    let b: Vec<f64> = t.iter().step_by(7).map(|&v| f64::from(v)).collect();
    match crate::palette::spearman(&a, &b) {
        Some(rho) if rho >= MIN_RANK_CORRELATION => Ok(t),
        Some(rho) => Err(format!(
            "the SDK's temperatures do not rise with the raw counts (rank correlation {rho:.3}, need {MIN_RANK_CORRELATION})"
        )),
        None => Err("the raw image or the SDK's temperatures are constant".into()),
    }
}
