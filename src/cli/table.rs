//! Aligned text tables and number formatting for the human output.

/// `v` with `sig` significant digits, fixed-point between 1e-3 and 1e6 and
/// scientific outside.
pub fn num(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    if (-3..6).contains(&e) {
        let decimals = (sig as i32 - 1 - e).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.prec$e}", prec = sig.saturating_sub(1))
    }
}

/// A located speed with as many digits as its error estimate supports (at
/// most 10), and the estimate itself where it exceeds 1e-9 relative.
pub fn located(v: f64, err: f64) -> String {
    if !(err > 1e-9 * v.abs()) {
        return num(v, 10);
    }
    let digits = ((v.abs() / err).log10().floor() as i64 + 1).clamp(2, 10) as usize;
    format!("{} (± {:.1e})", num(v, digits), err)
}

/// A user-given number as typed (shortest form), in exponent form when it
/// is very large or small.
pub fn plain(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A table with a header row; columns are right-aligned except the first,
/// and a last column with an empty header (free text, such as a
/// description), which are left-aligned.
pub fn table(headers: &[&str], rows: &[Vec<String>]) -> String {
    let n = headers.len();
    let text_last = n > 1 && headers[n - 1].is_empty();
    let mut width: Vec<usize> = headers.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (i, c) in r.iter().enumerate().take(n) {
            width[i] = width[i].max(c.chars().count());
        }
    }
    let line = |cells: Vec<&str>| -> String {
        let mut s = String::new();
        // A row longer than the headers is cut to them (never an index
        // past the widths).
        for (i, c) in cells.iter().enumerate().take(n) {
            let pad = width[i] - c.chars().count();
            if i == 0 {
                s.push_str(c);
                s.push_str(&" ".repeat(pad));
            } else if text_last && i == n - 1 {
                s.push_str("  ");
                s.push_str(c);
            } else {
                s.push_str("  ");
                s.push_str(&" ".repeat(pad));
                s.push_str(c);
            }
        }
        s.trim_end().to_string()
    };
    let mut out = line(headers.to_vec());
    out.push('\n');
    out.push_str(&line(width.iter().map(|w| "─".repeat(*w)).collect::<Vec<_>>().iter().map(String::as_str).collect()));
    out.push('\n');
    for r in rows {
        out.push_str(&line(r.iter().map(String::as_str).collect()));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_tables() {
        assert_eq!(num(0.177374298, 6), "0.177374");
        assert_eq!(num(2.549274e-5, 4), "2.549e-5");
        assert_eq!(num(1000.0, 4), "1000");
        let t = table(&["a", "bb"], &[vec!["x".into(), "1".into()], vec!["yy".into(), "22".into()]]);
        assert_eq!(t, "a   bb\n──  ──\nx    1\nyy  22\n");
    }
}
