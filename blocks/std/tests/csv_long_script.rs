//! A long jog script: 1,000,000 rows in CSVPLAY's format (`t, dX, dY, dZ, ENABLE`), generated
//! here, loaded by CSVPLAY and played back with a period that jumps 100,000 rows a tick, so the
//! first, every 100,000th and the last row are checked against the generator. (How fast it
//! loads is measured with `rexy check`, not here.)

use rexy_runtime::ParamValue as P;
use rexy_runtime::block::FileSource;
use rexy_runtime::testing::Harness;
use rexy_std::csv_table::CsvPlay;
use std::path::Path;

const ROWS: usize = 1_000_000;

/// Row `i`: `t = i / 1000` s and values that differ from row to row.
fn row(i: usize) -> (f64, [f64; 3], bool) {
    let t = i as f64 / 1000.0;
    let dx = ((i * 7919) % 10007) as f64 / 1000.0 - 5.0;
    let dy = i as f64 * 1e-6;
    let dz = -((i % 3) as f64) * 0.25;
    (t, [dx, dy, dz], (i / 3) % 2 == 1)
}

fn script() -> Vec<u8> {
    let mut text = String::from("# generated jog script\nt,dX,dY,dZ,ENABLE\n");
    for i in 0..ROWS {
        let (t, [dx, dy, dz], enable) = row(i);
        text.push_str(&format!("{t},{dx},{dy},{dz},{}\n", u8::from(enable)));
    }
    text.into_bytes()
}

struct Mem(Vec<u8>);

impl FileSource for Mem {
    fn read(&self, _name: &str, _resolved: &Path) -> std::io::Result<Vec<u8>> {
        Ok(self.0.clone())
    }
}

#[test]
fn a_million_row_script_loads_and_plays_every_row_it_reaches() {
    let params = [
        ("filename", P::Str("long.csv".into())),
        ("cols", P::Str("dX,dY,dZ".into())),
        ("bcols", P::Str("ENABLE".into())),
    ];
    // 100 s a tick: row k * 100,000 on tick k.
    let mut h = Harness::with_files::<CsvPlay>(&params, 100.0, Path::new("."), &Mem(script())).unwrap();
    h.set_bool("RUN", true);
    for k in 0..=10 {
        h.step();
        let i = (k * 100_000).min(ROWS - 1);
        let (_, want, enable) = row(i);
        assert_eq!(h.vector("yVec"), want, "tick {k}: row {i}");
        assert_eq!((h.real("y2"), h.boolean("B1")), (want[1], enable), "tick {k}");
        assert_eq!((h.real("tp"), h.int("irow")), (k as f64 * 100.0, i as i64), "tick {k}");
        assert_eq!(h.boolean("END"), i == ROWS - 1, "tick {k}");
    }
}
