//! Frames and GIFs: draws the particle world as the original MPE viewer does, but without a window.
//!
//! The module knows nothing of the world's own types: callers turn entities into [`Disc`]s and hand
//! over a [`Scene`], so the renderer can be tested and reused on its own.

use std::borrow::Cow;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use tiny_skia::{Color, FillRule, LineCap, Paint, PathBuilder, Rect, Stroke, Transform};

/// The image type frames are drawn into (re-exported so callers need no tiny-skia dependency).
pub use tiny_skia::Pixmap;

/// The opacity the original viewer gives agents; landmarks are opaque.
pub const AGENT_ALPHA: f32 = 0.5;

/// Frame delay of a [`GifRecorder`] when callers have no better idea: 10 steps per second.
pub const DEFAULT_FRAME_DELAY_CS: u16 = 10;

/// Largest image side accepted, in pixels; far above any useful size, small enough to allocate.
pub const MAX_SIDE: u32 = 8192;

/// Sizes below are tuned for the default 700-pixel frame and scale with the image.
const REFERENCE_SIDE: f32 = 700.0;
const SIGHT_WIDTH: f32 = 1.5;
const SIGHT_ALPHA: f32 = 0.6;
const FIELD_GREY: f32 = 0.8;
const PROGRESS_RED: [f32; 3] = [0.85, 0.1, 0.1];
const PROGRESS_TRACK_ALPHA: f32 = 0.2;
const BAR_HEIGHT: f32 = 6.0;
const BAR_TRACK_GREY: f32 = 0.9;
const BAR_FILL_GREY: f32 = 0.3;
const OUTCOME_WIDTH: f32 = 10.0;
const OUTCOME_ALPHA: f32 = 0.85;
const WHITE: [f32; 3] = [1.0, 1.0, 1.0];

/// One round thing to draw (an agent or an animal/landmark), in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Disc {
    /// Centre in world coordinates.
    pub pos: [f64; 2],
    /// Radius in world units (the entity's `size`).
    pub radius: f64,
    /// Fill colour, RGB in 0..1.
    pub color: [f32; 3],
    /// Opacity in 0..1: [`AGENT_ALPHA`] for agents, 1 for landmarks.
    pub alpha: f32,
    /// Radius of a sight circle to outline in the disc's colour, in world units.
    pub sight: Option<f64>,
    /// Capture progress in 0..1, drawn as a red arc around the disc; nothing is drawn at 0.
    pub progress: Option<f64>,
}

impl Disc {
    /// An opaque disc, as the original draws a landmark.
    pub fn landmark(pos: [f64; 2], radius: f64, color: [f32; 3]) -> Self {
        Disc {
            pos,
            radius,
            color,
            alpha: 1.0,
            sight: None,
            progress: None,
        }
    }

    /// A half-transparent disc, as the original draws an agent.
    pub fn agent(pos: [f64; 2], radius: f64, color: [f32; 3]) -> Self {
        Disc {
            alpha: AGENT_ALPHA,
            ..Disc::landmark(pos, radius, color)
        }
    }

    /// The same disc with a sight circle of the given radius.
    pub fn with_sight(self, sight: f64) -> Self {
        Disc {
            sight: Some(sight),
            ..self
        }
    }

    /// The same disc with a capture progress arc (0..1).
    pub fn with_progress(self, progress: f64) -> Self {
        Disc {
            progress: Some(progress),
            ..self
        }
    }
}

/// How an episode ended, shown as a coloured border around the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// A pursuer caught its target (blue border).
    Caught,
    /// An animal was captured (red border, the colour of the capture arc).
    Captured,
}

impl Outcome {
    fn color(self) -> [f32; 3] {
        match self {
            Outcome::Caught => [0.2, 0.4, 0.95],
            Outcome::Captured => [0.9, 0.15, 0.15],
        }
    }
}

/// Where an episode stands: a bar along the top shows `step / max_steps`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SceneStatus {
    /// Steps taken so far.
    pub step: usize,
    /// Episode length; 0 shows a full bar.
    pub max_steps: usize,
    /// Set on the frame where the episode ended, if it ended by an event.
    pub outcome: Option<Outcome>,
}

/// Everything in one frame; discs are drawn in order, later ones on top.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// Entities to draw.
    pub discs: Vec<Disc>,
    /// Step bar and outcome border, if wanted.
    pub status: Option<SceneStatus>,
}

/// The fixed camera of the original: world `[-half_extent, half_extent]^2` fills the image, y up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Half the side of the world square shown.
    pub half_extent: f64,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            width: 700,
            height: 700,
            half_extent: 1.0,
        }
    }
}

impl Camera {
    /// Where a world point lands in the image, in pixels (x right, y down).
    pub fn to_pixel(&self, pos: [f64; 2]) -> [f32; 2] {
        let (sx, sy) = self.pixels_per_unit();
        [
            ((pos[0] + self.half_extent) * sx) as f32,
            ((self.half_extent - pos[1]) * sy) as f32,
        ]
    }

    fn pixels_per_unit(&self) -> (f64, f64) {
        let side = 2.0 * self.half_extent;
        (f64::from(self.width) / side, f64::from(self.height) / side)
    }

    /// Line widths follow the image size so small thumbnails keep their proportions.
    fn unit(&self) -> f32 {
        (self.width.min(self.height) as f32 / REFERENCE_SIDE).max(0.25)
    }

    fn check(&self) -> Result<(), RenderError> {
        let sides_ok =
            (1..=MAX_SIDE).contains(&self.width) && (1..=MAX_SIDE).contains(&self.height);
        if sides_ok && self.half_extent.is_finite() && self.half_extent > 0.0 {
            Ok(())
        } else {
            Err(RenderError::BadCamera {
                width: self.width,
                height: self.height,
                half_extent: self.half_extent,
            })
        }
    }
}

/// What can go wrong while drawing or saving frames.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The camera asks for an image that cannot be drawn.
    #[error(
        "cannot draw a {width}x{height} frame showing half extent {half_extent}; use 1 to {MAX_SIDE} pixels a side and a positive half extent"
    )]
    BadCamera {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
        /// Requested half extent.
        half_extent: f64,
    },
    /// The output file could not be created.
    #[error("cannot create {kind} at {}: {source}; make the folder first or pick another --out", path.display())]
    Create {
        /// "PNG" or "GIF".
        kind: &'static str,
        /// The file asked for.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// Writing to an opened output file failed.
    #[error("cannot write {kind} to {}: {source}; check free disk space and write permission", path.display())]
    Write {
        /// "PNG" or "GIF".
        kind: &'static str,
        /// The file being written.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// Nothing to draw.
    #[error("{what} must be at least 1 to make a GIF, got 0")]
    Empty {
        /// What there is none of (`episodes`).
        what: &'static str,
    },
    /// The GIF encoder refused a frame.
    #[error("cannot encode GIF {}: {source}; this is a bug in the renderer, please report it", path.display())]
    Gif {
        /// The file being written.
        path: PathBuf,
        /// What the encoder said.
        source: gif::EncodingError,
    },
}

/// Draws one frame: white field, discs with their sight circles and capture arcs, then the status.
pub fn render_frame(scene: &Scene, camera: &Camera) -> Result<Pixmap, RenderError> {
    camera.check()?;
    let mut pixmap = Pixmap::new(camera.width, camera.height).ok_or(RenderError::BadCamera {
        width: camera.width,
        height: camera.height,
        half_extent: camera.half_extent,
    })?;
    draw(scene, camera, &mut pixmap);
    Ok(pixmap)
}

/// Draws into a pixmap the caller already checked to be of the camera's size.
fn draw(scene: &Scene, camera: &Camera, pixmap: &mut Pixmap) {
    pixmap.fill(Color::WHITE);
    let unit = camera.unit();
    let (sx, sy) = camera.pixels_per_unit();
    let (w, h) = (camera.width as f32, camera.height as f32);
    let visible = |d: &Disc, reach: f64| {
        let [cx, cy] = camera.to_pixel(d.pos);
        let (rx, ry) = ((reach * sx) as f32, (reach * sy) as f32);
        d.pos[0].is_finite()
            && d.pos[1].is_finite()
            && d.radius.is_finite()
            && d.radius > 0.0
            && cx + rx >= 0.0
            && cx - rx <= w
            && cy + ry >= 0.0
            && cy - ry <= h
    };

    if camera.half_extent >= 1.0 - 1e-9 {
        draw_field_border(pixmap, camera, unit);
    }

    // Sight circles go under every disc so they never hide an entity.
    for d in &scene.discs {
        let sight = d
            .sight
            .filter(|s| s.is_finite() && *s > 0.0 && visible(d, *s));
        if let Some(sight) = sight {
            let rx = (sight * sx) as f32;
            let ry = (sight * sy) as f32;
            let path = ellipse(camera.to_pixel(d.pos), rx, ry);
            let stroke = Stroke {
                width: SIGHT_WIDTH * unit,
                ..Stroke::default()
            };
            if let Some(path) = path {
                let paint = paint(color(d.color, SIGHT_ALPHA));
                pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
            }
        }
    }

    for d in scene.discs.iter().filter(|d| visible(d, d.radius)) {
        let path = ellipse(
            camera.to_pixel(d.pos),
            (d.radius * sx) as f32,
            (d.radius * sy) as f32,
        );
        if let Some(path) = path {
            let paint = paint(color(d.color, d.alpha));
            pixmap.fill_path(
                &path,
                &paint,
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    for d in scene.discs.iter().filter(|d| visible(d, 2.0 * d.radius)) {
        if let Some(p) = d.progress.filter(|p| p.is_finite() && *p > 0.0) {
            draw_progress(pixmap, camera, d, p.min(1.0), unit);
        }
    }

    if let Some(status) = &scene.status {
        draw_status(pixmap, status, unit);
    }
}

fn draw_field_border(pixmap: &mut Pixmap, camera: &Camera, unit: f32) {
    let half = 0.5 * unit;
    let [l, t] = camera.to_pixel([-1.0, 1.0]);
    let [r, b] = camera.to_pixel([1.0, -1.0]);
    // At the default camera the field edge is the image edge; pull the line inside to keep it seen.
    let rect = Rect::from_ltrb(
        l.max(half),
        t.max(half),
        r.min(camera.width as f32 - half),
        b.min(camera.height as f32 - half),
    );
    if let Some(rect) = rect {
        let path = PathBuilder::from_rect(rect);
        let stroke = Stroke {
            width: unit,
            ..Stroke::default()
        };
        let paint = paint(color([FIELD_GREY; 3], 1.0));
        pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    }
}

/// A ring just outside the disc: a faint full track and, over it, a red arc clockwise from 12 o'clock.
fn draw_progress(pixmap: &mut Pixmap, camera: &Camera, d: &Disc, progress: f64, unit: f32) {
    let (sx, sy) = camera.pixels_per_unit();
    let (rx, ry) = ((d.radius * sx) as f32, (d.radius * sy) as f32);
    let ring = (0.35 * rx.min(ry)).clamp(3.0 * unit, 10.0 * unit);
    let gap = ring / 2.0 + unit;
    let centre = camera.to_pixel(d.pos);
    let stroke = Stroke {
        width: ring,
        line_cap: LineCap::Butt,
        ..Stroke::default()
    };
    let track = paint(color(PROGRESS_RED, PROGRESS_TRACK_ALPHA));
    if let Some(path) = ellipse(centre, rx + gap, ry + gap) {
        pixmap.stroke_path(&path, &track, &stroke, Transform::identity(), None);
    }
    if let Some(path) = arc(centre, rx + gap, ry + gap, progress) {
        let red = paint(color(PROGRESS_RED, 1.0));
        pixmap.stroke_path(&path, &red, &stroke, Transform::identity(), None);
    }
}

fn draw_status(pixmap: &mut Pixmap, status: &SceneStatus, unit: f32) {
    let (w, h) = (pixmap.width() as f32, pixmap.height() as f32);
    if let Some(outcome) = status.outcome {
        let inset = OUTCOME_WIDTH * unit / 2.0;
        if let Some(rect) = Rect::from_ltrb(inset, inset, w - inset, h - inset) {
            let path = PathBuilder::from_rect(rect);
            let stroke = Stroke {
                width: OUTCOME_WIDTH * unit,
                ..Stroke::default()
            };
            let paint = paint(color(outcome.color(), OUTCOME_ALPHA));
            pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
        }
    }
    let fraction = if status.max_steps == 0 {
        1.0
    } else {
        (status.step as f32 / status.max_steps as f32).min(1.0)
    };
    let bar = (BAR_HEIGHT * unit).min(h);
    if let Some(track) = Rect::from_ltrb(0.0, 0.0, w, bar) {
        let paint = paint(color([BAR_TRACK_GREY; 3], 1.0));
        pixmap.fill_rect(track, &paint, Transform::identity(), None);
    }
    if let Some(done) = Rect::from_ltrb(0.0, 0.0, w * fraction, bar) {
        let paint = paint(color([BAR_FILL_GREY; 3], 1.0));
        pixmap.fill_rect(done, &paint, Transform::identity(), None);
    }
}

fn ellipse(centre: [f32; 2], rx: f32, ry: f32) -> Option<tiny_skia::Path> {
    let [cx, cy] = centre;
    let rect = Rect::from_ltrb(cx - rx, cy - ry, cx + rx, cy + ry)?;
    let mut pb = PathBuilder::new();
    pb.push_oval(rect);
    pb.finish()
}

/// A polyline fine enough that its corners vanish under anti-aliasing at disc sizes.
fn arc(centre: [f32; 2], rx: f32, ry: f32, fraction: f64) -> Option<tiny_skia::Path> {
    let [cx, cy] = centre;
    let segments = (96.0 * fraction).ceil().max(2.0) as usize;
    let sweep = std::f64::consts::TAU * fraction;
    let mut pb = PathBuilder::new();
    for i in 0..=segments {
        // Screen y points down, so a growing angle from -90 degrees runs clockwise from the top.
        let theta = -std::f64::consts::FRAC_PI_2 + sweep * i as f64 / segments as f64;
        let x = cx + rx * theta.cos() as f32;
        let y = cy + ry * theta.sin() as f32;
        if i == 0 {
            pb.move_to(x, y);
        } else {
            pb.line_to(x, y);
        }
    }
    pb.finish()
}

fn paint(color: Color) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color(color);
    paint.anti_alias = true;
    paint
}

/// Clamps so that odd values from a caller dim or hide a disc instead of failing the frame.
fn color(rgb: [f32; 3], alpha: f32) -> Color {
    let unit = |v: f32| {
        if v.is_finite() {
            v.clamp(0.0, 1.0)
        } else {
            0.0
        }
    };
    Color::from_rgba(unit(rgb[0]), unit(rgb[1]), unit(rgb[2]), unit(alpha)).unwrap_or(Color::BLACK)
}

/// Saves a frame as a PNG file.
pub fn write_png(pixmap: &Pixmap, path: &Path) -> Result<(), RenderError> {
    let bytes = pixmap.encode_png().map_err(|e| RenderError::Write {
        kind: "PNG",
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(path, bytes).map_err(|source| RenderError::Create {
        kind: "PNG",
        path: path.to_path_buf(),
        source,
    })
}

/// Bits per channel of the colour lookup table: 32^3 entries, built once per GIF.
const LUT_BITS: u32 = 5;

type Rgb = [u8; 3];

fn to_rgb(c: [f32; 3]) -> Rgb {
    c.map(|v| {
        let v = if v.is_finite() {
            v.clamp(0.0, 1.0)
        } else {
            0.0
        };
        (v * 255.0).round() as u8
    })
}

/// `top` at opacity `alpha` over `below`, as source-over blending shows it.
fn over(top: [f32; 3], alpha: f32, below: [f32; 3]) -> [f32; 3] {
    let a = if alpha.is_finite() {
        alpha.clamp(0.0, 1.0)
    } else {
        0.0
    };
    [0, 1, 2].map(|k| top[k] * a + below[k] * (1.0 - a))
}

/// A palette made for the scene: exact entity colours, their anti-aliasing ramps towards white,
/// and a coarse colour cube so anything else still lands near its colour.
fn palette_for(scene: &Scene) -> Vec<Rgb> {
    let mut palette: Vec<Rgb> = Vec::with_capacity(256);
    let add = |palette: &mut Vec<Rgb>, c: [f32; 3]| {
        let c = to_rgb(c);
        let near = palette.iter().any(|p| distance(*p, c) < 8);
        if palette.len() < 256 && !near {
            palette.push(c);
        }
    };
    for k in 0..16 {
        let v = k as f32 / 15.0;
        add(&mut palette, [v; 3]);
    }
    let levels = [0.0, 0.25, 0.5, 0.75, 1.0];
    for r in levels {
        for g in levels {
            for b in levels {
                add(&mut palette, [r, g, b]);
            }
        }
    }
    for c in [
        [FIELD_GREY; 3],
        [BAR_TRACK_GREY; 3],
        [BAR_FILL_GREY; 3],
        PROGRESS_RED,
        over(PROGRESS_RED, PROGRESS_TRACK_ALPHA, WHITE),
        over(Outcome::Caught.color(), OUTCOME_ALPHA, WHITE),
        over(Outcome::Captured.color(), OUTCOME_ALPHA, WHITE),
    ] {
        add(&mut palette, c);
    }

    let mut seen: Vec<(Rgb, u8)> = Vec::new();
    let mut kinds: Vec<([f32; 3], f32)> = Vec::new();
    for d in &scene.discs {
        let key = (to_rgb(d.color), to_rgb([d.alpha; 3])[0]);
        if !seen.contains(&key) {
            seen.push(key);
            kinds.push((d.color, d.alpha));
        }
    }
    // Exact colours first: a disc on white, its sight circle, and a translucent disc over another.
    for &(c, a) in &kinds {
        add(&mut palette, over(c, a, WHITE));
        add(&mut palette, over(c, SIGHT_ALPHA, WHITE));
    }
    for &(top, alpha) in kinds.iter().filter(|(_, a)| *a < 1.0) {
        for &(below, below_alpha) in &kinds {
            add(
                &mut palette,
                over(top, alpha, over(below, below_alpha, WHITE)),
            );
        }
    }
    // Anti-aliased edges on white all lie on the line from white to the colour.
    let room = 256usize.saturating_sub(palette.len());
    let steps = (room / kinds.len().max(1)).clamp(2, 16);
    for &(c, _) in &kinds {
        for k in 1..steps {
            add(&mut palette, over(c, k as f32 / steps as f32, WHITE));
        }
    }
    palette
}

/// Weighted squared distance; green counts most, as the eye sees it.
fn distance(a: Rgb, b: Rgb) -> u32 {
    let d = |k: usize| u32::from(a[k].abs_diff(b[k]));
    2 * d(0) * d(0) + 4 * d(1) * d(1) + 3 * d(2) * d(2)
}

fn lut_index(r: u8, g: u8, b: u8) -> usize {
    let shift = 8 - LUT_BITS;
    (usize::from(r >> shift) << (2 * LUT_BITS))
        | (usize::from(g >> shift) << LUT_BITS)
        | usize::from(b >> shift)
}

/// Nearest palette entry for every cell of the colour cube, so a pixel costs one table read.
fn build_lut(palette: &[Rgb]) -> Vec<u8> {
    let cells = 1usize << LUT_BITS;
    let shift = 8 - LUT_BITS;
    let centre = |i: usize| ((i << shift) | (1 << (shift - 1))) as u8;
    let mut lut = vec![0u8; cells * cells * cells];
    for r in 0..cells {
        for g in 0..cells {
            for b in 0..cells {
                let c = [centre(r), centre(g), centre(b)];
                let best = palette
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, p)| distance(**p, c))
                    .map_or(0, |(i, _)| i);
                lut[(r << (2 * LUT_BITS)) | (g << LUT_BITS) | b] = best as u8;
            }
        }
    }
    lut
}

/// Animated GIF writer: frames added one by one, file finished on `finish`.
///
/// The palette is chosen from the first frame's discs, so every frame shares one global palette;
/// dropping the recorder without `finish` ends the file once a frame was added, but hides write
/// errors.
pub struct GifRecorder {
    path: PathBuf,
    camera: Camera,
    delay: u16,
    /// Held until the first frame, whose discs decide the palette.
    file: Option<BufWriter<File>>,
    encoder: Option<gif::Encoder<BufWriter<File>>>,
    lut: Vec<u8>,
    pixmap: Pixmap,
    indices: Vec<u8>,
}

impl GifRecorder {
    /// Creates the file now, so a bad path fails before any episode runs.
    pub fn new(path: &Path, camera: Camera, frame_delay_cs: u16) -> Result<Self, RenderError> {
        camera.check()?;
        let bad_camera = || RenderError::BadCamera {
            width: camera.width,
            height: camera.height,
            half_extent: camera.half_extent,
        };
        // GIF stores sides as u16; MAX_SIDE is below that, but say so where it matters.
        u16::try_from(camera.width).map_err(|_| bad_camera())?;
        u16::try_from(camera.height).map_err(|_| bad_camera())?;
        let pixmap = Pixmap::new(camera.width, camera.height).ok_or_else(bad_camera)?;
        let file = File::create(path).map_err(|source| RenderError::Create {
            kind: "GIF",
            path: path.to_path_buf(),
            source,
        })?;
        Ok(GifRecorder {
            path: path.to_path_buf(),
            camera,
            delay: frame_delay_cs,
            file: Some(BufWriter::new(file)),
            encoder: None,
            lut: Vec::new(),
            indices: vec![0; camera.width as usize * camera.height as usize],
            pixmap,
        })
    }

    /// Draws the scene and appends it as the next frame.
    pub fn add(&mut self, scene: &Scene) -> Result<(), RenderError> {
        draw(scene, &self.camera, &mut self.pixmap);
        if self.encoder.is_none() {
            self.open(scene)?;
        }
        for (index, px) in self
            .indices
            .iter_mut()
            .zip(self.pixmap.data().chunks_exact(4))
        {
            // Frames are drawn on opaque white, so premultiplied RGB is the plain colour.
            *index = self.lut[lut_index(px[0], px[1], px[2])];
        }
        let frame = gif::Frame {
            delay: self.delay,
            dispose: gif::DisposalMethod::Keep,
            width: self.camera.width as u16,
            height: self.camera.height as u16,
            buffer: Cow::Borrowed(&self.indices),
            ..gif::Frame::default()
        };
        let encoder = self.encoder.as_mut().ok_or_else(|| lost(&self.path))?;
        encoder
            .write_frame(&frame)
            .map_err(|e| gif_error(&self.path, e))
    }

    /// Writes the trailer and flushes; call it to learn whether the file is complete.
    pub fn finish(mut self) -> Result<(), RenderError> {
        if self.encoder.is_none() {
            self.open(&Scene::default())?;
        }
        let encoder = self.encoder.take().ok_or_else(|| lost(&self.path))?;
        let write_error = |source| RenderError::Write {
            kind: "GIF",
            path: self.path.clone(),
            source,
        };
        let mut out = encoder.into_inner().map_err(write_error)?;
        out.flush().map_err(write_error)
    }

    /// Starts the encoder with a palette fitted to the scene.
    fn open(&mut self, scene: &Scene) -> Result<(), RenderError> {
        let file = self.file.take().ok_or_else(|| lost(&self.path))?;
        let palette = palette_for(scene);
        self.lut = build_lut(&palette);
        let flat: Vec<u8> = palette.concat();
        let (w, h) = (self.camera.width as u16, self.camera.height as u16);
        let mut encoder =
            gif::Encoder::new(file, w, h, &flat).map_err(|e| gif_error(&self.path, e))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| gif_error(&self.path, e))?;
        self.encoder = Some(encoder);
        Ok(())
    }
}

/// The error for a recorder whose file went away with an earlier failure.
fn lost(path: &Path) -> RenderError {
    RenderError::Write {
        kind: "GIF",
        path: path.to_path_buf(),
        source: io::Error::other("an earlier write to this GIF failed"),
    }
}

fn gif_error(path: &Path, error: gif::EncodingError) -> RenderError {
    match error {
        gif::EncodingError::Io(source) => RenderError::Write {
            kind: "GIF",
            path: path.to_path_buf(),
            source,
        },
        other => RenderError::Gif {
            path: path.to_path_buf(),
            source: other,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const POACHER: [f32; 3] = [0.85, 0.35, 0.35];
    const RANGER: [f32; 3] = [0.35, 0.35, 0.85];
    const UAV: [f32; 3] = [0.35, 0.85, 0.35];
    const ANIMAL: [f32; 3] = [0.5, 0.5, 0.5];

    /// A ranger/poacher-like scene; `t` moves the agents so GIF frames differ.
    fn sample_scene(t: f64) -> Scene {
        let mut discs = vec![
            Disc::agent([-0.3 + 0.02 * t, 0.2], 0.075, POACHER).with_sight(0.3),
            Disc::agent([0.3 - 0.02 * t, -0.1], 0.075, RANGER).with_sight(0.3),
            Disc::agent([0.0, 0.4 - 0.02 * t], 0.05, UAV).with_sight(0.5),
        ];
        for k in 0..8 {
            let angle = std::f64::consts::TAU * k as f64 / 8.0;
            let animal = Disc::landmark([0.7 * angle.cos(), 0.7 * angle.sin()], 0.06, ANIMAL);
            discs.push(if k == 1 {
                animal.with_progress(0.6)
            } else {
                animal
            });
        }
        Scene {
            discs,
            status: Some(SceneStatus {
                step: 20 + t as usize,
                max_steps: 50,
                outcome: None,
            }),
        }
    }

    fn rgb(pixmap: &Pixmap, x: u32, y: u32) -> [u8; 3] {
        let c = pixmap
            .pixel(x, y)
            .expect("pixel inside the image")
            .demultiply();
        [c.red(), c.green(), c.blue()]
    }

    /// The default camera's frame of `discs` alone (no status bar).
    fn frame_of(discs: Vec<Disc>) -> Pixmap {
        let scene = Scene {
            discs,
            status: None,
        };
        render_frame(&scene, &Camera::default()).expect("frame")
    }

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("maddpg-render-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    #[test]
    fn red_disc_lands_where_the_original_camera_puts_it() {
        let scene = Scene {
            discs: vec![Disc::landmark([0.5, 0.5], 0.1, [1.0, 0.0, 0.0])],
            status: None,
        };
        let camera = Camera::default();
        assert_eq!(camera.to_pixel([0.5, 0.5]), [525.0, 175.0]);
        let frame = render_frame(&scene, &camera).expect("frame");
        assert_eq!((frame.width(), frame.height()), (700, 700));
        assert_eq!(rgb(&frame, 525, 175), [255, 0, 0]);
        // Radius 0.1 is 35 px: just inside is red, just outside white.
        assert_eq!(rgb(&frame, 525 + 33, 175), [255, 0, 0]);
        assert_eq!(rgb(&frame, 525 + 37, 175), [255, 255, 255]);
        assert_eq!(rgb(&frame, 175, 525), [255, 255, 255]);
        assert_eq!(rgb(&frame, 690, 690), [255, 255, 255]);
    }

    #[test]
    fn agents_are_half_transparent() {
        let frame = frame_of(vec![Disc::agent([0.0, 0.0], 0.1, [0.0, 0.0, 1.0])]);
        let [r, g, b] = rgb(&frame, 350, 350);
        assert!(
            (120..=135).contains(&r) && (120..=135).contains(&g) && b == 255,
            "{r} {g} {b}"
        );
    }

    #[test]
    fn sight_circle_is_outlined_at_its_radius_only() {
        let frame = frame_of(vec![Disc::agent([0.0, 0.0], 0.05, RANGER).with_sight(0.3)]);
        // 0.3 world units is 105 px from the centre (350, 350).
        for (x, y) in [(455, 350), (245, 350), (350, 245), (350, 455)] {
            let [r, g, b] = rgb(&frame, x, y);
            assert!(
                r < 230 && r == g && b > r + 30,
                "no outline at ({x},{y}): {r} {g} {b}"
            );
        }
        assert_eq!(rgb(&frame, 420, 350), [255, 255, 255]);
        assert_eq!(rgb(&frame, 470, 350), [255, 255, 255]);
    }

    #[test]
    fn capture_progress_arc_runs_clockwise_from_the_top() {
        let frame = frame_of(vec![
            Disc::landmark([0.0, 0.0], 0.06, ANIMAL).with_progress(0.6),
        ]);
        // The disc is 21 px; the ring spans about 22 to 29 px out.
        let ring = 27;
        let strong_red = |[r, g, b]: [u8; 3]| r > 180 && g < 80 && b < 80;
        assert!(strong_red(rgb(&frame, 350 + ring, 350)), "3 o'clock");
        assert!(strong_red(rgb(&frame, 350, 350 + ring)), "6 o'clock");
        assert!(
            !strong_red(rgb(&frame, 350 - ring, 350)),
            "9 o'clock is past 0.6"
        );
        assert_eq!(rgb(&frame, 350, 350), to_rgb(ANIMAL));
    }

    #[test]
    fn status_bar_and_outcome_border_show() {
        let scene = Scene {
            discs: Vec::new(),
            status: Some(SceneStatus {
                step: 25,
                max_steps: 50,
                outcome: Some(Outcome::Captured),
            }),
        };
        let frame = render_frame(&scene, &Camera::default()).expect("frame");
        assert!(rgb(&frame, 100, 2)[0] < 100, "done part of the bar is dark");
        assert!(rgb(&frame, 600, 2)[0] > 200, "rest of the bar is light");
        let [r, g, b] = rgb(&frame, 3, 350);
        assert!(r > 200 && g < 100 && b < 100, "red border: {r} {g} {b}");
        assert_eq!(rgb(&frame, 350, 350), [255, 255, 255]);
    }

    #[test]
    fn odd_inputs_give_errors_or_are_skipped_not_panics() {
        for camera in [
            Camera {
                width: 0,
                ..Camera::default()
            },
            Camera {
                height: MAX_SIDE + 1,
                ..Camera::default()
            },
            Camera {
                half_extent: 0.0,
                ..Camera::default()
            },
            Camera {
                half_extent: f64::NAN,
                ..Camera::default()
            },
        ] {
            let err = render_frame(&Scene::default(), &camera).expect_err("bad camera");
            assert!(err.to_string().contains("cannot draw"), "{err}");
        }
        let scene = Scene {
            discs: vec![
                Disc::agent([f64::NAN, 0.0], 0.1, [1.0, 0.0, 0.0]),
                Disc::agent([0.0, 0.0], -1.0, [1.0, 0.0, 0.0]),
                Disc::agent([1e300, 0.0], 1e300, [1.0, 0.0, 0.0]),
                Disc::agent([0.0, 0.0], 1e6, [1.0, 0.0, 0.0])
                    .with_sight(1e7)
                    .with_progress(0.5),
                Disc {
                    alpha: f32::NAN,
                    color: [f32::INFINITY, -3.0, 2.0],
                    sight: Some(f64::INFINITY),
                    progress: Some(f64::NAN),
                    ..Disc::landmark([0.0, 0.0], 0.1, ANIMAL)
                },
            ],
            status: Some(SceneStatus {
                step: 9,
                max_steps: 0,
                outcome: None,
            }),
        };
        render_frame(&scene, &Camera::default()).expect("odd discs still draw");
        render_frame(
            &scene,
            &Camera {
                width: 1,
                height: 1,
                half_extent: 1.0,
            },
        )
        .expect("1x1");
    }

    #[test]
    fn gif_of_three_frames_decodes_back() {
        let dir = scratch_dir("gif3");
        let path = dir.join("ep.gif");
        let mut recorder = GifRecorder::new(&path, Camera::default(), 7).expect("recorder");
        for t in 0..3 {
            let mut scene = sample_scene(f64::from(t));
            scene
                .discs
                .push(Disc::landmark([0.5, 0.5], 0.1, [1.0, 0.0, 0.0]));
            recorder.add(&scene).expect("frame");
        }
        recorder.finish().expect("finish");

        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let file = File::open(&path).expect("gif exists");
        let mut decoder = options.read_info(file).expect("gif header");
        assert_eq!((decoder.width(), decoder.height()), (700, 700));
        assert_eq!(decoder.repeat(), gif::Repeat::Infinite);
        let mut frames = 0;
        while let Some(frame) = decoder.read_next_frame().expect("gif frame") {
            assert_eq!((frame.width, frame.height), (700, 700));
            assert_eq!(frame.delay, 7);
            let px = |x: usize, y: usize| {
                let i = (y * 700 + x) * 4;
                [frame.buffer[i], frame.buffer[i + 1], frame.buffer[i + 2]]
            };
            assert_eq!(px(525, 175), [255, 0, 0]);
            assert_eq!(px(690, 690), [255, 255, 255]);
            assert_eq!(px(350, 350), [255, 255, 255]);
            frames += 1;
        }
        assert_eq!(frames, 3);
        std::fs::remove_dir_all(dir).expect("cleanup");
    }

    #[test]
    fn gif_without_frames_is_still_a_gif() {
        let dir = scratch_dir("gif0");
        let path = dir.join("empty.gif");
        GifRecorder::new(&path, Camera::default(), DEFAULT_FRAME_DELAY_CS)
            .expect("recorder")
            .finish()
            .expect("finish");
        let decoder = gif::DecodeOptions::new()
            .read_info(File::open(&path).expect("gif exists"))
            .expect("gif header");
        assert_eq!(decoder.width(), 700);
        std::fs::remove_dir_all(dir).expect("cleanup");
    }

    #[test]
    fn bad_paths_give_errors_naming_the_path() {
        let missing = std::env::temp_dir()
            .join(format!("maddpg-render-missing-{}", std::process::id()))
            .join("runs")
            .join("ep.gif");
        let err = GifRecorder::new(&missing, Camera::default(), 10)
            .err()
            .expect("a missing folder fails");
        let text = err.to_string();
        assert!(text.starts_with("cannot create GIF at "), "{text}");
        assert!(text.contains(&missing.display().to_string()), "{text}");
        assert!(text.contains("make the folder first"), "{text}");

        let png = missing.with_extension("png");
        let frame = render_frame(&Scene::default(), &Camera::default()).expect("frame");
        let text = write_png(&frame, &png)
            .expect_err("missing folder")
            .to_string();
        assert!(text.contains(&png.display().to_string()), "{text}");
    }

    #[test]
    fn png_decodes_to_the_frame() {
        let frame = render_frame(&sample_scene(0.0), &Camera::default()).expect("frame");
        let dir = scratch_dir("png");
        let path = dir.join("frame.png");
        write_png(&frame, &path).expect("png");
        let back = Pixmap::load_png(&path).expect("png decodes");
        std::fs::remove_dir_all(dir).expect("cleanup");
        assert_eq!((back.width(), back.height()), (700, 700));
        assert_eq!(back.data(), frame.data());
    }

    /// Writes the sample frame and GIF: `cargo test -p maddpg-world render -- --ignored`.
    #[test]
    #[ignore = "writes sample files into the temp dir for a person to look at"]
    fn write_samples() {
        let dir = std::env::temp_dir();
        let camera = Camera::default();
        let frame = render_frame(&sample_scene(0.0), &camera).expect("frame");
        write_png(&frame, &dir.join("render-sample.png")).expect("png");
        let mut recorder = GifRecorder::new(
            &dir.join("render-sample.gif"),
            camera,
            DEFAULT_FRAME_DELAY_CS,
        )
        .expect("gif");
        for t in 0..30 {
            let mut scene = sample_scene(f64::from(t));
            if let Some(d) = scene.discs.get_mut(4) {
                d.progress = Some((0.6 + f64::from(t) / 30.0).min(1.0));
            }
            if let (29, Some(status)) = (t, &mut scene.status) {
                status.outcome = Some(Outcome::Captured);
            }
            recorder.add(&scene).expect("frame");
        }
        recorder.finish().expect("finish");
    }
}
