//! The desktop tool (eframe/egui). Lives in the binary: the library knows nothing of egui.
//!
//! - [`app`]: settings, the frame, and the actions panels return.
//! - [`panels`]: one file per panel (plots, tuning, hand views, metrics, link, fit windows, …).
//! - [`presets`]: the preset list and its files.
//! - the session's samples, columnar, with min/max decimation for drawing, are
//!   [`handoff::eval::history`].
//! - [`measure`]: the timed measurement runs behind `HANDOFF_MEASURE`.
//! - [`frame_stats`]: the frame rate and UI time.
//!
//! The control loop runs on its own thread ([`handoff::runtime`]); the GUI only sends commands
//! and reads samples.

use eframe::egui;
mod app;
mod background_search;
mod file_dialog;
mod frame_stats;
mod measure;
mod panels;
mod png_export;
mod presets;

#[cfg(test)]
mod compare_tests;
#[cfg(test)]
mod fit_tests;
#[cfg(test)]
mod tests;

use std::path::PathBuf;

use handoff::params::Preset;
use panels::compare::Compared;

pub use app::{HandoffApp, Settings};

/// What the command line passes to the GUI.
#[derive(Clone, Debug, Default)]
pub struct LaunchOptions {
    /// A preset to open instead of the paper's.
    pub preset: Option<PathBuf>,
}

/// The preset to start with: the command line's, else the last one used, else the paper's.
fn initial_preset(options: &LaunchOptions, settings: &Settings) -> anyhow::Result<(Preset, String, Option<String>)> {
    if let Some(path) = &options.preset {
        // An explicit preset that fails is an error of the command line.
        let preset = Preset::load(path)?;
        return Ok((preset, path.display().to_string(), None));
    }
    if let Some(path) = &settings.last_preset_path {
        match Preset::load(path) {
            Ok(preset) => return Ok((preset, path.display().to_string(), None)),
            Err(e) => {
                return Ok((
                    Preset::paper(),
                    "presets/paper.json (built in)".into(),
                    Some(format!("last preset not loaded, using the paper's: {e}")),
                ));
            }
        }
    }
    Ok((Preset::paper(), "presets/paper.json (built in)".into(), None))
}

/// The renderer: `HANDOFF_RENDERER=wgpu` (a build with `--features wgpu`) or `glow` (OpenGL);
/// glow by default.
fn renderer_from_env() -> anyhow::Result<eframe::Renderer> {
    match std::env::var("HANDOFF_RENDERER").as_deref() {
        Err(_) | Ok("") | Ok("glow") => Ok(eframe::Renderer::Glow),
        #[cfg(feature = "wgpu")]
        Ok("wgpu") => Ok(eframe::Renderer::Wgpu),
        #[cfg(not(feature = "wgpu"))]
        Ok("wgpu") => anyhow::bail!("HANDOFF_RENDERER=wgpu: this build has no wgpu (build it with `--features wgpu`)"),
        Ok(other) => anyhow::bail!("HANDOFF_RENDERER: `{other}` is neither `glow` nor `wgpu`"),
    }
}

/// A demo to start with, from `HANDOFF_DEMO=exp1|exp2|exp3|compare|interactive` followed by
/// compared runs, each after a `+` (`vac`, `force-position`, `paper`, `extended`): for the
/// screenshots and measurements, the window opens on default settings and plays the
/// experiment, or the interactive gantry, compared with those runs (`compare` brings its own).
fn demo_from_env() -> anyhow::Result<Option<(Option<&'static str>, Vec<Compared>)>> {
    let Ok(text) = std::env::var("HANDOFF_DEMO") else {
        return Ok(None);
    };
    let mut parts = text.split('+');
    let scenario = match parts.next().unwrap_or_default() {
        "exp1" => Some("exp1.json"),
        "exp2" => Some("exp2.json"),
        "exp3" => Some("exp3.json"),
        "compare" => Some(panels::demo::COMPARE_DEMO.id),
        "interactive" => None,
        other => anyhow::bail!("HANDOFF_DEMO: `{other}` is none of exp1, exp2, exp3, compare, interactive"),
    };
    let compared = parts
        .map(|name| {
            Compared::parse(name).ok_or_else(|| {
                anyhow::anyhow!("HANDOFF_DEMO: compared run `{name}` is none of vac, force-position, paper, extended")
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(Some((scenario, compared)))
}

/// Tells glibc's allocator to keep freed memory rather than hand it back at once. A software GL
/// renderer (llvmpipe) allocates and frees its vertex and bin buffers every frame; with glibc's
/// defaults (trim above 128 KiB) that is ~37 `brk` calls per frame, each fresh page faulted in and
/// zeroed by the kernel, whose page-fault and TLB-shootdown work also delayed the control
/// thread's wake-ups. Measured at 1400×900 with compare mode: 13 → 26–34 fps.
fn keep_freed_memory_in_the_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets glibc allocator parameters (under its own lock); no memory is
    // touched. Called at the window's start, before the control and renderer threads exist.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
        libc::mallopt(libc::M_TOP_PAD, 16 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
}

/// Whether OpenGL draws on the CPU (Mesa's llvmpipe or softpipe, as under Xvfb or on a machine
/// without a GPU driver): there every fragment costs CPU time the window shares with the
/// control thread.
fn is_software_renderer(gl: &eframe::glow::Context) -> bool {
    use eframe::glow::HasContext as _;
    // SAFETY: a plain query of a string of the context eframe made current for this thread.
    let renderer = unsafe { gl.get_parameter_string(eframe::glow::RENDERER) }.to_lowercase();
    ["llvmpipe", "softpipe", "swrast"]
        .iter()
        .any(|name| renderer.contains(name))
}

/// `HANDOFF_FEATHERING=on|off`: egui's anti-aliasing of shapes (a feathered edge a pixel wide
/// on every line, circle and rounded corner). Unset: on, except on a software renderer, where
/// the plots' feathered lines cost about a third of a frame's rasterising (docs/gui.md
/// "Measured") and their jagged edges are the price of 30 fps.
fn feathering_from_env() -> anyhow::Result<Option<bool>> {
    match std::env::var("HANDOFF_FEATHERING").ok().as_deref() {
        None => Ok(None),
        Some("on") => Ok(Some(true)),
        Some("off") => Ok(Some(false)),
        Some(other) => anyhow::bail!("HANDOFF_FEATHERING: `{other}` is neither on nor off"),
    }
}

/// Opens the window and runs until it is closed.
pub fn run(options: LaunchOptions) -> anyhow::Result<()> {
    keep_freed_memory_in_the_heap();
    let measure = std::env::var("HANDOFF_MEASURE").ok();
    let measurement = measure.as_deref().map(measure::Measurement::parse).transpose()?;
    let measure_size = std::env::var("HANDOFF_MEASURE_SIZE")
        .ok()
        .as_deref()
        .map(measure::parse_size)
        .transpose()?;
    let demo = demo_from_env()?;
    let renderer = renderer_from_env()?;
    let native_options = eframe::NativeOptions {
        renderer,
        viewport: egui::ViewportBuilder::default()
            .with_title("Handoff")
            .with_inner_size([1400.0, 900.0])
            .with_min_inner_size([900.0, 600.0]),
        persist_window: true,
        // egui's dithering adds noise arithmetic to every fragment, which a software renderer
        // (llvmpipe) pays per pixel per frame: 113 → 65 ms of CPU per frame at 1400×900 with
        // compare mode. The theme is flat colours, where there is no banding to hide.
        dithering: false,
        ..Default::default()
    };
    eframe::run_native(
        "Handoff",
        native_options,
        Box::new(move |cc| {
            let software = cc.gl.as_deref().is_some_and(is_software_renderer);
            let feathering = feathering_from_env()?.unwrap_or(!software);
            cc.egui_ctx.tessellation_options_mut(|o| o.feathering = feathering);
            let settings: Settings = if measurement.is_some() || demo.is_some() {
                Settings::default()
            } else {
                cc.storage
                    .and_then(|s| eframe::get_value(s, eframe::APP_KEY))
                    .unwrap_or_default()
            };
            let (preset, source, warning) = initial_preset(&options, &settings)?;
            let mut settings = settings;
            if let Some(path) = &options.preset {
                // The path field shows the preset that runs, not the one of the last session.
                settings.preset_path_field = path.display().to_string();
                settings.last_preset_path = Some(path.clone());
            }
            let mut app = HandoffApp::new(settings, preset, source, true)?;
            if let Some(warning) = warning {
                app.message = Some(app::Message::new(warning, true));
            }
            if let Some((scenario, compared)) = demo {
                app.apply(app::Action::SetCompare(compared));
                if let Some(scenario) = scenario {
                    app.apply(app::Action::StartDemo(scenario));
                }
            }
            Ok(Box::new(measure::Measured::new(app, measurement, measure_size)))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the window could not open: {e}"))
}

/// `value` as it shows with `decimals` digits, without a minus on a zero: −0.004 kg shows
/// "0.00 kg", not "-0.00 kg".
pub fn without_negative_zero(value: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    if (value * scale).round() == 0.0 { 0.0 } else { value }
}

/// Text for the window's fonts, which have no combining circumflex (U+0302, the hat of an
/// estimate): a letter with a precomposed hatted form gets it (`ŷ`); any other hatted symbol
/// keeps its letters and says what the hat meant after it: `F̂_en` → `F_en (est.)`, and the
/// paper's variable damping `B̂_d` → `B_d (variable)`.
pub fn hats(text: &str) -> std::borrow::Cow<'_, str> {
    const HAT: char = '\u{302}';
    if !text.contains(HAT) {
        return text.into();
    }
    let mut out = String::with_capacity(text.len() + 16);
    let mut chars = text.chars().peekable();
    // Inside a hatted symbol that has no precomposed form: "(est.)" follows its last character.
    let mut open = false;
    let mut symbol_start = 0;
    let close = |out: &mut String, start: usize| {
        let meaning = if &out[start..] == "B_d" {
            " (variable)"
        } else {
            " (est.)"
        };
        out.push_str(meaning);
    };
    while let Some(c) = chars.next() {
        if chars.peek() == Some(&HAT) {
            chars.next();
            match precomposed(c) {
                Some(p) if !open => out.push(p),
                _ => {
                    if !open {
                        symbol_start = out.len();
                    }
                    out.push(c);
                    open = true;
                }
            }
            continue;
        }
        let in_symbol = c.is_alphanumeric() || c == '_';
        if open && !in_symbol {
            close(&mut out, symbol_start);
            open = false;
        }
        out.push(c);
    }
    if open {
        close(&mut out, symbol_start);
    }
    out.into()
}

/// The precomposed letter with a circumflex, where Unicode has one.
fn precomposed(c: char) -> Option<char> {
    let pairs = [
        ('A', 'Â'),
        ('a', 'â'),
        ('C', 'Ĉ'),
        ('c', 'ĉ'),
        ('E', 'Ê'),
        ('e', 'ê'),
        ('G', 'Ĝ'),
        ('g', 'ĝ'),
        ('H', 'Ĥ'),
        ('h', 'ĥ'),
        ('I', 'Î'),
        ('i', 'î'),
        ('J', 'Ĵ'),
        ('j', 'ĵ'),
        ('O', 'Ô'),
        ('o', 'ô'),
        ('S', 'Ŝ'),
        ('s', 'ŝ'),
        ('U', 'Û'),
        ('u', 'û'),
        ('W', 'Ŵ'),
        ('w', 'ŵ'),
        ('Y', 'Ŷ'),
        ('y', 'ŷ'),
        ('Z', 'Ẑ'),
        ('z', 'ẑ'),
    ];
    pairs.iter().find(|(base, _)| *base == c).map(|&(_, p)| p)
}

#[cfg(test)]
mod hat_tests {
    use super::hats;

    #[test]
    fn hatted_symbols_the_fonts_cannot_draw_say_est_and_precomposed_ones_keep_their_hat() {
        assert_eq!(hats("F̂_en = F̂_ext − F_h"), "F_en (est.) = F_ext (est.) − F_h");
        assert_eq!(hats("|F_d + F̂_en|"), "|F_d + F_en (est.)|");
        assert_eq!(hats("keeps B̂_d positive"), "keeps B_d (variable) positive");
        assert_eq!(hats("M̂"), "M (est.)");
        assert_eq!(hats("ŷ and ĉ"), "ŷ and ĉ");
        assert_eq!(hats("no hats here"), "no hats here");
        assert!(!hats("f̂_c, b̂").contains('\u{302}'));
    }
}

#[cfg(test)]
mod display_tests {
    #[test]
    fn a_value_that_shows_as_zero_shows_without_a_minus() {
        assert_eq!(format!("{:.2}", super::without_negative_zero(-0.004, 2)), "0.00");
        assert_eq!(format!("{:+.1}", super::without_negative_zero(-0.04, 1)), "+0.0");
        assert_eq!(format!("{:.2}", super::without_negative_zero(-0.006, 2)), "-0.01");
        assert_eq!(super::without_negative_zero(-17.2, 1), -17.2);
    }
}
