//! The PNG chart writer: decode what it wrote and look at the pixels, and
//! check that bad input is an error rather than a panic or a file.

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use baselines::plot::{Chart, Histogram, LineChart, PALETTE, PlotError, Series, write_png};

/// A fresh path in the temp dir, unique to this process and call.
fn temp_png(name: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!(
        "baselines-plot-{}-{n}-{name}.png",
        std::process::id()
    ))
}

/// Decodes an 8-bit RGBA PNG into (width, height, pixels).
fn decode(path: &Path) -> (u32, u32, Vec<[u8; 4]>) {
    let bytes = std::fs::read(path).expect("the PNG was written");
    let mut reader = png::Decoder::new(Cursor::new(bytes))
        .read_info()
        .expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("a frame");
    assert_eq!(
        (info.color_type, info.bit_depth),
        (png::ColorType::Rgba, png::BitDepth::Eight)
    );
    let pixels = buf[..info.buffer_size()]
        .chunks_exact(4)
        .map(|p| [p[0], p[1], p[2], p[3]])
        .collect();
    (info.width, info.height, pixels)
}

/// Pixels within `tol` of `rgb` in the columns `x0..x1` and rows `y0..y1`.
fn count_near(
    (width, pixels): (u32, &[[u8; 4]]),
    rgb: [u8; 3],
    tol: u8,
    (x0, x1): (u32, u32),
    (y0, y1): (u32, u32),
) -> usize {
    pixels
        .iter()
        .enumerate()
        .filter(|(i, _)| {
            let (x, y) = (*i as u32 % width, *i as u32 / width);
            (x0..x1).contains(&x) && (y0..y1).contains(&y)
        })
        .filter(|(_, p)| (0..3).all(|c| p[c].abs_diff(rgb[c]) <= tol))
        .count()
}

/// A deterministic low-discrepancy sequence in [0, 1).
fn uniform(n: usize) -> impl Iterator<Item = f64> {
    (1..=n).map(|i| (i as f64 * 0.618_033_988_749_895).fract())
}

fn line_chart() -> LineChart {
    let xs: Vec<f64> = (0..400).map(|i| i as f64 * 0.05).collect();
    let mut speed: Vec<(f64, f64)> = xs.iter().map(|&t| (t, (t * 0.6).sin())).collect();
    speed[100].1 = f64::NAN; // skipped, not fatal
    speed[101].0 = f64::INFINITY;
    LineChart {
        title: "Belt speed".into(),
        x_label: "time [s]".into(),
        y_label: "speed [m/s]".into(),
        series: vec![
            Series {
                label: "sprocket".into(),
                points: speed,
            },
            Series {
                label: "idler".into(),
                points: xs
                    .iter()
                    .map(|&t| (t, 0.5 * (t * 0.3).cos() - 0.2))
                    .collect(),
            },
        ],
    }
}

fn histogram() -> Histogram {
    Histogram {
        title: "Tension error".into(),
        x_label: "error [kN]".into(),
        groups: vec![
            ("PID".into(), uniform(3000).map(|u| 2.0 * u - 1.0).collect()),
            (
                "envelope PID".into(),
                uniform(2000)
                    .map(|u| 3.0 * u + 0.5)
                    .chain([f64::NAN])
                    .collect(),
            ),
        ],
        bins: 30,
    }
}

/// The blend of `rgb` at alpha 64 over white: the histogram fill (an
/// implementation detail that this test pins, so that the fill is checked).
fn tint(rgb: [u8; 3]) -> [u8; 3] {
    rgb.map(|c| (255.0 - (255.0 - f64::from(c)) * 64.0 / 255.0).round() as u8)
}

#[test]
fn two_panel_figure_shows_every_series() {
    let path = temp_png("figure");
    let charts = [Chart::Line(line_chart()), Chart::Histogram(histogram())];
    write_png(&path, &charts, 2, 1200, 450).expect("written");
    let (width, height, pixels) = decode(&path);
    std::fs::remove_file(&path).ok();
    assert_eq!((width, height), (1200, 450));
    assert_eq!(pixels.len(), 1200 * 450);
    assert!(pixels.iter().all(|p| p[3] == 255), "the figure is opaque");

    let mut colours: Vec<[u8; 4]> = pixels.clone();
    colours.sort_unstable();
    colours.dedup();
    assert!(colours.len() > 20, "only {} colours", colours.len());

    let img = (width, pixels.as_slice());
    let (left, right, all_rows) = ((0, 600), (600, 1200), (0, 450));
    for (i, rgb) in PALETTE[..2].iter().enumerate() {
        // A legend swatch is ~50 px: lines across the panel are far more.
        let line = count_near(img, *rgb, 8, left, all_rows);
        assert!(line > 300, "series {i}: {line} pixels of its colour");
        let outline = count_near(img, *rgb, 8, right, all_rows);
        assert!(outline > 200, "group {i}: {outline} outline pixels");
        let fill = count_near(img, tint(*rgb), 3, right, all_rows);
        assert!(fill > 2000, "group {i}: {fill} fill pixels");
    }
    // Text: titles are near-black pixels in the top strip of each panel, and
    // tick labels sit left of each plot.
    for panel in [left, right] {
        let title = count_near(img, [30, 30, 30], 60, panel, (0, 35));
        assert!(title > 40, "title pixels: {title}");
        let ticks = count_near(img, [70, 70, 70], 60, (panel.0, panel.0 + 90), (40, 380));
        assert!(ticks > 40, "y axis text pixels: {ticks}");
    }
    // Grid lines are light grey.
    let grid = count_near(img, [225, 225, 225], 0, (0, 1200), all_rows);
    assert!(grid > 1000, "grid pixels: {grid}");
}

#[test]
fn degenerate_but_finite_data_still_plots() {
    let constant = LineChart {
        title: "constant".into(),
        series: vec![
            Series {
                label: "flat".into(),
                points: vec![(1.0, 5.0), (2.0, 5.0), (3.0, 5.0)],
            },
            Series {
                label: "all NaN".into(),
                points: vec![(f64::NAN, 1.0)],
            },
            Series {
                label: "one point".into(),
                points: vec![(2.0, 5.0)],
            },
        ],
        ..LineChart::default()
    };
    let single = Histogram {
        title: "one value".into(),
        x_label: String::new(),
        groups: vec![("x".into(), vec![3.0; 10]), ("none".into(), vec![])],
        bins: 1,
    };
    let tiny = LineChart {
        title: "tiny".into(),
        series: vec![Series {
            label: "s".into(),
            points: vec![(0.0, 1e-300), (1e-310, -1e-300), (5e-324, 0.0)],
        }],
        ..LineChart::default()
    };
    let many = LineChart {
        title: "many series with a long title that will not fit the panel at all".repeat(3),
        x_label: "µs ± °C ²".into(),
        y_label: "Ω unknown glyphs \u{1F600}\n".into(),
        series: (0..40)
            .map(|i| Series {
                label: format!("series {i} ").repeat(i % 5 + 1),
                points: (0..50).map(|k| (k as f64, (k * i) as f64 * 1e9)).collect(),
            })
            .collect(),
    };
    let charts: Vec<Chart> = vec![constant.into(), single.into(), tiny.into(), many.into()];
    let path = temp_png("degenerate");
    write_png(&path, &charts, 3, 600, 300).expect("written");
    let (width, height, pixels) = decode(&path);
    std::fs::remove_file(&path).ok();
    assert_eq!((width, height), (600, 300));
    let flat = count_near((width, &pixels), PALETTE[0], 8, (0, 200), (0, 150));
    assert!(flat > 60, "the constant series shows: {flat} pixels");
}

#[test]
fn bad_input_is_an_error_not_a_file() {
    let path = temp_png("bad");
    let good = || Chart::Line(line_chart());
    let err = |charts: &[Chart], columns, w, h| {
        let e = write_png(&path, charts, columns, w, h).expect_err("an error");
        assert!(!path.exists(), "nothing written for {e}");
        e
    };

    assert!(matches!(err(&[], 1, 800, 600), PlotError::NoCharts));
    assert!(matches!(
        err(&[good()], 0, 800, 600),
        PlotError::ZeroColumns
    ));
    for (w, h) in [(0, 0), (1, 1), (199, 600), (800, 149), (20_000, 600)] {
        assert!(
            matches!(err(&[good()], 1, w, h), PlotError::Size { .. }),
            "{w}x{h}"
        );
    }
    // Three rows of 100 px are too small even though the figure is not.
    assert!(matches!(
        err(&[good(), good(), good()], 1, 800, 300),
        PlotError::Size { .. }
    ));

    let no_finite = LineChart {
        title: "all NaN".into(),
        series: vec![Series {
            label: "s".into(),
            points: vec![
                (f64::NAN, 1.0),
                (1.0, f64::INFINITY),
                (f64::NEG_INFINITY, 0.0),
            ],
        }],
        ..LineChart::default()
    };
    let e = err(&[good(), no_finite.into()], 2, 1200, 400);
    assert!(
        matches!(&e, PlotError::Empty { index: 1, title } if title == "all NaN"),
        "{e:?}"
    );
    assert!(e.to_string().contains("all NaN"), "{e}");

    let no_series = Chart::Line(LineChart {
        title: "nothing".into(),
        ..LineChart::default()
    });
    assert!(matches!(
        err(&[no_series], 1, 800, 600),
        PlotError::Empty { .. }
    ));

    let mut empty_hist = histogram();
    empty_hist.groups = vec![("a".into(), vec![f64::NAN]), ("b".into(), vec![])];
    assert!(matches!(
        err(&[empty_hist.into()], 1, 800, 600),
        PlotError::Empty { .. }
    ));

    for bins in [0, usize::MAX] {
        let mut h = histogram();
        h.bins = bins;
        let e = err(&[h.into()], 1, 800, 600);
        assert!(
            matches!(e, PlotError::Bins { .. }) && e.to_string().contains("Tension error"),
            "{e}"
        );
    }

    let huge = LineChart {
        title: "huge".into(),
        series: vec![Series {
            label: "s".into(),
            points: vec![(0.0, -f64::MAX), (1.0, f64::MAX)],
        }],
        ..LineChart::default()
    };
    let e = err(&[huge.into()], 1, 800, 600);
    assert!(
        matches!(e, PlotError::NonFiniteRange { axis: 'y', .. }),
        "{e:?}"
    );
}

#[test]
fn unwritable_path_is_an_io_error_naming_it() {
    let dir = std::env::temp_dir().join(format!("baselines-plot-missing-{}", std::process::id()));
    let path = dir.join("figure.png");
    let e = write_png(&path, &[Chart::Line(line_chart())], 1, 800, 600).expect_err("no such dir");
    assert!(
        matches!(&e, PlotError::Io { path: p, .. } if *p == path),
        "{e:?}"
    );
    assert!(e.to_string().contains("figure.png"), "{e}");
    assert!(
        std::error::Error::source(&e).is_some(),
        "the io error is the source"
    );
    assert!(!dir.exists());
}
