//! The mini Segway (MS) of chapter 4: parameters (Table 4.1), nonlinear equations of
//! motion (4.25), the linearisation (4.30)-(4.31), the printed model (4.32), and the
//! inner LQR_c / outer SPSHI-DLQR design of section 4.5.
//!
//! State `[x, xdot, theta, thetadot, phi, phidot]` (m, m/s, rad, rad/s, rad, rad/s);
//! inputs `[u_L, u_R]` \[V\].
//!
//! # Which model the printed numbers belong to
//! The printed (4.32) is **not** (4.31) evaluated at Table 4.1 (see REPRODUCTION.md):
//! its `A22/B2 = −2.8158` equals `−2 (K_e + K_f R_m / K_τ) / r`, so the motor-shaft
//! friction `K_f` *is* in its damping although the text sets it to 0; with it, its
//! velocity and input columns are 1-2.3 % off and its pitch column 5-10 % (slightly
//! different masses/inertias), and its yaw row
//! matches neither (B6 = 19.39 vs 88.32 from Table 4.1). [`SegwayModel`] selects
//! which linear model the controllers are designed on; the nonlinear simulation always
//! uses Table 4.1 with `K_f`.

use nalgebra::DMatrix;

use crate::sim::pendulum::GRAVITY_M_S2;

/// Which linear model the controllers are designed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SegwayModel {
    /// The matrices printed as (4.32).
    Printed,
    /// (4.31) from Table 4.1 with `K_f` in the damping (consistent with the simulation).
    Table41,
    /// (4.31) from Table 4.1 exactly as the text states it (`K_f = 0`).
    Table41NoShaftFriction,
}

/// Physical parameters of the mini Segway (Table 4.1), SI units.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SegwayParams {
    /// Motor back-EMF constant `K_e` \[V s/rad\]. Default 0.027.
    pub ke_v_s_per_rad: f64,
    /// Motor torque constant `K_τ` \[N m/A\]. Default 0.23.
    pub km_nm_per_a: f64,
    /// Motor resistance `R_m` \[Ω\]. Default 4.8.
    pub rm_ohm: f64,
    /// Motor shaft viscous friction `K_f` \[N m s/rad\]. Default 0.001.
    pub kf_nm_s_per_rad: f64,
    /// Wheel moment of inertia `I_w` \[kg m²\]. Default 4.09e-5.
    pub iw_kg_m2: f64,
    /// Body pitch moment of inertia `I_p` \[kg m²\]. Default 0.0012.
    pub ip_kg_m2: f64,
    /// Axle to body centre of mass `l` \[m\]. Default 0.02.
    pub l_m: f64,
    /// Wheel mass `m_w` \[kg\]. Default 0.0492.
    pub mw_kg: f64,
    /// Body mass `m_p` \[kg\]. Default 0.7197.
    pub mp_kg: f64,
    /// Wheel radius `r` \[m\]. Default 0.034.
    pub r_m: f64,
    /// Half track width `h` \[m\]. Default 0.086.
    pub h_m: f64,
    /// Coulomb friction torque per wheel \[N m\] (gearbox/tyre), regularised with
    /// [`COULOMB_SMOOTHING_M_S`]. Default 0.01.
    pub coulomb_nm: f64,
    /// Gravity \[m/s²\]. Default 9.81.
    pub g_m_s2: f64,
}

/// Wheel-rim speed over which the Coulomb torque ramps up (`tanh(v / v0)`) \[m/s\]; keeps
/// the 1 kHz RK4 integration non-stiff.
pub const COULOMB_SMOOTHING_M_S: f64 = 0.005;

impl Default for SegwayParams {
    fn default() -> Self {
        Self {
            ke_v_s_per_rad: 0.027,
            km_nm_per_a: 0.23,
            rm_ohm: 4.8,
            kf_nm_s_per_rad: 0.001,
            iw_kg_m2: 4.09e-5,
            ip_kg_m2: 0.0012,
            l_m: 0.02,
            mw_kg: 0.0492,
            mp_kg: 0.7197,
            r_m: 0.034,
            h_m: 0.086,
            coulomb_nm: 0.01,
            g_m_s2: GRAVITY_M_S2,
        }
    }
}

/// The printed (4.32) `A`.
#[rustfmt::skip]
pub const PRINTED_A: [[f64; 6]; 6] = [
    [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, -6.8776, -1.6517, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
    [0.0, 156.8512, 107.3635, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, -26.4502],
];
/// The printed (4.32) `B`.
#[rustfmt::skip]
pub const PRINTED_B: [[f64; 2]; 6] = [
    [0.0, 0.0],
    [2.4425, 2.4425],
    [0.0, 0.0],
    [-55.7028, -55.7028],
    [0.0, 0.0],
    [19.3887, -19.3887],
];

impl SegwayParams {
    /// `a = m_p + 2 m_w + 2 I_w / r²` of (4.28).
    pub fn a_coef(&self) -> f64 {
        self.mp_kg + 2.0 * self.mw_kg + 2.0 * self.iw_kg_m2 / (self.r_m * self.r_m)
    }

    /// `b = I_p + m_p l²` of (4.28).
    pub fn b_coef(&self) -> f64 {
        self.ip_kg_m2 + self.mp_kg * self.l_m * self.l_m
    }

    /// `c = I_pz + 2 I_w h² / r² + 2 m_w h²` of (4.28) with `I_pz` of (4.22) at pitch `theta`.
    pub fn c_coef(&self, theta: f64) -> f64 {
        let s = theta.sin();
        let ipz = 4.0 * self.mp_kg * self.l_m * self.l_m * s * s / 3.0
            + 2.0 * self.iw_kg_m2
            + 2.0 * self.mw_kg * self.l_m * self.l_m;
        ipz + 2.0 * self.iw_kg_m2 * self.h_m * self.h_m / (self.r_m * self.r_m)
            + 2.0 * self.mw_kg * self.h_m * self.h_m
    }

    /// Motor damping `K_τ K_e / R_m + K_f` \[N m s/rad\] (with or without `K_f`).
    fn damping(&self, with_kf: bool) -> f64 {
        self.km_nm_per_a * self.ke_v_s_per_rad / self.rm_ohm
            + if with_kf { self.kf_nm_s_per_rad } else { 0.0 }
    }

    /// The linear model `(A, B)` selected by `model`.
    pub fn linearise(&self, model: SegwayModel) -> (DMatrix<f64>, DMatrix<f64>) {
        let with_kf = match model {
            SegwayModel::Printed => {
                let a = DMatrix::from_fn(6, 6, |i, j| PRINTED_A[i][j]);
                let b = DMatrix::from_fn(6, 2, |i, j| PRINTED_B[i][j]);
                return (a, b);
            }
            SegwayModel::Table41 => true,
            SegwayModel::Table41NoShaftFriction => false,
        };
        let (a, b, c) = (self.a_coef(), self.b_coef(), self.c_coef(0.0));
        let (mp, l, r, g, h) = (self.mp_kg, self.l_m, self.r_m, self.g_m_s2, self.h_m);
        let k = self.km_nm_per_a / self.rm_ohm;
        let dmp = self.damping(with_kf);
        let d = a * b - mp * mp * l * l;
        let mut am = DMatrix::zeros(6, 6);
        am[(0, 1)] = 1.0;
        am[(2, 3)] = 1.0;
        am[(4, 5)] = 1.0;
        am[(1, 1)] = -2.0 * dmp * (mp * l * r + b) / (r * r * d);
        am[(1, 2)] = -mp * mp * l * l * g / d;
        am[(3, 1)] = 2.0 * dmp * (r * a + mp * l) / (r * r * d);
        am[(3, 2)] = mp * g * l * a / d;
        am[(5, 5)] = -2.0 * dmp * h * h / (r * r * c);
        let b2 = k * (b + mp * l * r) / (r * d);
        let b4 = -k * (mp * l + a * r) / (r * d);
        let b6 = k * h / (r * c);
        let bm = DMatrix::from_row_slice(
            6,
            2,
            &[0.0, 0.0, b2, b2, 0.0, 0.0, b4, b4, 0.0, 0.0, b6, -b6],
        );
        (am, bm)
    }

    /// Nonlinear state derivative (4.25) with `K_f` and the per-wheel Coulomb torque.
    pub fn derivative(&self, s: &[f64; 6], u: [f64; 2]) -> [f64; 6] {
        let [_, xd, th, thd, _, phd] = *s;
        let (sn, cs) = th.sin_cos();
        let (mp, l, r, h) = (self.mp_kg, self.l_m, self.r_m, self.h_m);
        let k = self.km_nm_per_a / self.rm_ohm;
        let dmp = self.damping(true);
        let wheel_speed = [(xd + h * phd) / r, (xd - h * phd) / r];
        let torque: [f64; 2] = std::array::from_fn(|i| {
            k * u[i]
                - dmp * wheel_speed[i]
                - self.coulomb_nm * (wheel_speed[i] * r / COULOMB_SMOOTHING_M_S).tanh()
        });
        let t_sum = torque[0] + torque[1];
        let t_diff = torque[0] - torque[1];
        // [a, mp l cos; mp l cos, b] [xdd; thdd] = [T/r + mp l thd² sin; mp g l sin - T]
        let (a, b) = (self.a_coef(), self.b_coef());
        let m12 = mp * l * cs;
        let r1 = t_sum / r + mp * l * thd * thd * sn;
        let r2 = mp * self.g_m_s2 * l * sn - t_sum;
        let det = a * b - m12 * m12;
        let xdd = (b * r1 - m12 * r2) / det;
        let thdd = (a * r2 - m12 * r1) / det;
        let phdd = t_diff * h / (r * self.c_coef(th));
        [xd, xdd, thd, thdd, phd, phdd]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn nonlinear_model_linearises_to_table41_model() {
        let p = SegwayParams {
            coulomb_nm: 0.0,
            ..SegwayParams::default()
        };
        let (a, b) = p.linearise(SegwayModel::Table41);
        let eps = 1e-6;
        for j in 0..6 {
            let mut xp = [0.0; 6];
            let mut xm = [0.0; 6];
            xp[j] = eps;
            xm[j] = -eps;
            let (fp, fm) = (p.derivative(&xp, [0.0; 2]), p.derivative(&xm, [0.0; 2]));
            for i in 0..6 {
                assert_abs_diff_eq!((fp[i] - fm[i]) / (2.0 * eps), a[(i, j)], epsilon = 1e-5);
            }
        }
        for k in 0..2 {
            let mut u = [0.0; 2];
            u[k] = 1.0;
            let f = p.derivative(&[0.0; 6], u);
            for i in 0..6 {
                assert_abs_diff_eq!(f[i], b[(i, k)], epsilon = 1e-9);
            }
        }
    }

    #[test]
    fn printed_damping_includes_shaft_friction() {
        // A22 / B2 = -2 (Ke + Kf Rm / Ktau) / r reproduces the printed ratio to 1e-4.
        let p = SegwayParams::default();
        let ratio =
            -2.0 * (p.ke_v_s_per_rad + p.kf_nm_s_per_rad * p.rm_ohm / p.km_nm_per_a) / p.r_m;
        assert_abs_diff_eq!(PRINTED_A[1][1] / PRINTED_B[1][0], ratio, epsilon = 1e-3);
        let (a, b) = p.linearise(SegwayModel::Table41);
        assert_abs_diff_eq!(a[(1, 1)] / b[(1, 0)], ratio, epsilon = 1e-9);
    }

    #[test]
    fn printed_model_unstable_pole_9_5715() -> Result<(), crate::Error> {
        let (a, _) = SegwayParams::default().linearise(SegwayModel::Printed);
        let poles = crate::lqr::eigenvalues(&a)?;
        let max_re = poles.iter().map(|p| p.re).fold(f64::MIN, f64::max);
        assert_abs_diff_eq!(max_re, 9.5715, epsilon = 1e-3);
        Ok(())
    }

    #[test]
    fn only_the_printed_model_reproduces_the_printed_inner_gain() -> Result<(), crate::Error> {
        use nalgebra::DVector;
        // (4.35) row 1 with Qci = diag(100, 0.1, 300, 0.1, 10, 0.01), R = I: the LQR on
        // the printed (4.32) gives it; the models built from Table 4.1 do not (REPRODUCTION.md,
        // "Which model each printed number belongs to").
        let printed = [-7.07, -9.49, -14.64, -0.91, 2.24, 0.08];
        let q =
            DMatrix::from_diagonal(&DVector::from_vec(vec![100.0, 0.1, 300.0, 0.1, 10.0, 0.01]));
        let worst = |m: SegwayModel| -> Result<f64, crate::Error> {
            let (a, b) = SegwayParams::default().linearise(m);
            let sol = crate::lqr::lqr(&a, &b, &q, &DMatrix::identity(2, 2))?;
            Ok(printed
                .iter()
                .enumerate()
                .map(|(j, v)| (sol.gain[(0, j)] - v).abs())
                .fold(0.0, f64::max))
        };
        assert!(worst(SegwayModel::Printed)? < 6e-3);
        for m in [SegwayModel::Table41, SegwayModel::Table41NoShaftFriction] {
            let w = worst(m)?;
            assert!(w > 0.1, "{m:?} reproduces (4.35) to {w}");
        }
        Ok(())
    }
}
