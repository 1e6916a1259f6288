//! PCK plots and curve files.

use plotters::prelude::*;
use std::path::Path;

/// A named curve to draw.
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Thresholds.
    pub x: &'a [f64],
    /// PCK values.
    pub y: &'a [f64],
}

/// The reference curves' colours: Tableau's ten, then six more, all distinct from each
/// other and from the first series' black.
const COLORS: [RGBColor; 16] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 128),
    RGBColor(128, 128, 0),
    RGBColor(0, 128, 128),
    RGBColor(255, 215, 0),
    RGBColor(128, 0, 64),
    RGBColor(160, 220, 120),
];

/// Series `k`'s colour and line width: the first series (ours) black and thicker, the
/// others through [`COLORS`], so up to 17 curves share no colour.
pub fn series_style(k: usize) -> ((u8, u8, u8), u32) {
    if k == 0 {
        return ((0, 0, 0), 3);
    }
    let c = COLORS[(k - 1) % COLORS.len()];
    ((c.0, c.1, c.2), 2)
}

/// What a chart shows: title, axis labels and ranges.
struct Axes<'a> {
    title: &'a str,
    xlabel: &'a str,
    ylabel: &'a str,
    xr: (f64, f64),
    yr: (f64, f64),
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, ax: &Axes, series: &[Series], text: bool) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(12);
    if text {
        builder.caption(ax.title, ("sans-serif", 22)).x_label_area_size(40).y_label_area_size(50);
    }
    let xr = ax.xr;
    let mut chart = builder.build_cartesian_2d(xr.0..xr.1, ax.yr.0..ax.yr.1).map_err(|e| e.to_string())?;
    if text {
        chart.configure_mesh().x_desc(ax.xlabel).y_desc(ax.ylabel).label_style(("sans-serif", 14)).draw().map_err(|e| e.to_string())?;
    } else {
        chart.configure_mesh().disable_x_mesh().disable_y_mesh().x_labels(0).y_labels(0).draw().map_err(|e| e.to_string())?;
    }
    for (k, s) in series.iter().enumerate() {
        let ((r, g, b), width) = series_style(k);
        let c = RGBColor(r, g, b);
        let pts: Vec<(f64, f64)> = s.x.iter().zip(s.y).filter(|(x, _)| **x >= xr.0 && **x <= xr.1).map(|(&x, &y)| (x, y)).collect();
        chart
            .draw_series(LineSeries::new(pts, ShapeStyle::from(&c).stroke_width(width)))
            .map_err(|e| e.to_string())?
            .label(s.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ShapeStyle::from(&c).stroke_width(width)));
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// The system TrueType fonts tried for PNG text.
const FONTS: [&str; 3] = ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf", "/usr/share/fonts/dejavu/DejaVuSans.ttf"];

/// Registers a system font for bitmap text; `false` when none is found.
fn font() -> bool {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *DONE.get_or_init(|| {
        for f in FONTS {
            if let Ok(bytes) = std::fs::read(f) {
                let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, leaked).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// Writes `stem.svg` and `stem.png`. Text needs a TrueType font (Debian's
/// fonts-dejavu-core); without one both are drawn without text and the returned note says so.
pub fn pck_plot(stem: &Path, title: &str, xlabel: &str, xr: (f64, f64), series: &[Series]) -> crate::Result<Option<String>> {
    plot(stem, &Axes { title, xlabel, ylabel: "PCK", xr, yr: (0.0, 1.0) }, series)
}

/// A line chart of any curves, as [`pck_plot`] writes it (`stem.svg` and `stem.png`).
pub fn line_plot(stem: &Path, title: &str, xlabel: &str, ylabel: &str, xr: (f64, f64), yr: (f64, f64), series: &[Series]) -> crate::Result<Option<String>> {
    plot(stem, &Axes { title, xlabel, ylabel, xr, yr }, series)
}

fn plot(stem: &Path, ax: &Axes, series: &[Series]) -> crate::Result<Option<String>> {
    let text_ok = font();
    let svg = stem.with_extension("svg");
    let mut text = String::new();
    draw(SVGBackend::with_string(&mut text, (720, 540)).into_drawing_area(), ax, series, text_ok).map_err(crate::Error::Plot)?;
    wildhand_io::write_atomic(&svg, text.as_bytes())?;
    let (w, h) = (720u32, 540u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    draw(BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area(), ax, series, text_ok).map_err(crate::Error::Plot)?;
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| crate::Error::Plot("bitmap size".into()))?;
    let mut png = vec![];
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).map_err(|e| crate::Error::Plot(e.to_string()))?;
    wildhand_io::write_atomic(&stem.with_extension("png"), &png)?;
    Ok((!text_ok).then(|| format!("no TrueType font found (looked for {}); the plots have no text: install fonts-dejavu-core", FONTS[0])))
}

/// A curve as CSV: `threshold,pck` lines under a header.
pub fn curve_csv(unit: &str, x: &[f64], y: &[f64]) -> String {
    let mut s = format!("threshold_{unit},pck\n");
    for (a, b) in x.iter().zip(y) {
        s.push_str(&format!("{a},{b}\n"));
    }
    s
}
