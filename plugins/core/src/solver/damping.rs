//! Levenberg–Marquardt control of the regularizer ε of eq. 4.6 (DESIGN §3, step 4).
//!
//! A step is the minimizer of the linearized merit plus ε²‖y − yₖ‖². Plain Gauss–Newton
//! (ε → 0) overshoots on bilinear constraints far from a solution (equilibrium w·(vᵢ − vⱼ),
//! planarity n·(vⱼ − vᵢ)) and diverges on noisy inputs, so the step is only taken when the merit
//! really decreases; otherwise ε grows and the step is solved again on the same symbolic
//! factorization. The update is Nielsen's (1999): after an accepted step with gain ratio
//! ρ = actual / predicted decrease, ε² ← ε²·max(⅓, 1 − (2ρ − 1)³) (a step that did what the model
//! promised lowers ε quickly, a poor one keeps it); after a rejection ε² ← ν·ε² with ν doubling
//! on consecutive rejections, or ε² times the trial's merit ratio itself after a blow-up (a
//! trial above [`BLOW_UP`] times the start). ε never goes below the user's setting.

/// Accept a trial when its actual merit decrease is at least this fraction of the predicted one.
pub const SUFFICIENT_DECREASE: f64 = 0.1;
/// A trial whose merit is this many times the step's start is a blow-up: the quadratic model
/// is useless that far out, and ε² grows by the ratio itself instead of ν (a first IRLS
/// step of the curvature target lands at 230 × its merit, and doubling took five
/// factorizations to get back to a step the model describes).
pub const BLOW_UP: f64 = 10.0;
/// The most ε² grows by at once after a blow-up.
const MAX_BLOW_UP_GROWTH: f64 = 1e4;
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

    /// After a rejected trial whose merit was `merit_ratio` times the step's start. Returns
    /// the increase of ε² (to add on the matrix diagonal).
    pub fn reject(&mut self, merit_ratio: f64) -> f64 {
        let old = self.eps2;
        // From a tiny user ε the first raises would not change the step at all.
        let floor = 1e-8;
        let growth = if merit_ratio.is_finite() && merit_ratio > BLOW_UP {
            merit_ratio.min(MAX_BLOW_UP_GROWTH).max(self.nu)
        } else {
            self.nu
        };
        self.eps2 = (self.eps2 * growth)
            .max(floor)
            .min(MAX_EPSILON * MAX_EPSILON);
        self.nu = (2.0 * self.nu).min(64.0);
        self.eps2 - old
    }

    /// After a step accepted at half its length, the full one having reached `merit_ratio`
    /// times the start: ε grows as for that rejection, and the next rejection starts the
    /// growth factor afresh (this step was taken).
    pub fn overshot(&mut self, merit_ratio: f64) {
        self.reject(merit_ratio);
        self.nu = 2.0;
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
        let r1 = d.reject(1.0); // ε² × 2
        let r2 = d.reject(1.0); // then × 4
        assert!(close(d.epsilon2(), 8e-6), "{}", d.epsilon2());
        assert!(close(r1, 1e-6) && close(r2, 6e-6), "{r1} {r2}");
        d.accept(1.0); // the model was exact: ε² / 3
        assert!(close(d.epsilon2(), 8e-6 / 3.0));
        for _ in 0..20 {
            d.accept(1.0);
        }
        assert_eq!(d.epsilon2(), 1e-6, "never below the setting");
        // A step that barely decreased the merit (ρ → 0) doubles ε²; ρ = ½ keeps it.
        d.reject(1.0);
        let before = d.epsilon2();
        d.accept(0.0);
        assert!(close(d.epsilon2(), 2.0 * before));
        d.accept(0.5);
        assert!(close(d.epsilon2(), 2.0 * before));
        // From a tiny setting the first raise jumps to a floor that changes the step.
        let mut tiny = Damping::default();
        tiny.set_base(1e-9);
        tiny.reject(1.0);
        assert!(close(tiny.epsilon2(), 1e-8));
        let mut d2 = d.clone();
        d2.set_base(1e-2);
        assert_eq!(d2.epsilon(), 1e-2, "a new setting restarts");
    }

    #[test]
    fn a_blow_up_raises_epsilon_by_the_merit_ratio() {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b;
        let mut d = Damping::default();
        d.set_base(1e-3);
        // 230 × the start (the curvature target's first trial): ε² × 230 at once.
        d.reject(230.0);
        assert!(close(d.epsilon2(), 230e-6), "{}", d.epsilon2());
        // A mild rejection still grows by ν, which kept doubling (2 → 4).
        d.reject(3.0);
        assert!(close(d.epsilon2(), 920e-6), "{}", d.epsilon2());
        // Never less than ν, at most 1e4 at once; an infinite merit is an ordinary rejection.
        let mut e = Damping::default();
        e.set_base(1e-3);
        e.reject(11.0);
        e.reject(11.0);
        e.reject(11.0);
        e.reject(11.0); // ν = 16 by now: ε² × 11 × 11 × 11 × 16
        assert!(
            close(e.epsilon2(), 1e-6 * 11.0 * 11.0 * 11.0 * 16.0),
            "{}",
            e.epsilon2()
        );
        let mut f = Damping::default();
        f.set_base(1e-3);
        f.reject(1e9);
        assert!(close(f.epsilon2(), 1e-2), "{}", f.epsilon2());
        f.reject(f64::INFINITY);
        assert!(close(f.epsilon2(), 4e-2), "{}", f.epsilon2());
    }

    #[test]
    fn epsilon_is_bounded() {
        let mut d = Damping::default();
        d.set_base(1.0);
        for _ in 0..100 {
            d.reject(1.0);
        }
        assert!(d.exhausted());
        assert!(d.epsilon() <= MAX_EPSILON * (1.0 + 1e-12));
    }
}
