//! Seeded lattice value noise, the texture source of the scene.
//!
//! Hand-written (a few lines) rather than a noise crate: the scene needs only
//! smooth 2-D value noise that is a pure function of `(seed, x, y)`, so that
//! any point of the canopy plane can be evaluated independently (in parallel,
//! and again by the truth function) with identical results.

/// SplitMix64 finaliser: a good 64-bit mix for hashing lattice coordinates.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of `(seed, a, b)` mapped to `[0, 1)`.
pub(crate) fn hash01(seed: u64, a: i64, b: i64) -> f64 {
    let h = mix64(seed ^ mix64((a as u64).wrapping_mul(0x6A09_E667_F3BC_C909) ^ mix64(b as u64)));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

/// Smooth value noise in `[-1, 1]` with lattice cell `cell_x` by `cell_y` (same units as x, y).
pub(crate) fn value(seed: u64, x: f64, y: f64, cell_x: f64, cell_y: f64) -> f64 {
    let gx = x / cell_x;
    let gy = y / cell_y;
    let ix = gx.floor();
    let iy = gy.floor();
    let fx = smooth(gx - ix);
    let fy = smooth(gy - iy);
    let (ix, iy) = (ix as i64, iy as i64);
    let v00 = hash01(seed, ix, iy);
    let v10 = hash01(seed, ix + 1, iy);
    let v01 = hash01(seed, ix, iy + 1);
    let v11 = hash01(seed, ix + 1, iy + 1);
    let a = v00 + (v10 - v00) * fx;
    let b = v01 + (v11 - v01) * fx;
    2.0 * (a + (b - a) * fy) - 1.0
}

/// Fractal sum of `octaves` value-noise layers (each half the cell, half the
/// weight), normalised to stay in `[-1, 1]`.
pub(crate) fn fbm(seed: u64, x: f64, y: f64, cell: f64, octaves: u32) -> f64 {
    let mut sum = 0.0;
    let mut norm = 0.0;
    let mut amp = 1.0;
    let mut c = cell;
    for o in 0..octaves {
        sum += amp * value(mix64(seed.wrapping_add(u64::from(o))), x, y, c, c);
        norm += amp;
        amp *= 0.5;
        c *= 0.5;
    }
    sum / norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_noise_is_bounded_continuous_and_seeded() {
        let mut prev = value(7, 0.0, 0.3, 0.5, 0.5);
        for i in 1..2000 {
            let x = i as f64 * 0.001;
            let v = value(7, x, 0.3, 0.5, 0.5);
            assert!((-1.0..=1.0).contains(&v));
            // Lipschitz bound of smoothstep interpolation: |dv/dx| <= 2 * 1.5 / cell.
            assert!((v - prev).abs() <= 6.0 * 0.001 + 1e-12, "jump at {x}");
            prev = v;
        }
        assert_eq!(
            value(7, 1.23, 4.56, 0.5, 0.5),
            value(7, 1.23, 4.56, 0.5, 0.5)
        );
        assert_ne!(
            value(7, 1.23, 4.56, 0.5, 0.5),
            value(8, 1.23, 4.56, 0.5, 0.5)
        );
    }

    #[test]
    fn fbm_is_bounded() {
        for i in 0..1000 {
            let v = fbm(3, i as f64 * 0.37, i as f64 * 0.11, 1.0, 4);
            assert!((-1.0..=1.0).contains(&v));
        }
    }
}
