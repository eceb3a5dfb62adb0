//! Saving the plots (or the whole window) as a PNG: egui's screenshot command delivers the next
//! rendered frame; the requested region is cut out and written atomically (a temporary file in
//! the same folder, then a rename), like the CSV export.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use eframe::egui;
use egui::{ColorImage, Rect};

/// How long to wait for the renderer to deliver the frame.
const TIMEOUT: Duration = Duration::from_secs(5);

/// A requested screenshot, until its frame arrives.
pub struct PngJob {
    pub path: PathBuf,
    /// The region in points (`None`: the whole window).
    pub region: Option<Rect>,
    pub pixels_per_point: f32,
    slot: Arc<Mutex<Option<Arc<ColorImage>>>>,
    requested_at: Instant,
}

/// What became of a job this frame.
pub enum PngOutcome {
    Pending,
    Written { path: PathBuf, size: [usize; 2] },
    Failed(String),
}

impl PngJob {
    /// Asks the integration for a screenshot of the next frame.
    pub fn request(ctx: &egui::Context, path: PathBuf, region: Option<Rect>) -> Self {
        let slot = Arc::new(Mutex::new(None));
        let deliver = slot.clone();
        let repaint = ctx.clone();
        ctx.request_screenshot(move |image| {
            if let Ok(mut slot) = deliver.lock() {
                *slot = Some(image);
            }
            repaint.request_repaint();
        });
        Self {
            path,
            region,
            pixels_per_point: ctx.pixels_per_point(),
            slot,
            requested_at: Instant::now(),
        }
    }

    /// Hands the job a frame directly (tests, which have no renderer).
    #[cfg(test)]
    pub fn deliver(&self, image: ColorImage) {
        *self.slot.lock().unwrap() = Some(Arc::new(image));
    }

    /// Writes the file once the frame is there.
    pub fn poll(&self) -> PngOutcome {
        let image = self.slot.lock().ok().and_then(|mut s| s.take());
        let Some(image) = image else {
            return if self.requested_at.elapsed() > TIMEOUT {
                PngOutcome::Failed("no frame arrived from the renderer".into())
            } else {
                PngOutcome::Pending
            };
        };
        let image = match self.region {
            Some(region) => image.region(&region, Some(self.pixels_per_point)),
            None => (*image).clone(),
        };
        match write_png(&self.path, &image) {
            Ok(()) => PngOutcome::Written {
                path: self.path.clone(),
                size: image.size,
            },
            Err(e) => PngOutcome::Failed(e.to_string()),
        }
    }
}

/// Writes `image` as an 8-bit RGBA PNG, atomically.
pub fn write_png(path: &Path, image: &ColorImage) -> std::io::Result<()> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let file = tempfile::NamedTempFile::new_in(folder)?;
    let [width, height] = image.size;
    let mut rgba = Vec::with_capacity(width * height * 4);
    for pixel in &image.pixels {
        rgba.extend_from_slice(&pixel.to_srgba_unmultiplied());
    }
    let to_io = |e: png::EncodingError| std::io::Error::other(e.to_string());
    {
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file.as_file()), width as u32, height as u32);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(to_io)?;
        writer.write_image_data(&rgba).map_err(to_io)?;
        writer.finish().map_err(to_io)?;
    }
    file.as_file().sync_all()?;
    file.persist(path).map_err(|e| e.error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui::Color32;

    #[test]
    fn a_region_is_cut_out_and_written_as_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plots.png");
        let mut image = ColorImage::filled([40, 30], Color32::BLACK);
        image[(10, 5)] = Color32::from_rgb(255, 0, 0);
        let job = PngJob {
            path: path.clone(),
            region: Some(Rect::from_min_size(egui::pos2(5.0, 2.5), egui::vec2(10.0, 5.0))),
            pixels_per_point: 2.0,
            slot: Arc::default(),
            requested_at: Instant::now(),
        };
        assert!(matches!(job.poll(), PngOutcome::Pending));
        job.deliver(image);
        let PngOutcome::Written { size, .. } = job.poll() else {
            panic!("not written")
        };
        assert_eq!(size, [20, 10], "points × 2 pixels per point");
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (20, 10));
        // The red pixel at (10, 5) of the window is at (0, 0) of the region.
        assert_eq!(&buf[..4], &[255, 0, 0, 255]);
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary file left"
        );
    }
}
