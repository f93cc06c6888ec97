//! Levenberg–Marquardt control of the regularizer ε of eq. 4.6 (DESIGN §3, step 4).
//!
//! A step is the minimizer of the linearized merit plus ε²‖y − yₖ‖². Plain Gauss–Newton
//! (ε → 0) overshoots on bilinear constraints far from a solution (equilibrium w·(vᵢ − vⱼ),
//! planarity n·(vⱼ − vᵢ)) and diverges on noisy inputs, so the step is only taken when the merit
//! really decreases; otherwise ε grows and the step is solved again on the same symbolic
//! factorization. The update is Nielsen's (1999): after an accepted step with gain ratio
//! ρ = actual / predicted decrease, ε² ← ε²·max(⅓, 1 − (2ρ − 1)³) (a step that did what the model
//! promised lowers ε quickly, a poor one keeps it); after a rejection ε² ← ν·ε² with ν doubling
//! on consecutive rejections. ε never goes below the user's setting.

/// Accept a trial when its actual merit decrease is at least this fraction of the predicted one.
pub const SUFFICIENT_DECREASE: f64 = 0.1;
/// ε at which a step that still does not decrease the merit means "no more improvement".
pub const MAX_EPSILON: f64 = 1e6;

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Damping {
    eps2: f64,
    base2: f64,
    nu: f64,
}

impl Default for Damping {
    fn default() -> Self {
        Self {
            eps2: f64::NAN,
            base2: f64::NAN,
            nu: 2.0,
        }
    }
}

impl Damping {
    /// Follows the user's ε: a new setting restarts the control from it.
    pub fn set_base(&mut self, epsilon: f64) {
        let base2 = epsilon * epsilon;
        if base2 != self.base2 {
            self.base2 = base2;
            self.eps2 = base2;
            self.nu = 2.0;
        }
    }

    pub fn epsilon(&self) -> f64 {
        self.eps2.sqrt()
    }

    pub fn epsilon2(&self) -> f64 {
        self.eps2
    }

    /// Whether ε has grown as far as it may.
    pub fn exhausted(&self) -> bool {
        self.eps2 >= MAX_EPSILON * MAX_EPSILON
    }

    /// After an accepted step with gain ratio `rho`.
    pub fn accept(&mut self, rho: f64) {
        let rho = if rho.is_finite() { rho } else { 1.0 };
        let factor = (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
        self.eps2 = (self.eps2 * factor).max(self.base2);
        self.nu = 2.0;
    }

    /// After a rejected trial. Returns the increase of ε² (to add on the matrix diagonal).
    pub fn reject(&mut self) -> f64 {
        let old = self.eps2;
        // From a tiny user ε the first raises would not change the step at all.
        let floor = 1e-8;
        self.eps2 = (self.eps2 * self.nu)
            .max(floor)
            .min(MAX_EPSILON * MAX_EPSILON);
        self.nu = (2.0 * self.nu).min(64.0);
        self.eps2 - old
    }

    /// After a step `ratio` (> 1) times longer than the trust radius: ε² grows by that ratio
    /// (where ε dominates, the step shrinks like 1/ε²), at least doubling, without touching
    /// the growth factor of merit rejections (a long step says nothing about the model).
    /// Returns the increase of ε².
    pub fn shorten(&mut self, ratio: f64) -> f64 {
        let old = self.eps2;
        let ratio = if ratio.is_finite() {
            ratio.max(2.0)
        } else {
            1e3
        };
        self.eps2 = (self.eps2 * ratio).clamp(1e-8, MAX_EPSILON * MAX_EPSILON);
        self.eps2 - old
    }

    /// After a factorization that was not positive definite. Returns the increase of ε².
    pub fn raise_for_indefinite(&mut self) -> f64 {
        let old = self.eps2;
        self.eps2 = (self.eps2 * 100.0).max(1e-12);
        self.eps2 - old
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn good_steps_lower_epsilon_to_the_setting_and_rejections_raise_it_faster_and_faster() {
        let mut d = Damping::default();
        d.set_base(1e-3);
        assert_eq!(d.epsilon(), 1e-3);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b;
        let r1 = d.reject(); // ε² × 2
        let r2 = d.reject(); // then × 4
        assert!(close(d.epsilon2(), 8e-6), "{}", d.epsilon2());
        assert!(close(r1, 1e-6) && close(r2, 6e-6), "{r1} {r2}");
        d.accept(1.0); // the model was exact: ε² / 3
        assert!(close(d.epsilon2(), 8e-6 / 3.0));
        for _ in 0..20 {
            d.accept(1.0);
        }
        assert_eq!(d.epsilon2(), 1e-6, "never below the setting");
        // A step that barely decreased the merit (ρ → 0) doubles ε²; ρ = ½ keeps it.
        d.reject();
        let before = d.epsilon2();
        d.accept(0.0);
        assert!(close(d.epsilon2(), 2.0 * before));
        d.accept(0.5);
        assert!(close(d.epsilon2(), 2.0 * before));
        // From a tiny setting the first raise jumps to a floor that changes the step.
        let mut tiny = Damping::default();
        tiny.set_base(1e-9);
        tiny.reject();
        assert!(close(tiny.epsilon2(), 1e-8));
        let mut d2 = d.clone();
        d2.set_base(1e-2);
        assert_eq!(d2.epsilon(), 1e-2, "a new setting restarts");
    }

    #[test]
    fn epsilon_is_bounded() {
        let mut d = Damping::default();
        d.set_base(1.0);
        for _ in 0..100 {
            d.reject();
        }
        assert!(d.exhausted());
        assert!(d.epsilon() <= MAX_EPSILON * (1.0 + 1e-12));
    }
}
