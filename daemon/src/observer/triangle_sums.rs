//! Running triangle-weighted sums: the double integral the kinematic parity test needs, one
//! step a cycle.
//!
//! Weights 1, 2, .. n, .. 2, 1 over the lags 1..2n−1 are the difference of two box sums of n
//! (the last n cycles, and the n before them) summed again, so each cycle costs a few adds
//! whatever n is.

/// Triangle-weighted sums of K signals over their last 2n cycles.
#[derive(Debug, Clone)]
pub struct TriangleSums<const K: usize> {
    n: usize,
    ring: Vec<[f64; K]>,
    next: usize,
    filled: usize,
    recent: [f64; K],
    older: [f64; K],
    triangle: [f64; K],
}

impl<const K: usize> TriangleSums<K> {
    /// Sums over stretches of `n` cycles (at least one).
    pub fn new(n: usize) -> Self {
        let n = n.max(1);
        TriangleSums {
            n,
            ring: vec![[0.0; K]; 2 * n + 1],
            next: 0,
            filled: 0,
            recent: [0.0; K],
            older: [0.0; K],
            triangle: [0.0; K],
        }
    }

    /// Forgets every value (in place: no allocation, it runs on the control thread).
    pub fn restart(&mut self) {
        self.ring.fill([0.0; K]);
        self.next = 0;
        self.filled = 0;
        self.recent = [0.0; K];
        self.older = [0.0; K];
        self.triangle = [0.0; K];
    }

    /// One cycle's values; the triangle sums over the cycles before it (this one's weight
    /// is zero).
    pub fn push(&mut self, x: [f64; K]) -> &[f64; K] {
        let len = self.ring.len();
        let ago = |lag: usize| (self.next + len - lag) % len;
        let (mid, old) = (self.ring[ago(self.n)], self.ring[ago(2 * self.n)]);
        let (has_mid, has_old) = (self.filled >= self.n, self.filled >= 2 * self.n);
        for k in 0..K {
            let mid = if has_mid { mid[k] } else { 0.0 };
            let old = if has_old { old[k] } else { 0.0 };
            self.triangle[k] += self.recent[k] - self.older[k];
            self.recent[k] += x[k] - mid;
            self.older[k] += mid - old;
        }
        self.ring[self.next] = x;
        self.next = (self.next + 1) % len;
        self.filled = (self.filled + 1).min(len);
        &self.triangle
    }

    /// Signal `k`'s sum over the last n cycles (this one's included) minus its sum over the
    /// n before.
    pub fn box_difference(&self, k: usize) -> f64 {
        self.recent[k] - self.older[k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sums_are_the_triangle_weighted_sums_of_the_cycles_before() {
        let n = 4;
        let mut sums = TriangleSums::<2>::new(n);
        let x = |k: usize| [(k as f64 * 0.7).sin(), (k * k % 11) as f64];
        for k in 0..40 {
            let got = *sums.push(x(k));
            for j in 0..2 {
                let want: f64 = (1..2 * n)
                    .filter(|&lag| lag <= k)
                    .map(|lag| (n - lag.abs_diff(n)) as f64 * x(k - lag)[j])
                    .sum();
                assert!((got[j] - want).abs() < 1e-9, "cycle {k}: {got:?} {want}");
                let recent: f64 = (0..n).filter(|&l| l <= k).map(|l| x(k - l)[j]).sum();
                let older: f64 = (n..2 * n).filter(|&l| l <= k).map(|l| x(k - l)[j]).sum();
                assert!((sums.box_difference(j) - (recent - older)).abs() < 1e-9);
            }
        }
        sums.restart();
        assert_eq!(*sums.push([1.0, 1.0]), [0.0, 0.0]);
        assert_eq!(*sums.push([0.0, 0.0]), [1.0, 1.0]);
    }
}
