//! The chi-square distribution: CDF and quantiles, for gates and consistency
//! bands (NEES, NIS).
//!
//! # References
//!
//! - The regularised incomplete gamma function by its power series for
//!   `x < a + 1` and by its continued fraction (modified Lentz) otherwise:
//!   Abramowitz and Stegun, *Handbook of Mathematical Functions*, 6.5.29 and
//!   6.5.31.
//! - `ln Γ` by the Lanczos approximation with g = 7, n = 9 (Lanczos, SIAM J.
//!   Numer. Anal. B 1, 1964).

use crate::error::Error;

const LANCZOS: [f64; 9] = [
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

/// `ln Γ(x)` for `x > 0`.
pub fn ln_gamma(x: f64) -> f64 {
    if x < 0.5 {
        // reflection: Γ(x) Γ(1 - x) = π / sin(πx)
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = LANCZOS[0];
    let t = x + 7.5;
    for (i, c) in LANCZOS.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised lower incomplete gamma function `P(a, x)`.
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let log_prefix = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut n = a;
        for _ in 0..10_000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        (sum * log_prefix.exp()).min(1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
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
            let step = d * c;
            h *= step;
            if (step - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (1.0 - log_prefix.exp() * h).max(0.0)
    }
}

/// `P(X <= x)` for `X ~ χ²(dof)`.
pub fn chi_square_cdf(x: f64, dof: f64) -> f64 {
    gamma_p(dof / 2.0, x / 2.0)
}

fn chi_square_pdf(x: f64, dof: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let k = dof / 2.0;
    ((k - 1.0) * x.ln() - x / 2.0 - k * 2f64.ln() - ln_gamma(k)).exp()
}

/// The `probability` quantile of `χ²(dof)`: the `x` with `P(X <= x) = probability`.
///
/// ```
/// use estim_core::chi_square::chi_square_quantile;
/// // the 95 % gate of a 2-D measurement (tables: 5.9915)
/// let g = chi_square_quantile(0.95, 2.0).unwrap();
/// assert!((g - 5.991_464_547_107_979).abs() < 1e-9);
/// ```
///
/// # Errors
///
/// [`Error::InvalidParameter`] unless `0 < probability < 1` and `dof > 0`.
pub fn chi_square_quantile(probability: f64, dof: f64) -> Result<f64, Error> {
    if !(probability > 0.0 && probability < 1.0) {
        return Err(Error::InvalidParameter {
            what: "probability",
            value: probability,
            expected: "strictly between 0 and 1",
        });
    }
    if !(dof > 0.0 && dof.is_finite()) {
        return Err(Error::InvalidParameter {
            what: "degrees of freedom",
            value: dof,
            expected: "positive and finite",
        });
    }
    // bracket, then Newton safeguarded by bisection
    let (mut lo, mut hi) = (0.0, dof.max(1.0));
    while chi_square_cdf(hi, dof) < probability {
        lo = hi;
        hi *= 2.0;
    }
    let mut x = 0.5 * (lo + hi);
    for _ in 0..200 {
        let f = chi_square_cdf(x, dof) - probability;
        if f > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let pdf = chi_square_pdf(x, dof);
        let newton = if pdf > 0.0 { x - f / pdf } else { f64::NAN };
        let next = if newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if (next - x).abs() <= 1e-15 * x.max(1e-300) {
            return Ok(next);
        }
        x = next;
    }
    Ok(x)
}

/// The two-sided band that the average of `runs` independent `χ²(dof)`
/// values falls in with `probability` (for average NEES or NIS over
/// Monte-Carlo runs: `runs * mean ~ χ²(runs * dof)`).
///
/// # Errors
///
/// As [`chi_square_quantile`], and for `runs == 0`.
pub fn average_band(probability: f64, dof: usize, runs: usize) -> Result<(f64, f64), Error> {
    if runs == 0 {
        return Err(Error::InvalidParameter { what: "runs", value: 0.0, expected: "at least 1" });
    }
    let total = dof.checked_mul(runs).ok_or(Error::InvalidParameter {
        what: "degrees of freedom times runs",
        value: dof as f64 * runs as f64,
        expected: "at most usize::MAX",
    })? as f64;
    let tail = (1.0 - probability) / 2.0;
    let lo = chi_square_quantile(tail, total)?;
    let hi = chi_square_quantile(1.0 - tail, total)?;
    Ok((lo / runs as f64, hi / runs as f64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    // Reference quantiles from published chi-square tables (NIST/SEMATECH
    // e-Handbook, table 1.3.6.7.4) and, for the exact digits, scipy.stats.chi2.ppf.
    #[test]
    fn quantiles_match_tables() {
        assert_relative_eq!(chi_square_quantile(0.95, 1.0).unwrap(), 3.841_458_820_694_124, max_relative = 1e-10);
        assert_relative_eq!(chi_square_quantile(0.99, 3.0).unwrap(), 11.344_866_730_144_373, max_relative = 1e-10);
        assert_relative_eq!(chi_square_quantile(0.05, 10.0).unwrap(), 3.940, max_relative = 1e-3);
        assert_relative_eq!(chi_square_quantile(0.975, 100.0).unwrap(), 129.561, max_relative = 1e-5);
        assert_relative_eq!(chi_square_quantile(0.025, 100.0).unwrap(), 74.222, max_relative = 1e-5);
    }

    // Γ(n) = (n - 1)! and Γ(1/2) = √π.
    #[test]
    fn ln_gamma_closed_forms() {
        assert_relative_eq!(ln_gamma(5.0), 24f64.ln(), max_relative = 1e-13);
        assert_relative_eq!(ln_gamma(0.5), std::f64::consts::PI.sqrt().ln(), max_relative = 1e-13);
        assert_relative_eq!(ln_gamma(101.0), (1..=100).map(|k| (k as f64).ln()).sum::<f64>(), max_relative = 1e-13);
    }

    // χ²(2) has CDF 1 - exp(-x/2) in closed form.
    #[test]
    fn cdf_closed_form_two_dof() {
        for x in [0.01, 0.5, 2.0, 7.0, 30.0] {
            assert_relative_eq!(chi_square_cdf(x, 2.0), 1.0 - (-x / 2.0f64).exp(), max_relative = 1e-12);
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(chi_square_quantile(1.0, 2.0).is_err());
        assert!(chi_square_quantile(0.5, 0.0).is_err());
        assert!(chi_square_quantile(f64::NAN, 2.0).is_err());
        assert!(average_band(0.95, 3, 0).is_err());
    }
}
