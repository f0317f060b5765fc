//! `rexy replay plot` draws its text with the font shipped in `tools/rexy/assets/fonts`, not a
//! system font: a PNG plot of a simulated run must carry legible text (dark pixels where the
//! title and the axis labels are, and none where there is no text).

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

fn rexy(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_rexy")).args(args).current_dir(repo()).output().expect("run rexy");
    assert!(out.status.success(), "rexy {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// The decoded image as (width, height, RGB rows).
fn decode(path: &Path) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "plotters writes RGB");
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

/// Dark pixels in rows `y0..y1` and the horizontal extent they span.
fn dark_in_band(img: &(usize, usize, Vec<u8>), y0: usize, y1: usize) -> (usize, usize) {
    let (w, _, data) = img;
    let (mut n, mut lo, mut hi) = (0, usize::MAX, 0);
    for y in y0..y1 {
        for x in 0..*w {
            let p = &data[(y * w + x) * 3..(y * w + x) * 3 + 3];
            if p.iter().all(|c| *c < 100) {
                n += 1;
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
    }
    (n, hi.saturating_sub(lo))
}

#[test]
fn png_plot_has_text_from_the_shipped_font() {
    let dir = std::env::temp_dir().join(format!("rexy-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("demo.mcap");
    let png = dir.join("plot.png");
    rexy(&["run", "diagrams/demo.toml", "--sim", "--duration", "1", "--log", log.to_str().unwrap(), "-q"]);
    let title = "jogging JJJ title";
    rexy(&[
        "replay",
        "plot",
        log.to_str().unwrap(),
        "/fast/INTEG_x.y",
        "--out",
        png.to_str().unwrap(),
        "--width",
        "800",
        "--height",
        "400",
        "--title",
        title,
    ]);
    let img = decode(&png);
    assert_eq!((img.0, img.1), (800, 400));
    // The caption band (margin 12 px, 20 px text) holds the title: many dark pixels over a
    // width a 17-character title at 20 px needs (DejaVu Sans: about 7 px a glyph).
    let (n, extent) = dark_in_band(&img, 8, 36);
    assert!(n > 150, "only {n} dark pixels where the title is: no text drawn");
    assert!(extent > 90, "the title's pixels span only {extent} px");
    // The bottom band holds the x axis description `time [s]`.
    let (n, _) = dark_in_band(&img, 380, 400);
    assert!(n > 40, "only {n} dark pixels where the x axis description is");
    std::fs::remove_dir_all(&dir).ok();
}
