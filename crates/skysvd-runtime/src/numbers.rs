//! Numbers in messages: readable at every magnitude (no 300-digit floats), never rounded to
//! something that hides why a value was refused ("-20.0001", not "-20.000"), infinities named.

/// The shortest text that reads back as `x`: plain decimals for 10⁻⁴ ≤ |x| < 10¹⁵, scientific
/// notation otherwise (`1e308`, `2.5e-7`); `NaN`, `infinity`, `-infinity`.
pub fn num(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "infinity" } else { "-infinity" }.into()
    } else if x == 0.0 || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A value that went through a unit conversion (e.g. degrees → radians → degrees): at most nine
/// decimals, trailing zeros dropped, so -20.0001 reads "-20.0001" (not -20.000100000000003
/// nor -20.000) and 1e308 reads "1e308".
pub fn num_converted(x: f64) -> String {
    if !x.is_finite() || x.abs() >= 1e6 || (x != 0.0 && x.abs() < 1e-4) {
        return num(x);
    }
    let text = format!("{x:.9}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".into()
    } else {
        text.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readable_at_every_magnitude() {
        assert_eq!(num(1e308), "1e308");
        assert_eq!(num(-1e308), "-1e308");
        assert_eq!(num(f64::INFINITY), "infinity");
        assert_eq!(num(f64::NEG_INFINITY), "-infinity");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(6420000.0), "6420000");
        assert_eq!(num(2.5e-7), "2.5e-7");
        assert_eq!(num(-20.0001), "-20.0001");
        assert!(num(f64::MAX).len() < 30);
        assert!(num(f64::MIN_POSITIVE).len() < 30);
        let converted = (-20.0001f64).to_radians().to_degrees();
        assert_eq!(num_converted(converted), "-20.0001");
        assert_eq!(num_converted(-20.0000001), "-20.0000001");
        assert_eq!(num_converted(90.0), "90");
        assert_eq!(num_converted(1e308), "1e308");
        assert_eq!(num_converted(-0.0), "0");
    }
}
