//! Numbers and TOML values as text: the swept values (which are also the `--set` text of each
//! run) and the metric cells of `sweep.csv`.

use crate::output::CsvNum;

/// A number as `sweep.csv` writes it: as `log.csv` does ([`CsvNum`]), the shortest text
/// that reads back as the same `f64`, plain for ordinary magnitudes and with an exponent for
/// huge and tiny ones (`1e308`) instead of hundreds of digits. Non-finite values are `NaN`,
/// `inf`, `-inf`.
pub fn number(x: f64) -> String {
    CsvNum(x).to_string()
}

/// A float as TOML text: [`number`], with `.0` added when it would read as an integer, and
/// `nan` for NaN (TOML's spelling).
pub fn toml_float(x: f64) -> String {
    if x.is_nan() {
        return "nan".to_string();
    }
    let s = number(x);
    if s.contains(['.', 'e', 'E', 'n', 'i']) {
        s
    } else {
        format!("{s}.0")
    }
}

/// A TOML value as it would be typed after `--set key=`: floats as [`toml_float`] (inside
/// arrays and inline tables too), everything else as TOML writes it.
pub fn toml_value(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => toml_float(*x),
        toml::Value::Array(a) => {
            let items: Vec<String> = a.iter().map(toml_value).collect();
            format!("[{}]", items.join(", "))
        }
        toml::Value::Table(t) if t.is_empty() => "{}".to_string(),
        toml::Value::Table(t) => {
            let items: Vec<String> = t
                .iter()
                .map(|(k, v)| format!("{} = {}", toml_key(k), toml_value(v)))
                .collect();
            format!("{{ {} }}", items.join(", "))
        }
        other => other.to_string(),
    }
}

/// A table key as TOML writes it: bare when it can be, else quoted.
fn toml_key(k: &str) -> String {
    let bare = !k.is_empty()
        && k.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if bare {
        k.to_string()
    } else {
        toml::Value::String(k.to_string()).to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_numbers_are_written_as_before() {
        // The text `{}` gives for every magnitude sweeps produce; only the far ends change.
        for x in [
            0.0,
            -0.0,
            1.0,
            2.0,
            0.05,
            0.1,
            1.7,
            -3.25,
            1234.5,
            1e-6,
            2.5e-6,
            0.000123,
            1e15,
            123456789.125,
            0.29154282736752823,
            9.5e-7,
        ] {
            assert_eq!(number(x), format!("{x}"), "{x:e}");
        }
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(number(x), format!("{x}"));
        }
    }

    #[test]
    fn huge_and_tiny_numbers_take_an_exponent_and_round_trip() {
        assert_eq!(number(1e308), "1e308");
        assert_eq!(number(-1e308), "-1e308");
        assert_eq!(number(1e21), "1e21");
        assert_eq!(number(9.5e-31), "9.5e-31");
        assert_eq!(number(1e16), "1e16");
        assert_eq!(number(5e-324), "5e-324");
        assert_eq!(number(f64::MAX), "1.7976931348623157e308");
        for x in [
            1e308,
            1.5e-300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            123456789e30,
        ] {
            assert_eq!(number(x).parse::<f64>().unwrap(), x);
            // And the TOML text reads back as the same float.
            let t: toml::Table = format!("v = {}", toml_float(x)).parse().unwrap();
            assert_eq!(t["v"].as_float(), Some(x));
        }
        assert_eq!(toml_float(2.0), "2.0");
        assert_eq!(toml_float(-0.0), "-0.0");
        assert_eq!(toml_float(f64::NAN), "nan");
        assert_eq!(toml_float(f64::NEG_INFINITY), "-inf");
        assert_eq!(toml_float(1e308), "1e308");
    }

    #[test]
    fn values_are_written_as_toml_writes_them() {
        let doc: toml::Table = r#"
            a = 0.05
            b = [4.0, 4.0]
            c = []
            d = [[1.0, 2.5], [3]]
            e = "x,y"
            f = 'q"z'
            g = { shape = "disc", center = [2.0, 1.0], size = [0.5], mu = 0.2 }
            h = [{ mu = 0.1, "odd key" = 1 }, {}]
            i = true
            j = 7
            k = [nan, inf, -inf, -0.0]
        "#
        .parse()
        .unwrap();
        for (k, v) in &doc {
            assert_eq!(toml_value(v), v.to_string(), "{k}");
        }
    }

    #[test]
    fn huge_floats_inside_arrays_take_an_exponent() {
        let doc: toml::Table = "v = [1e308, 0.5, { mu = 1e-300 }]".parse().unwrap();
        assert_eq!(toml_value(&doc["v"]), "[1e308, 0.5, { mu = 1e-300 }]");
    }
}
