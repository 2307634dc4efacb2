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

impl Rk4 {
    /// Advances `y` from `t` by `h` (s) for y' = f(t, y), where
    /// `f(t, y, dy)` writes the derivative into `dy`. RK4 (the paper's
    /// scheme): y += h/6 (k1 + 2 k2 + 2 k3 + k4).
    pub fn step<F>(&mut self, mut f: F, t: f64, y: &mut [f64], h: f64)
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        let n = y.len();
        for buf in [&mut self.k1, &mut self.k2, &mut self.k3, &mut self.k4, &mut self.stage] {
            buf.resize(n, 0.0);
        }
        f(t, y, &mut self.k1);
        for i in 0..n {
            self.stage[i] = y[i] + 0.5 * h * self.k1[i];
        }
        f(t + 0.5 * h, &self.stage, &mut self.k2);
        for i in 0..n {
            self.stage[i] = y[i] + 0.5 * h * self.k2[i];
        }
        f(t + 0.5 * h, &self.stage, &mut self.k3);
        for i in 0..n {
            self.stage[i] = y[i] + h * self.k3[i];
        }
        f(t + h, &self.stage, &mut self.k4);
        for i in 0..n {
            y[i] += h / 6.0 * (self.k1[i] + 2.0 * self.k2[i] + 2.0 * self.k3[i] + self.k4[i]);
        }
    }
}
