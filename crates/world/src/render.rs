//! Frames and GIFs (stub until the renderer lands).
/// Disc.
pub struct Disc { pub pos: [f64; 2], pub radius: f64, pub color: [f32; 3], pub alpha: f32, pub sight: Option<f64>, pub progress: Option<f64> }
/// Status.
pub struct SceneStatus;
/// Scene.
pub struct Scene { pub discs: Vec<Disc>, pub status: Option<SceneStatus> }
