//! The Quanser single inverted pendulum (SIP) on the IP02 cart: parameters (Table 3.1),
//! nonlinear equations of motion (3.26, 3.34) with the motor voltage model (3.29) and
//! Coulomb friction (3.17-3.19), and the linearisations (3.35)-(3.36), (3.39).
//!
//! State `[x_c, alpha, xdot_c, alphadot]` (m, rad, m/s, rad/s); `alpha = 0` upright,
//! positive `alpha` accelerates the cart in `+x` (the sign of (3.35)).
//!
//! # Which model each printed number belongs to
//! - (3.36) is the **force-input** model (`u` = F in N) with `Jp = 7.88e-3 kg m²`
//!   (Quanser's `Mp Lp²/12` for the 0.6413 m pendulum, not the `Mp lp²/3` of (3.31)),
//!   `B_eq = 5.4 N s/m` and `B_p = 0.0024 N m s/rad` (Quanser's IP02 values; Table 3.1's
//!   "0.4 Mills/rad" is garbled). These reproduce every entry of (3.36) to its last digit.
//! - (3.39) is the **voltage-input** model (motor model (3.29) folded in: the back-EMF adds
//!   `Kg² Kt Km/(Rm rm²)` to `B_eq`, the input gain is `Kg Kt/(Rm rm)`), with
//!   `Kt = Km = 7.68e-3` (Quanser's IP02 manual) rather than Table 3.1's 7.67e-3: its
//!   `B = [1.530, 3.526]` needs 7.68e-3 (7.67e-3 gives 1.528, 3.521).
//! - The printed `K` is the negative of the LQR gain of that voltage model (the thesis
//!   writes the closed loop as `A + B K`), see the crate's REPRODUCTION.md.

use nalgebra::DMatrix;

/// Standard gravity \[m/s²\].
pub const GRAVITY_M_S2: f64 = 9.81;

/// Which physical quantity the linear model takes as its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InputModel {
    /// Motor driving force `F` \[N\] (the model printed as (3.36)).
    Force,
    /// Motor terminal voltage `u` \[V\], back-EMF included (the model of (3.39)).
    Voltage,
}

/// How the cart-track friction enters the nonlinear model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionModel {
    /// No friction beyond the viscous `B_eq`.
    None,
    /// Coulomb friction `mu (Mc + Mp) g sgn(xdot)` with sticking, as defined in (3.17)-(3.18).
    Coulomb,
    /// The term exactly as typeset in (3.19)/(3.26): `mu (Mc + Mp) g xdot`, i.e. extra viscous damping.
    ViscousAsPrinted,
}

/// Physical parameters of the SIP (Table 3.1 with the corrections documented in the
/// module docs). All SI units.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SipParams {
    /// Motor armature resistance `R_m` \[Ω\]. Default 2.6.
    pub rm_ohm: f64,
    /// Motor torque constant `K_t` \[N m/A\]. Default 7.68e-3 (see module docs).
    pub kt_nm_per_a: f64,
    /// Motor back-EMF constant `K_m` \[V s/rad\]. Default 7.68e-3.
    pub km_v_s_per_rad: f64,
    /// Motor efficiency `eta_m`. Default 1.
    pub eta_m: f64,
    /// Rotor moment of inertia `J_m` \[kg m²\]. Default 3.9e-7.
    pub jm_kg_m2: f64,
    /// Gearbox ratio `K_g`. Default 3.71.
    pub kg: f64,
    /// Gearbox efficiency `eta_g`. Default 1.
    pub eta_g: f64,
    /// Motor pinion radius `r_m` \[m\]. Default 6.35e-3.
    pub r_pinion_m: f64,
    /// Equivalent viscous damping at the cart `B_eq` \[N s/m\]. Default 5.4.
    pub beq_n_s_per_m: f64,
    /// Viscous damping at the pendulum pivot `B_p` \[N m s/rad\]. Default 0.0024.
    pub bp_n_m_s_per_rad: f64,
    /// Pivot to centre of mass `l_p` \[m\]. Default 0.3302.
    pub lp_m: f64,
    /// Pendulum moment of inertia about its centre of mass `J_p` \[kg m²\]. Default 7.88e-3.
    pub jp_kg_m2: f64,
    /// Pendulum mass `M_p` \[kg\]. Default 0.23.
    pub mp_kg: f64,
    /// Cart mass `M_c` \[kg\]. Default 0.94.
    pub mc_kg: f64,
    /// Coulomb friction coefficient `mu`. Default 1.45 (the thesis' fitted value).
    pub mu: f64,
    /// Gravity \[m/s²\]. Default 9.81.
    pub g_m_s2: f64,
}

impl Default for SipParams {
    fn default() -> Self {
        Self {
            rm_ohm: 2.6,
            kt_nm_per_a: 7.68e-3,
            km_v_s_per_rad: 7.68e-3,
            eta_m: 1.0,
            jm_kg_m2: 3.9e-7,
            kg: 3.71,
            eta_g: 1.0,
            r_pinion_m: 6.35e-3,
            beq_n_s_per_m: 5.4,
            bp_n_m_s_per_rad: 0.0024,
            lp_m: 0.3302,
            jp_kg_m2: 7.88e-3,
            mp_kg: 0.23,
            mc_kg: 0.94,
            mu: 1.45,
            g_m_s2: GRAVITY_M_S2,
        }
    }
}

impl SipParams {
    /// Table 3.1 exactly as printed (`K_t = K_m = 7.67e-3`), with the damping values that
    /// reproduce (3.36).
    pub fn table_3_1() -> Self {
        Self {
            kt_nm_per_a: 7.67e-3,
            km_v_s_per_rad: 7.67e-3,
            ..Self::default()
        }
    }

    /// Cart mass plus the reflected rotor inertia `M_c + eta_g K_g² J_m / r_m²` \[kg\].
    pub fn cart_equivalent_mass_kg(&self) -> f64 {
        self.mc_kg
            + self.eta_g * self.kg * self.kg * self.jm_kg_m2 / (self.r_pinion_m * self.r_pinion_m)
    }

    /// Force per volt `eta_g eta_m K_g K_t / (R_m r_m)` \[N/V\] of (3.29).
    pub fn force_per_volt(&self) -> f64 {
        self.eta_g * self.eta_m * self.kg * self.kt_nm_per_a / (self.rm_ohm * self.r_pinion_m)
    }

    /// Back-EMF damping `eta_g eta_m K_g² K_t K_m / (R_m r_m²)` \[N s/m\] of (3.29).
    pub fn back_emf_damping_n_s_per_m(&self) -> f64 {
        self.eta_g * self.eta_m * self.kg * self.kg * self.kt_nm_per_a * self.km_v_s_per_rad
            / (self.rm_ohm * self.r_pinion_m * self.r_pinion_m)
    }

    /// Coulomb friction force magnitude `mu (M_c + M_p) g` \[N\] of (3.17)-(3.18).
    pub fn coulomb_force_n(&self) -> f64 {
        self.mu * (self.mc_kg + self.mp_kg) * self.g_m_s2
    }

    /// The linearisation about the upright equilibrium, (3.35), friction-free:
    /// `(A, B)` with `B` per newton ([`InputModel::Force`]) or per volt
    /// ([`InputModel::Voltage`]).
    pub fn linearise(&self, input: InputModel) -> (DMatrix<f64>, DMatrix<f64>) {
        let mp = self.mp_kg;
        let lp = self.lp_m;
        let jeq = self.cart_equivalent_mass_kg();
        let mt = jeq + mp;
        let jt = self.jp_kg_m2 + mp * lp * lp;
        let q = mt * self.jp_kg_m2 + jeq * mp * lp * lp;
        let g = self.g_m_s2;
        let bp = self.bp_n_m_s_per_rad;
        let (beq, gain) = match input {
            InputModel::Force => (self.beq_n_s_per_m, 1.0),
            InputModel::Voltage => (
                self.beq_n_s_per_m + self.back_emf_damping_n_s_per_m(),
                self.force_per_volt(),
            ),
        };
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(4, 4, &[
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
            0.0, (mp * lp).powi(2) * g / q, -beq * jt / q, -mp * lp * bp / q,
            0.0, mt * mp * g * lp / q, -mp * lp * beq / q, -mt * bp / q,
        ]);
        let b = DMatrix::from_row_slice(4, 1, &[0.0, 0.0, gain * jt / q, gain * mp * lp / q]);
        (a, b)
    }

    /// Nonlinear state derivative (3.26), (3.34), (3.29) for the terminal voltage
    /// `voltage_v` and an extra horizontal force `friction_n` opposing `+x` on the cart.
    /// Returns `[xdot, alphadot, xddot, alphaddot]`.
    pub fn derivative(&self, state: &[f64; 4], voltage_v: f64, friction_n: f64) -> [f64; 4] {
        let [_, alpha, xd, ad] = *state;
        let (s, c) = alpha.sin_cos();
        let mp_lp = self.mp_kg * self.lp_m;
        let m11 = self.cart_equivalent_mass_kg() + self.mp_kg;
        let m12 = -mp_lp * c;
        let m22 = self.jp_kg_m2 + mp_lp * self.lp_m;
        let force = self.force_per_volt() * voltage_v - self.back_emf_damping_n_s_per_m() * xd;
        let r1 = force - self.beq_n_s_per_m * xd - mp_lp * ad * ad * s - friction_n;
        let r2 = mp_lp * self.g_m_s2 * s - self.bp_n_m_s_per_rad * ad;
        let det = m11 * m22 - m12 * m12;
        let xdd = (m22 * r1 - m12 * r2) / det;
        let add = (m11 * r2 - m12 * r1) / det;
        [xd, ad, xdd, add]
    }

    /// `(M⁻¹)₁₁`: the cart's velocity change per unit horizontal impulse at angle `alpha`
    /// (used to resolve Coulomb sticking exactly).
    pub fn cart_compliance_per_kg(&self, alpha: f64) -> f64 {
        let mp_lp = self.mp_kg * self.lp_m;
        let m11 = self.cart_equivalent_mass_kg() + self.mp_kg;
        let m12 = -mp_lp * alpha.cos();
        let m22 = self.jp_kg_m2 + mp_lp * self.lp_m;
        m22 / (m11 * m22 - m12 * m12)
    }

    /// `(M⁻¹)₂₁`: the pendulum's angular-velocity change per unit horizontal cart impulse.
    pub fn pendulum_coupling_per_kg_m(&self, alpha: f64) -> f64 {
        let mp_lp = self.mp_kg * self.lp_m;
        let m11 = self.cart_equivalent_mass_kg() + self.mp_kg;
        let m12 = -mp_lp * alpha.cos();
        let m22 = self.jp_kg_m2 + mp_lp * self.lp_m;
        -m12 / (m11 * m22 - m12 * m12)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn force_model_reproduces_3_36() {
        let (a, b) = SipParams::table_3_1().linearise(InputModel::Force);
        // (3.36), printed to 3 decimals.
        let printed_a = [[0.0, 1.522, -4.787, -0.005], [0.0, 26.110, -11.029, -0.084]];
        for (i, row) in printed_a.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert_abs_diff_eq!(a[(2 + i, j)], *v, epsilon = 5e-3);
            }
        }
        assert_abs_diff_eq!(b[(2, 0)], 0.886, epsilon = 5e-4);
        assert_abs_diff_eq!(b[(3, 0)], 2.043, epsilon = 5e-4);
    }

    #[test]
    fn open_loop_unstable_pole_4_90() -> Result<(), crate::Error> {
        let (a, _) = SipParams::default().linearise(InputModel::Force);
        let poles = crate::lqr::eigenvalues(&a)?;
        let max_re = poles.iter().map(|p| p.re).fold(f64::MIN, f64::max);
        assert_abs_diff_eq!(max_re, 4.90, epsilon = 5e-3);
        Ok(())
    }

    #[test]
    fn nonlinear_model_linearises_to_voltage_model() {
        let p = SipParams::default();
        let (a, b) = p.linearise(InputModel::Voltage);
        let eps = 1e-6;
        for j in 0..4 {
            let mut xp = [0.0; 4];
            let mut xm = [0.0; 4];
            xp[j] = eps;
            xm[j] = -eps;
            let fp = p.derivative(&xp, 0.0, 0.0);
            let fm = p.derivative(&xm, 0.0, 0.0);
            for i in 0..4 {
                assert_abs_diff_eq!((fp[i] - fm[i]) / (2.0 * eps), a[(i, j)], epsilon = 1e-6);
            }
        }
        let fu = p.derivative(&[0.0; 4], 1.0, 0.0);
        for i in 0..4 {
            assert_abs_diff_eq!(fu[i], b[(i, 0)], epsilon = 1e-9);
        }
    }
}
