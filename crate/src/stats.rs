//! Summary statistics for evaluation tables (one implementation for every
//! table the project prints: agents, graph baselines, benchmarks).

/// Mean, sample standard deviation and the half-width of the normal 95%
/// confidence interval of the mean.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MeanCi {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator); 0 below two samples.
    pub sd: f64,
    /// 1.96 · sd / √n; 0 below two samples.
    pub ci95: f64,
}

/// Summarizes `xs` (an empty slice gives all zeros).
pub fn mean_ci95(xs: &[f64]) -> MeanCi {
    let n = xs.len();
    if n == 0 {
        return MeanCi::default();
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return MeanCi {
            n,
            mean,
            ..MeanCi::default()
        };
    }
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
    let sd = var.sqrt();
    MeanCi {
        n,
        mean,
        sd,
        ci95: 1.96 * sd / (n as f64).sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn confidence_interval() {
        let s = mean_ci95(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((s.n, s.mean), (4, 2.5));
        assert!((s.sd - 1.290_994_448_735_805_6).abs() < 1e-12);
        assert!((s.ci95 - 1.96 * s.sd / 2.0).abs() < 1e-12);
        assert_eq!(mean_ci95(&[]), MeanCi::default());
        let one = mean_ci95(&[7.0]);
        assert_eq!((one.mean, one.sd, one.ci95), (7.0, 0.0, 0.0));
    }
}
