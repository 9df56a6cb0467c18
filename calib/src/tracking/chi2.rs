//! χ² quantiles for the consistency bands (NEES, NIS): the regularised lower incomplete gamma
//! function P(k/2, x/2) by its series below a + 1 and its continued fraction above (Numerical
//! Recipes §6.2), inverted by bisection.

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9; relative error below 1e-14).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1 − x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum: f64 = C[0] + (1..9).map(|k| C[k] / (x + k as f64)).sum::<f64>();
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// P(a, x), the regularised lower incomplete gamma function.
fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        sum * front
    } else {
        // Lentz's continued fraction for Q(a, x).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        1.0 - front * h
    }
}

/// The χ² cumulative distribution with `dof` degrees of freedom at `x`.
pub fn chi2_cdf(dof: f64, x: f64) -> f64 {
    gamma_p(0.5 * dof, 0.5 * x)
}

/// The χ² quantile: the x with `chi2_cdf(dof, x) = p`, for 0 < p < 1 and dof > 0 (NaN
/// otherwise).
pub fn chi2_quantile(dof: f64, p: f64) -> f64 {
    if !(p > 0.0 && p < 1.0 && dof > 0.0 && dof.is_finite()) {
        return f64::NAN;
    }
    let (mut lo, mut hi) = (0.0, dof.max(1.0));
    while chi2_cdf(dof, hi) < p {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_cdf(dof, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-13 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The two-sided 95 % band of a χ²(dof) variable divided by `dof / scale`: for the mean of
/// `k` independent χ²(n) values use `chi2_band_95(k·n, k)`, for one value `(n, 1)`.
pub fn chi2_band_95(dof: f64, count: f64) -> (f64, f64) {
    (chi2_quantile(dof, 0.025) / count, chi2_quantile(dof, 0.975) / count)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against published tables (Abramowitz & Stegun, table 26.8; NIST/SEMATECH handbook
    /// §1.3.6.7.4), to their printed digits.
    #[test]
    fn quantiles_match_the_tables() {
        let table = [
            (1.0, 0.975, 5.024),
            (1.0, 0.025, 0.000982),
            (2.0, 0.975, 7.378),
            (2.0, 0.025, 0.0506),
            (16.0, 0.975, 28.845),
            (16.0, 0.025, 6.908),
            (100.0, 0.975, 129.561),
            (100.0, 0.025, 74.222),
        ];
        for (dof, p, x) in table {
            let q = chi2_quantile(dof, p);
            assert!((q - x).abs() < 1e-3 * x, "χ²({dof}) at {p}: {q} vs {x}");
        }
        // χ²(2) is exponential with mean 2: closed form.
        for x in [0.1, 1.0, 5.0, 20.0] {
            assert!((chi2_cdf(2.0, x) - (1.0 - (-x / 2.0).exp())).abs() < 1e-13);
        }
        assert!(chi2_quantile(3.0, 1.0).is_nan() && chi2_quantile(0.0, 0.5).is_nan());
    }
}
