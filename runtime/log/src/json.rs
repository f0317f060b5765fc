//! Lean JSON writing into reused byte buffers: reals through `zmij` (shortest round-trip
//! decimal, like `ryu` but faster), integers through `itoa`, strings escaped; and the JSON
//! Schema of a block's outputs. No `serde_json::Value` trees on the logging path.
//!
//! JSON has no NaN or infinity. A vector or matrix element that is not finite is written as
//! `null` (its schema allows it); a scalar real port that is not finite is left out of that
//! message (scalar reals are not `required`), because Foxglove's schema reader accepts only one
//! type per property, so a scalar cannot be typed `["number", "null"]`.

use rexy_runtime::SignalType;

/// Appends `x` as the shortest JSON number that reads back to the same `f64`, or `null`.
#[inline]
pub fn push_f64(buf: &mut Vec<u8>, x: f64) {
    if x.is_finite() {
        let mut b = zmij::Buffer::new();
        buf.extend_from_slice(b.format_finite(x).as_bytes());
    } else {
        buf.extend_from_slice(b"null");
    }
}

/// Appends a finite-or-zero number: for Foxglove's well-known schemas, which allow no null.
#[inline]
pub fn push_f64_or_zero(buf: &mut Vec<u8>, x: f64) {
    push_f64(buf, if x.is_finite() { x } else { 0.0 });
}

#[inline]
pub fn push_i64(buf: &mut Vec<u8>, x: i64) {
    let mut b = itoa::Buffer::new();
    buf.extend_from_slice(b.format(x).as_bytes());
}

#[inline]
pub fn push_u64(buf: &mut Vec<u8>, x: u64) {
    let mut b = itoa::Buffer::new();
    buf.extend_from_slice(b.format(x).as_bytes());
}

/// Appends `s` as a JSON string (quoted, escaped).
pub fn push_str(buf: &mut Vec<u8>, s: &str) {
    buf.push(b'"');
    for c in s.chars() {
        match c {
            '"' => buf.extend_from_slice(b"\\\""),
            '\\' => buf.extend_from_slice(b"\\\\"),
            '\n' => buf.extend_from_slice(b"\\n"),
            '\r' => buf.extend_from_slice(b"\\r"),
            '\t' => buf.extend_from_slice(b"\\t"),
            c if (c as u32) < 0x20 => {
                buf.extend_from_slice(format!("\\u{:04x}", c as u32).as_bytes());
            }
            c => {
                let mut tmp = [0u8; 4];
                buf.extend_from_slice(c.encode_utf8(&mut tmp).as_bytes());
            }
        }
    }
    buf.push(b'"');
}

/// Appends `"key":`.
#[inline]
pub fn push_key(buf: &mut Vec<u8>, key: &str) {
    push_str(buf, key);
    buf.push(b':');
}

/// Appends `{"sec":S,"nsec":N}` for a time in nanoseconds.
pub fn push_time(buf: &mut Vec<u8>, t_ns: u64) {
    buf.extend_from_slice(b"{\"sec\":");
    push_u64(buf, t_ns / 1_000_000_000);
    buf.extend_from_slice(b",\"nsec\":");
    push_u64(buf, t_ns % 1_000_000_000);
    buf.push(b'}');
}

/// Appends a value of type `ty` from its raw bits (as a recorder's sample holds them: reals
/// as `f64::to_bits`, integers as two's complement, booleans 0/1, matrices column-major):
/// vectors as arrays, matrices as arrays of rows.
pub fn push_bits(buf: &mut Vec<u8>, ty: SignalType, data: &[u64]) {
    let real = |i: usize| data.get(i).map(|b| f64::from_bits(*b)).unwrap_or(f64::NAN);
    match ty {
        SignalType::Bool => {
            buf.extend_from_slice(if data.first().copied().unwrap_or(0) != 0 { b"true" } else { b"false" })
        }
        SignalType::Int => push_i64(buf, data.first().copied().unwrap_or(0) as i64),
        SignalType::Real => push_f64(buf, real(0)),
        SignalType::Vector(n) => {
            buf.push(b'[');
            for i in 0..n {
                if i > 0 {
                    buf.push(b',');
                }
                push_f64(buf, real(i));
            }
            buf.push(b']');
        }
        SignalType::Matrix(r, c) => {
            buf.push(b'[');
            for i in 0..r {
                if i > 0 {
                    buf.push(b',');
                }
                buf.push(b'[');
                for j in 0..c {
                    if j > 0 {
                        buf.push(b',');
                    }
                    push_f64(buf, real(j * r + i));
                }
                buf.push(b']');
            }
            buf.push(b']');
        }
    }
}

/// One output port as a schema sees it.
pub struct PortSchema<'a> {
    pub name: &'a str,
    pub ty: SignalType,
    /// Description (doc and unit), may be empty.
    pub description: String,
}

/// An element of a vector or matrix row: a number, or `null` when not finite.
const ELEMENT: &str = r#"{"type":["number","null"]}"#;

/// Schemas are written so that both a JSON Schema 2020-12 validator and Foxglove's schema
/// reader accept them. Foxglove's reader wants one `type` string per property and an `items`
/// with a scalar type, and knows no arrays of arrays; a validator applies `prefixItems` (one
/// schema per element) and `items` only past them. So a vector is
/// `{"type":"array","items":{"type":"number"},"prefixItems":[element x n],"minItems":n,"maxItems":n}`
/// (elements may be `null`), and a matrix the same with one row schema per row.
fn push_type_schema(buf: &mut Vec<u8>, ty: SignalType) {
    match ty {
        SignalType::Bool => buf.extend_from_slice(br#"{"type":"boolean""#),
        SignalType::Int => buf.extend_from_slice(br#"{"type":"integer""#),
        SignalType::Real => buf.extend_from_slice(br#"{"type":"number""#),
        SignalType::Vector(n) => push_array(buf, n, |b| b.extend_from_slice(ELEMENT.as_bytes())),
        SignalType::Matrix(r, c) => push_array(buf, r, |b| {
            push_array(b, c, |b| b.extend_from_slice(ELEMENT.as_bytes()));
            b.push(b'}');
        }),
    }
}

/// `{"type":"array","items":{"type":"number"},"prefixItems":[...n...],"minItems":n,"maxItems":n`
/// (left open for a description).
/// (An empty array has no `prefixItems`, which must not be empty.)
fn push_array(buf: &mut Vec<u8>, n: usize, element: impl Fn(&mut Vec<u8>)) {
    buf.extend_from_slice(br#"{"type":"array","items":{"type":"number"}"#);
    if n > 0 {
        buf.extend_from_slice(br#","prefixItems":["#);
        for i in 0..n {
            if i > 0 {
                buf.push(b',');
            }
            element(buf);
        }
        buf.push(b']');
    }
    push_len(buf, n);
}

fn push_len(buf: &mut Vec<u8>, n: usize) {
    buf.extend_from_slice(b",\"minItems\":");
    push_u64(buf, n as u64);
    buf.extend_from_slice(b",\"maxItems\":");
    push_u64(buf, n as u64);
}

/// The JSON Schema of one block type's message: an object with one required property per
/// output port.
pub fn block_schema(title: &str, description: &str, ports: &[PortSchema<'_>]) -> Vec<u8> {
    let mut buf = Vec::with_capacity(256);
    buf.extend_from_slice(b"{\"title\":");
    push_str(&mut buf, title);
    if !description.is_empty() {
        buf.extend_from_slice(b",\"description\":");
        push_str(&mut buf, description);
    }
    buf.extend_from_slice(b",\"type\":\"object\",\"properties\":{");
    for (i, p) in ports.iter().enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        push_key(&mut buf, p.name);
        push_type_schema(&mut buf, p.ty);
        if !p.description.is_empty() {
            buf.extend_from_slice(b",\"description\":");
            push_str(&mut buf, &p.description);
        }
        buf.push(b'}');
    }
    // A scalar real that is not finite is left out of its message (see the module docs).
    buf.extend_from_slice(b"},\"required\":[");
    for (i, p) in ports.iter().filter(|p| p.ty != SignalType::Real).enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        push_str(&mut buf, p.name);
    }
    buf.extend_from_slice(b"],\"additionalProperties\":false}");
    buf
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_and_non_finite_is_null() {
        for x in [0.0, -0.0, 1.0, 0.1, 1e-300, -2.5e17, f64::MAX, f64::MIN_POSITIVE, 5e-324] {
            let mut b = Vec::new();
            push_f64(&mut b, x);
            let back: f64 = serde_json::from_slice(&b).unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{}", String::from_utf8_lossy(&b));
        }
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut b = Vec::new();
            push_f64(&mut b, x);
            assert_eq!(b, b"null");
        }
    }

    #[test]
    fn strings_are_escaped() {
        let mut b = Vec::new();
        push_str(&mut b, "a\"b\\c\n\u{1}é");
        let back: String = serde_json::from_slice(&b).unwrap();
        assert_eq!(back, "a\"b\\c\n\u{1}é");
    }

    #[test]
    fn schema_is_valid_json_with_sizes() {
        let ports = [
            PortSchema { name: "y", ty: SignalType::Real, description: "out [m]".into() },
            PortSchema { name: "Q", ty: SignalType::Vector(3), description: String::new() },
            PortSchema { name: "T", ty: SignalType::Matrix(4, 2), description: String::new() },
            PortSchema { name: "OK", ty: SignalType::Bool, description: String::new() },
            PortSchema { name: "iE", ty: SignalType::Int, description: String::new() },
        ];
        let s: serde_json::Value = serde_json::from_slice(&block_schema("rexy.X", "", &ports)).unwrap();
        assert_eq!(s["type"], "object");
        assert_eq!(s["properties"]["y"]["type"], "number");
        assert_eq!(s["properties"]["Q"]["maxItems"], 3);
        assert_eq!(s["properties"]["Q"]["items"]["type"], "number", "what Foxglove reads");
        assert_eq!(s["properties"]["Q"]["prefixItems"].as_array().unwrap().len(), 3);
        assert_eq!(s["properties"]["T"]["maxItems"], 4);
        assert_eq!(s["properties"]["T"]["prefixItems"][0]["maxItems"], 2);
        assert_eq!(s["properties"]["T"]["prefixItems"][3]["prefixItems"][1]["type"][1], "null");
        assert_eq!(s["properties"]["OK"]["type"], "boolean");
        assert_eq!(s["required"], serde_json::json!(["Q", "T", "OK", "iE"]));
        // An empty matrix (no obstacles): no `prefixItems` (it must not be empty).
        let empty = [PortSchema { name: "O", ty: SignalType::Matrix(0, 7), description: String::new() }];
        let s: serde_json::Value = serde_json::from_slice(&block_schema("rexy.X", "", &empty)).unwrap();
        assert!(s["properties"]["O"].get("prefixItems").is_none());
        assert_eq!(s["properties"]["O"]["maxItems"], 0);
    }
}

#[cfg(test)]
mod format_tests {
    use super::*;

    /// Every form the formatter produces is JSON, and reads back to the same bits.
    #[test]
    fn formatter_output_is_json_and_round_trips() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut b = Vec::new();
        for i in 0..200_000u64 {
            // xorshift over all bit patterns, plus integers and small decimals
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = match i % 4 {
                0 => f64::from_bits(x),
                1 => (x % 2001) as f64 - 1000.0,
                2 => (x % 100_000) as f64 * 1e-3,
                _ => (x as f64) * 1e-300,
            };
            if !v.is_finite() {
                continue;
            }
            b.clear();
            push_f64(&mut b, v);
            let back: f64 =
                serde_json::from_slice(&b).unwrap_or_else(|e| panic!("{}: {e}", String::from_utf8_lossy(&b)));
            assert_eq!(back.to_bits(), v.to_bits(), "{}", String::from_utf8_lossy(&b));
        }
    }
}
