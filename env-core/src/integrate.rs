//! Fixed-step integrators over flat `f64` state vectors.

/// Classic fourth-order Runge–Kutta, with its stage buffers kept between
/// steps so that stepping never allocates.
#[derive(Debug, Clone, Default)]
pub struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    stage: Vec<f64>,
}

/// `out = y + h k`, element-wise.
fn offset(out: &mut [f64], y: &[f64], h: f64, k: &[f64]) {
    for ((o, y), k) in out.iter_mut().zip(y).zip(k) {
        *o = y + h * k;
    }
}

impl Rk4 {
    /// Advances `y` from `t` by `h` (s) for y' = f(t, y), where
    /// `f(t, y, dy)` writes the derivative into `dy`. RK4 (the paper's
    /// scheme): y += h/6 (k1 + 2 k2 + 2 k3 + k4).
    pub fn step<F>(&mut self, mut f: F, t: f64, y: &mut [f64], h: f64)
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        let n = y.len();
        for buf in [
            &mut self.k1,
            &mut self.k2,
            &mut self.k3,
            &mut self.k4,
            &mut self.stage,
        ] {
            buf.resize(n, 0.0);
        }
        f(t, y, &mut self.k1);
        offset(&mut self.stage, y, 0.5 * h, &self.k1);
        f(t + 0.5 * h, &self.stage, &mut self.k2);
        offset(&mut self.stage, y, 0.5 * h, &self.k2);
        f(t + 0.5 * h, &self.stage, &mut self.k3);
        offset(&mut self.stage, y, h, &self.k3);
        f(t + h, &self.stage, &mut self.k4);
        for (i, y) in y.iter_mut().enumerate() {
            *y += h / 6.0 * (self.k1[i] + 2.0 * self.k2[i] + 2.0 * self.k3[i] + self.k4[i]);
        }
    }
}
