//! The plain geometry of one picture ([`Drawing`]): shafts as tubes, annular bodies, balls,
//! labels, orbit panels, the spectrum panel and its waterfall, the scale bar and the overlay
//! text. World coordinates are metres (deflections exaggerated); orbit and spectrum values
//! are µm; frequencies Hz.

/// A shaft drawn as a tube along a centreline.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tube {
    /// Centreline points, world m.
    pub points: Vec<[f32; 3]>,
    /// Radius at each point, m.
    pub radius: Vec<f32>,
    /// Colour (linear RGB, alpha).
    pub color: [f32; 4],
    /// Rotation angle of the shaft, rad (the renderer draws stripes that turn with it).
    pub spin: f32,
    /// Drawn see-through (an outer spool around an inner one).
    pub translucent: bool,
}

/// An annular body: a disk, a joint flange or a bearing race.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Annulus {
    /// Centre, world m.
    pub center: [f32; 3],
    /// Unit axis.
    pub axis: [f32; 3],
    /// Inner radius, m.
    pub inner_radius: f32,
    /// Outer radius, m.
    pub outer_radius: f32,
    /// Axial thickness, m.
    pub thickness: f32,
    /// Colour (linear RGB, alpha).
    pub color: [f32; 4],
    /// Rotation angle, rad (stripes), or `None` for a body drawn plain.
    pub spin: Option<f32>,
}

/// A sphere (a bearing ball).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ball {
    /// Centre, world m.
    pub center: [f32; 3],
    /// Radius, m.
    pub radius: f32,
    /// Colour (linear RGB, alpha).
    pub color: [f32; 4],
}

/// A label attached to a point of the 3D scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Label3d {
    /// Text.
    pub text: String,
    /// Anchor, world m.
    pub at: [f32; 3],
}

/// One orbit panel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OrbitPanel {
    /// Title, e.g. `disk 1 (LP:3)`.
    pub title: String,
    /// Trail `(x, y)`, µm, oldest first.
    pub points: Vec<[f32; 2]>,
    /// Once-per-revolution positions of the node's own rotor, µm, oldest first.
    pub markers: Vec<[f32; 2]>,
    /// Half width of the panel's axes, µm.
    pub half_range: f32,
    /// Largest radius along the trail, µm.
    pub peak: f32,
    /// Colour of the node's rotor (linear RGB, alpha).
    pub color: [f32; 4],
}

/// A frequency line in the spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct FreqMarker {
    /// Short label: `fL`, `2fH`, `fH+fL`, `BP1`, ...
    pub label: String,
    /// Frequency, Hz (negative: backward whirl, in a full spectrum).
    pub freq_hz: f32,
}

/// The spectrum panel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpectrumPanel {
    /// Title.
    pub title: String,
    /// Bin frequencies, Hz, ascending.
    pub freq_hz: Vec<f32>,
    /// Amplitudes, µm.
    pub amplitude_um: Vec<f32>,
    /// Frequency axis range, Hz.
    pub f_range_hz: [f32; 2],
    /// Excitation lines.
    pub markers: Vec<FreqMarker>,
    /// Whether the window is full yet (otherwise the panel says it is filling).
    pub ready: bool,
    /// Past spectra on the same bins, oldest first (empty unless the waterfall is on).
    pub waterfall: Vec<WaterfallRow>,
}

/// One row of the waterfall.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WaterfallRow {
    /// Time, s.
    pub time_s: f32,
    /// Reference speed then, rpm.
    pub rpm: f32,
    /// Amplitudes on [`SpectrumPanel::freq_hz`], µm.
    pub amplitude_um: Vec<f32>,
}

/// Simulated time between waterfall rows, s.
pub const WATERFALL_INTERVAL: f64 = 0.05;
/// Rows in the waterfall.
pub const WATERFALL_ROWS: usize = 60;

/// A vertical scale bar in the 3D view: its two ends (world m) and what length it shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleBar {
    /// Lower end, world m.
    pub from: [f32; 3],
    /// Upper end, world m.
    pub to: [f32; 3],
    /// Its meaning, e.g. `20 µm`.
    pub label: String,
}

/// Everything one picture shows, in plain numbers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Drawing {
    /// Shafts.
    pub tubes: Vec<Tube>,
    /// Disks, joint flanges and bearing races.
    pub bodies: Vec<Annulus>,
    /// Bearing balls.
    pub balls: Vec<Ball>,
    /// Names of the parts (shown in teaching mode).
    pub labels: Vec<Label3d>,
    /// Orbit panels.
    pub orbits: Vec<OrbitPanel>,
    /// The spectrum panel.
    pub spectrum: SpectrumPanel,
    /// Text overlay lines.
    pub overlay: Vec<String>,
    /// The deflection scale bar.
    pub scale_bar: Option<ScaleBar>,
    /// Bounds of the undeflected scene, world m (for the camera).
    pub bounds: [[f32; 3]; 2],
}
