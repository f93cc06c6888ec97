//! Rows that are polynomials of degree ≤ 2 in the unknowns, written term by term: the
//! constraint sets of thesis §5.6.1 are all of this form (their auxiliary variables exist to
//! keep them so), and one evaluator gives every set its value and Jacobian.

/// φ(x) = c + Σ aₖ x_k + Σ bₖ x_i x_j.
#[derive(Debug, Default, Clone)]
pub struct Poly {
    c: f64,
    lin: Vec<(f64, usize)>,
    quad: Vec<(f64, usize, usize)>,
}

impl Poly {
    pub fn new() -> Self {
        Self::default()
    }

    /// + c
    pub fn k(mut self, c: f64) -> Self {
        self.c += c;
        self
    }

    /// + a·x_i
    pub fn l(mut self, a: f64, i: usize) -> Self {
        self.lin.push((a, i));
        self
    }

    /// + a·x_i·x_j
    pub fn q(mut self, a: f64, i: usize, j: usize) -> Self {
        self.quad.push((a, i, j));
        self
    }

    /// (Jacobian entries, value) of `scale`·φ at `x`.
    pub fn eval(&self, x: &[f64], scale: f64) -> (Vec<(usize, f64)>, f64) {
        let mut value = self.c;
        let mut entries = Vec::with_capacity(self.lin.len() + 2 * self.quad.len());
        for &(a, i) in &self.lin {
            value += a * x[i];
            entries.push((i, scale * a));
        }
        for &(a, i, j) in &self.quad {
            value += a * x[i] * x[j];
            entries.push((i, scale * a * x[j]));
            entries.push((j, scale * a * x[i]));
        }
        (entries, scale * value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_and_gradient_of_a_quadratic() {
        // φ = 1 + 2x₀ − x₀x₁ + 3x₁² at (2, −1): 1 + 4 + 2 + 3 = 10; ∇ = (2 + 1, −2 − 6).
        let p = Poly::new().k(1.0).l(2.0, 0).q(-1.0, 0, 1).q(3.0, 1, 1);
        let (e, v) = p.eval(&[2.0, -1.0], 1.0);
        assert_eq!(v, 10.0);
        let g = |c: usize| e.iter().filter(|t| t.0 == c).map(|t| t.1).sum::<f64>();
        assert_eq!((g(0), g(1)), (3.0, -8.0));
        let (e, v) = p.eval(&[2.0, -1.0], 0.5);
        assert_eq!(v, 5.0);
        assert_eq!(
            e.iter().filter(|t| t.0 == 1).map(|t| t.1).sum::<f64>(),
            -4.0
        );
    }
}
