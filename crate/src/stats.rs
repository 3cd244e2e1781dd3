//! Summary statistics for evaluation tables (one implementation for every
//! table the project prints: agents, graph baselines, benchmarks), and the
//! distances between distributions that calibration minimizes.

/// Mean, sample standard deviation and the half-width of the normal 95%
/// confidence interval of the mean.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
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

/// The first Wasserstein (earth mover's) distance between the empirical
/// distributions of `a` and `b`: the area between their CDFs. 0 when either
/// is empty.
pub fn wasserstein1(a: &[f64], b: &[f64]) -> f64 {
    cdf_gaps(a, b).map(|(gap, width)| gap * width).sum()
}

/// The two-sample Kolmogorov–Smirnov statistic: the largest gap between the
/// empirical CDFs of `a` and `b` (0 when either is empty).
pub fn ks_statistic(a: &[f64], b: &[f64]) -> f64 {
    cdf_gaps(a, b).map(|(gap, _)| gap).fold(0.0, f64::max)
}

/// Walks the pooled sorted values: for each interval between consecutive
/// values, |F_a − F_b| on it and its width.
fn cdf_gaps(a: &[f64], b: &[f64]) -> impl Iterator<Item = (f64, f64)> {
    let sorted = |xs: &[f64]| {
        let mut v = xs.to_vec();
        v.sort_by(f64::total_cmp);
        v
    };
    let (a, b) = (sorted(a), sorted(b));
    let mut pooled: Vec<f64> = a.iter().chain(&b).copied().collect();
    pooled.sort_by(f64::total_cmp);
    pooled.dedup();
    let empty = a.is_empty() || b.is_empty();
    let (na, nb) = (a.len().max(1) as f64, b.len().max(1) as f64);
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(pooled.len());
    for w in pooled.windows(2) {
        while i < a.len() && a[i] <= w[0] {
            i += 1;
        }
        while j < b.len() && b[j] <= w[0] {
            j += 1;
        }
        out.push(((i as f64 / na - j as f64 / nb).abs(), w[1] - w[0]));
    }
    // The last gap is 0 (both CDFs reach 1); a single pooled value has none.
    if empty {
        out.clear();
    }
    out.into_iter()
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

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn distribution_distances() {
        // Shifting a distribution by d moves it by d in W1; KS sees no overlap.
        let a = [1.0, 2.0, 3.0];
        let b = [4.0, 5.0, 6.0];
        assert!((wasserstein1(&a, &b) - 3.0).abs() < 1e-12);
        assert!((ks_statistic(&a, &b) - 1.0).abs() < 1e-12);
        // Overlapping at 3: the largest CDF gap is 2/3 (on [2, 4)).
        assert!((ks_statistic(&a, &[3.0, 4.0, 5.0]) - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(wasserstein1(&a, &a), 0.0);
        assert_eq!(ks_statistic(&a, &[3.0, 1.0, 2.0]), 0.0);
        // Unequal sizes: {0} against {0, 1}: half the mass moves by 1.
        assert!((wasserstein1(&[0.0], &[0.0, 1.0]) - 0.5).abs() < 1e-12);
        assert!((ks_statistic(&[0.0], &[0.0, 1.0]) - 0.5).abs() < 1e-12);
        assert_eq!(wasserstein1(&[], &a), 0.0);
        assert_eq!(ks_statistic(&[4.0], &[4.0]), 0.0);
    }
}
