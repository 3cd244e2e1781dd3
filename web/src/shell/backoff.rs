//! When to try a lost connection again: a doubling delay with a cap, reset
//! once a connection has worked.

/// Reconnection delays: `first_ms`, doubled on every failure up to `max_ms`.
#[derive(Clone, Debug, PartialEq)]
pub struct Backoff {
    first_ms: f64,
    max_ms: f64,
    next_ms: f64,
    /// Failures since the last connection that worked.
    pub failures: u32,
}

impl Backoff {
    pub fn new(first_ms: f64, max_ms: f64) -> Backoff {
        Backoff {
            first_ms,
            max_ms,
            next_ms: first_ms,
            failures: 0,
        }
    }

    /// The delay before the next attempt (and doubles the one after it).
    pub fn next_delay(&mut self) -> f64 {
        let d = self.next_ms;
        self.next_ms = (self.next_ms * 2.0).min(self.max_ms);
        self.failures += 1;
        d
    }

    /// A connection worked: the next failure waits `first_ms` again.
    pub fn reset(&mut self) {
        self.next_ms = self.first_ms;
        self.failures = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn delays_double_up_to_the_cap_and_reset() {
        let mut b = Backoff::new(500.0, 4000.0);
        let d: Vec<f64> = (0..6).map(|_| b.next_delay()).collect();
        assert_eq!(d, [500.0, 1000.0, 2000.0, 4000.0, 4000.0, 4000.0]);
        assert_eq!(b.failures, 6);
        b.reset();
        assert_eq!((b.next_delay(), b.failures), (500.0, 1));
    }
}
