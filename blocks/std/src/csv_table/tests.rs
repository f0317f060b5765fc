//! Tests of the CSV parser, CSVTAB and CSVPLAY.

use super::*;
use rexy_runtime::ParamValue as P;
use rexy_runtime::block::FileSource;
use rexy_runtime::testing::Harness;

/// Files served from memory.
struct Mem(&'static str);

impl FileSource for Mem {
    fn read(&self, _name: &str, _resolved: &Path) -> std::io::Result<Vec<u8>> {
        Ok(self.0.as_bytes().to_vec())
    }
}

fn file_err(text: &str) -> (usize, usize, String) {
    match parse(Path::new("dir/script.csv"), text.as_bytes()) {
        Err(InitError::File { line, col, msg, path }) => {
            assert_eq!(path, Path::new("dir/script.csv"));
            (line, col, msg)
        }
        other => panic!("expected a file error, got {other:?}"),
    }
}

#[test]
fn parses_header_comments_blank_lines_and_flags() {
    let text = "# jog script\n\n t , dX ,ENABLE\n# comment\n0, 0.5, 1\n\n1.5,-1e-3,false\n";
    let t = parse(Path::new("s.csv"), text.as_bytes()).unwrap();
    assert_eq!(t.names, ["t", "dX", "ENABLE"]);
    assert_eq!(t.header_line, 3);
    assert_eq!(t.rows().collect::<Vec<_>>(), [[0.0, 0.5, 1.0], [1.5, -1e-3, 0.0]]);
    assert_eq!(t.lines, [5, 7]);
}

#[test]
fn crlf_line_ends_and_a_byte_order_mark_are_accepted() {
    let t = parse(Path::new("s.csv"), "\u{feff}t,dX\r\n0,1\r\n1,2\r\n".as_bytes()).unwrap();
    assert_eq!(t.names, ["t", "dX"]);
    assert_eq!(t.rows().collect::<Vec<_>>(), [[0.0, 1.0], [1.0, 2.0]]);
}

#[test]
fn quoted_fields_are_unquoted_and_columns_counted_past_them() {
    let t = parse(Path::new("s.csv"), b"\"t\",\"a, b\"\n0,1\n").unwrap();
    assert_eq!(t.names, ["t", "a, b"]);
    let (line, col, _) = file_err("\"t\",\"a, b\",c\n0,1,x\n");
    assert_eq!((line, col), (2, 5));
}

#[test]
fn bad_number_names_line_and_column() {
    let (line, col, msg) = file_err("t,dX\n0,0\n1, abc\n");
    assert_eq!((line, col), (3, 4));
    assert!(msg.contains("`abc` is not a number") && msg.contains("dX"), "{msg}");
    let (line, col, msg) = file_err("t,dX\n0,nan\n");
    assert_eq!((line, col), (2, 3));
    assert!(msg.contains("finite"), "{msg}");
    let (line, col, _) = file_err("t,dX\n0,\n");
    assert_eq!((line, col), (2, 3));
}

#[test]
fn wrong_field_counts_and_headers_are_reported() {
    let (line, col, msg) = file_err("t,dX\n0,1,2\n");
    assert_eq!((line, col), (2, 5));
    assert!(msg.contains("3 fields") && msg.contains("2 columns"), "{msg}");
    let (line, _, msg) = file_err("t,dX,dY\n0,1\n");
    assert_eq!(line, 2);
    assert!(msg.contains("2 fields"), "{msg}");
    let (line, col, msg) = file_err("# c\nt,dX,t\n");
    assert_eq!((line, col), (2, 6));
    assert!(msg.contains("twice"), "{msg}");
    let (line, col, _) = file_err("t,,dX\n");
    assert_eq!((line, col), (1, 3));
    assert!(file_err("# only comments\n\n").2.contains("no header"));
    let (line, _, msg) = file_err("t,dX\n# nothing\n");
    assert_eq!(line, 1);
    assert!(msg.contains("no data rows"), "{msg}");
    let (line, col, msg) = match parse(Path::new("x.csv"), b"t,dX\n0,\xff\n") {
        Err(InitError::File { line, col, msg, .. }) => (line, col, msg),
        other => panic!("{other:?}"),
    };
    assert_eq!((line, col), (2, 3));
    assert!(msg.contains("UTF-8"));
}

#[test]
fn error_display_has_file_line_col() {
    let e = parse(Path::new("dir/script.csv"), b"t,dX\n0,zz\n").unwrap_err();
    assert!(e.to_string().starts_with("dir/script.csv:2:3: "), "{e}");
}

fn play(text: &'static str, extra: &[(&str, P)], ts: f64) -> Result<Harness, InitError> {
    let mut p = vec![("filename", P::Str("script.csv".into()))];
    p.extend(extra.iter().cloned());
    Harness::with_files::<CsvPlay>(&p, ts, Path::new("diagrams"), &Mem(text)).map(crate::util::with_port_defaults)
}

const SCRIPT: &str = "t,dX,dY,ENABLE\n0.2,1,10,0\n0.4,3,10,1\n0.4,5,20,1\n0.8,1,0,0\n";

fn run(h: &mut Harness, ticks: usize) -> Vec<(f64, f64, bool, i64, bool)> {
    (0..ticks)
        .map(|_| {
            h.step();
            (h.real("tp"), h.real("y1"), h.boolean("B1"), h.int("irow"), h.boolean("END"))
        })
        .collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn hold_playback_before_during_and_after_the_table() {
    let mut h = play(SCRIPT, &[("bcols", P::Str("ENABLE".into()))], 0.1).unwrap();
    let out = run(&mut h, 11);
    // default cols: all but t and the flag columns
    assert_eq!(h.vector("yVec").len(), 2);
    let want_y = [1.0, 1.0, 1.0, 1.0, 5.0, 5.0, 5.0, 5.0, 1.0, 1.0, 1.0];
    let want_b = [false, false, false, false, true, true, true, true, false, false, false];
    let want_row = [-1, -1, 0, 0, 2, 2, 2, 2, 3, 3, 3];
    for (k, (tp, y, b, irow, end)) in out.iter().enumerate() {
        assert!(close(*tp, k as f64 * 0.1), "tp {tp} at {k}");
        assert_eq!((*y, *b, *irow, *end), (want_y[k], want_b[k], want_row[k], k >= 8), "tick {k}");
    }
    assert_eq!(h.vector("yVec"), &[1.0, 0.0]);
}

#[test]
fn linear_playback_interpolates_and_clamps_at_the_ends() {
    let mut h = play(SCRIPT, &[("interp", P::Str("linear".into())), ("cols", P::Str("dY,dX".into()))], 0.1).unwrap();
    let mut ys = vec![];
    for _ in 0..11 {
        h.step();
        ys.push((h.real("y1"), h.real("y2")));
    }
    // before 0.2: first row; 0.2..0.4: 1 -> 3 (dX); the jump at 0.4 takes the later row;
    // 0.4..0.8: 5 -> 1 (dX), 20 -> 0 (dY); after 0.8: last row.
    let want = [
        (10.0, 1.0),
        (10.0, 1.0),
        (10.0, 1.0),
        (10.0, 2.0),
        (20.0, 5.0),
        (15.0, 4.0),
        (10.0, 3.0),
        (5.0, 2.0),
        (0.0, 1.0),
        (0.0, 1.0),
        (0.0, 1.0),
    ];
    for (k, ((a, b), (wa, wb))) in ys.iter().zip(want).enumerate() {
        assert!(close(*a, wa) && close(*b, wb), "tick {k}: {ys:?}");
    }
}

#[test]
fn run_pauses_and_r1_restarts() {
    let mut h = play(SCRIPT, &[], 0.1).unwrap();
    run(&mut h, 5);
    assert!(close(h.real("tp"), 0.4));
    h.set_bool("RUN", false);
    let paused = run(&mut h, 3);
    assert!(paused.iter().all(|o| close(o.0, 0.4) && o.1 == 5.0));
    h.set_bool("RUN", true);
    h.step();
    assert!(close(h.real("tp"), 0.5));
    h.set_bool("R1", true);
    h.step();
    assert_eq!((h.real("tp"), h.int("irow")), (0.0, -1));
    h.set_bool("R1", false);
    h.step();
    assert!(close(h.real("tp"), 0.1));
    // a new run starts the table again
    h.block.reset();
    h.step();
    assert_eq!(h.real("tp"), 0.0);
}

#[test]
fn loop_wraps_the_table_time() {
    let mut h =
        play("t,x\n0,0\n1,10\n2,20\n", &[("LOOP", P::Bool(true)), ("interp", P::Str("linear".into()))], 0.5).unwrap();
    let out = run(&mut h, 9);
    let want = [0.0, 5.0, 10.0, 15.0, 0.0, 5.0, 10.0, 15.0, 0.0];
    for (k, o) in out.iter().enumerate() {
        assert!(close(o.1, want[k]) && !o.4, "tick {k}: {out:?}");
    }
}

#[test]
fn more_than_eight_columns_fill_yvec_and_the_first_eight_scalars() {
    let mut h = play("t,a,b,c,d,e,f,g,h,i\n0,1,2,3,4,5,6,7,8,9\n", &[], 0.1).unwrap();
    h.step();
    assert_eq!(h.vector("yVec"), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    assert_eq!((h.real("y8"), h.boolean("END")), (8.0, true));
}

#[test]
fn playback_parameter_errors() {
    let e = play("time,x\n0,1\n", &[], 0.1).err().unwrap();
    assert!(matches!(&e, InitError::Param { name, msg } if name == "tcol" && msg.contains("time, x")), "{e}");
    let e = play(SCRIPT, &[("cols", P::Str("dX,dZ".into()))], 0.1).err().unwrap();
    assert!(matches!(&e, InitError::Param { name, msg } if name == "cols" && msg.contains("`dZ`")), "{e}");
    let e = play(SCRIPT, &[("cols", P::Str("t".into()))], 0.1).err().unwrap();
    assert!(matches!(&e, InitError::Param { name, .. } if name == "cols"), "{e}");
    let e = play(SCRIPT, &[("bcols", P::Str("dX,dY,ENABLE,t".into()))], 0.1).err().unwrap();
    assert!(matches!(&e, InitError::Param { name, .. } if name == "bcols"), "{e}");
    let e = play("t,x\n0,1\n0.5,2\n0.25,3\n", &[], 0.1).err().unwrap();
    match e {
        InitError::File { line, col, msg, path } => {
            assert_eq!((line, col), (4, 1));
            assert!(msg.contains("must not decrease"), "{msg}");
            assert_eq!(path, Path::new("diagrams/script.csv"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn csvtab_outputs_the_table_as_a_matrix() {
    let p = [("filename", P::Str("t.csv".into())), ("cols", P::Str("b,a".into()))];
    let mut h = Harness::with_files::<CsvTab>(&p, 0.1, Path::new("."), &Mem("a,b,c\n1,2,3\n4,5,6\n")).unwrap();
    h.step();
    let Value::Matrix(m) = h.output("yMat") else { panic!() };
    assert_eq!(m.shape(), (2, 2));
    assert_eq!((m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]), (2.0, 1.0, 5.0, 4.0));
    let p = [("filename", P::Str("t.csv".into()))];
    let h = Harness::with_files::<CsvTab>(&p, 0.1, Path::new("."), &Mem("a,b,c\n1,2,3\n")).unwrap();
    assert_eq!(h.output_types[0], SignalType::Matrix(1, 3));
}

#[test]
fn missing_file_is_a_file_error() {
    let p = [("filename", P::Str("does-not-exist.csv".into()))];
    let e = Harness::new::<CsvPlay>(&p, 0.1).err().unwrap();
    assert!(matches!(&e, InitError::File { line: 0, .. }), "{e}");
    assert!(e.to_string().contains("does-not-exist.csv"), "{e}");
}

use rexy_runtime::Value;

mod prop {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// Linear playback of a random table with a non-decreasing time column equals a direct
        /// evaluation of the interpolation formula at every tick, and stays within the range
        /// of the column's values.
        #[test]
        fn linear_playback_matches_the_formula(
            steps in proptest::collection::vec((0u32..4, -5.0f64..5.0), 1..12),
            t0 in 0u32..3,
        ) {
            // times on a 0.05 s grid so some rows coincide (jumps)
            let mut t = f64::from(t0) * 0.05;
            let mut rows = vec![];
            for (dt, x) in &steps {
                t += f64::from(*dt) * 0.05;
                rows.push((t, *x));
            }
            let mut text = String::from("t,x\n");
            for (t, x) in &rows {
                text.push_str(&format!("{t},{x}\n"));
            }
            let text: &'static str = Box::leak(text.into_boxed_str());
            let mut h = play(text, &[("interp", P::Str("linear".into()))], 0.02).unwrap();
            let (lo, hi) = rows.iter().fold((f64::MAX, f64::MIN), |(a, b), r| (a.min(r.1), b.max(r.1)));
            for k in 0..60 {
                h.step();
                let tp = k as f64 * 0.02;
                prop_assert!((h.real("tp") - tp).abs() < 1e-12);
                let i = rows.iter().rposition(|r| r.0 <= h.real("tp"));
                let want = match i {
                    None => rows[0].1,
                    Some(i) if i + 1 == rows.len() => rows[i].1,
                    Some(i) => {
                        let (a, b) = (rows[i], rows[i + 1]);
                        a.1 + (b.1 - a.1) * (h.real("tp") - a.0) / (b.0 - a.0)
                    }
                };
                prop_assert!((h.real("y1") - want).abs() < 1e-9, "tick {}: {} vs {}", k, h.real("y1"), want);
                prop_assert!(h.real("y1") >= lo - 1e-12 && h.real("y1") <= hi + 1e-12);
                prop_assert_eq!(h.int("irow"), i.map_or(-1, |i| i as i64));
            }
        }
    }
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    /// Extreme but finite values, repeated times, quotes, flags, comments and broken rows.
    const TOKENS: &str = "(t|x|ENABLE|#|,|\n|\r|\"|0|1|-1|0.5|1e308|-1e308|inf|NaN|true|false|é| ){0,60}";

    proptest! {
        #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, ..ProptestConfig::default() })]

        /// Any bytes or text give a table or an error, never a panic; a table that loads plays
        /// back (hold, linear, looped, with flags) and outputs only finite numbers.
        #[test]
        fn any_csv_file_loads_or_errors_and_plays_finite(
            text in TOKENS,
            bytes in proptest::collection::vec(any::<u8>(), 0..64),
        ) {
            let _ = parse(Path::new("f.csv"), &bytes);
            let text: &'static str = Box::leak(text.into_boxed_str());
            let configs = [
                vec![],
                vec![("interp", P::Str("linear".into())), ("LOOP", P::Bool(true))],
                vec![("interp", P::Str("linear".into())), ("bcols", P::Str("ENABLE".into()))],
            ];
            for extra in &configs {
                if let Ok(mut h) = play(text, extra, 0.01) {
                    for _ in 0..30 {
                        h.step();
                        prop_assert!(h.vector("yVec").iter().all(|v| v.is_finite()), "{:?}: {:?}", text, h.vector("yVec"));
                        prop_assert!(h.real("tp").is_finite());
                    }
                }
            }
            let tab = Harness::with_files::<CsvTab>(&[("filename", P::Str("t.csv".into()))], 0.01, Path::new("."), &Mem(text));
            if let Ok(mut h) = tab {
                h.step();
            }
        }
    }
}

/// Between two finite values of opposite extremes, `y0 + (y1 - y0) a` overflows to inf (and
/// to NaN at a = 0); the interpolation must stay finite and between them.
#[test]
fn linear_playback_between_extreme_values_stays_finite() {
    let mut h = play("t,x\n0,1e308\n1,-1e308\n", &[("interp", P::Str("linear".into()))], 0.25).unwrap();
    for k in 0..6 {
        h.step();
        let y = h.real("y1");
        assert!(y.is_finite() && (-1e308..=1e308).contains(&y), "tick {k}: {y}");
    }
    h.step();
    assert_eq!(h.real("y1"), -1e308, "the end of the table");
}
