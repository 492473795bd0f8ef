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

/// A tracked mode in the Campbell panel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CampbellBranch {
    /// Mode number (by frequency at the first speed).
    pub mode: usize,
    /// `(reference speed rpm, natural frequency Hz)` at each speed of the diagram.
    pub points: Vec<[f32; 2]>,
    /// Whether the mode whirls backward at each point (drawn dashed).
    pub backward: Vec<bool>,
}

/// An excitation line in the Campbell panel, from the origin to `to`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CampbellLine {
    /// Label, e.g. `1x LP`.
    pub label: String,
    /// Where the line leaves the panel: `(rpm, Hz)`.
    pub to: [f32; 2],
    /// The rotor whose multiple it is (its colour); `None` for a ball-pass line.
    pub rotor: Option<usize>,
    /// Whether it is a 1× line.
    pub synchronous: bool,
}

/// A critical speed in the Campbell panel: where a mode meets an excitation line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CriticalMark {
    /// Reference speed, rpm.
    pub rpm: f32,
    /// Frequency, Hz.
    pub hz: f32,
    /// Whether the spool's unbalance excites it (drawn prominent).
    pub excited: bool,
    /// Its number among the excited critical speeds, by speed.
    pub number: Option<usize>,
    /// Whether the speed is inside its band now.
    pub active: bool,
}

/// The Campbell panel: modes against speed, the excitation lines, the critical speeds and the
/// current speed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CampbellPanel {
    /// Title.
    pub title: String,
    /// Speed axis label (the reference rotor named).
    pub x_label: String,
    /// Speed axis range, rpm.
    pub rpm_range: [f32; 2],
    /// Frequency axis range, Hz.
    pub hz_range: [f32; 2],
    /// Tracked modes.
    pub branches: Vec<CampbellBranch>,
    /// Excitation lines.
    pub lines: Vec<CampbellLine>,
    /// Critical speeds.
    pub criticals: Vec<CriticalMark>,
    /// The current reference speed, rpm.
    pub current_rpm: f32,
    /// Where the current speed meets each line, `(rpm, Hz)`, in the order of `lines`.
    pub current_points: Vec<[f32; 2]>,
}

/// A mode shape drawn as a translucent ghost around the shafts, turning at the mode's
/// natural frequency: the mode being crossed, or one chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeGhost {
    /// What it is, e.g. `mode 2, forward on HP, 30.3 Hz`.
    pub title: String,
    /// Natural frequency it turns at, Hz.
    pub freq_hz: f64,
    /// The mode shape over every DOF, normalised to a largest rotor-node translation of 1
    /// (as `modes --shapes` gives it).
    pub shape: Vec<num_complex::Complex64>,
}

/// What one drawn frame shows, for the export's per-frame log (`frames.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameFacts {
    /// Simulated time, s.
    pub time_s: f64,
    /// Each rotor's speed, rpm.
    pub rotor_rpm: Vec<f64>,
    /// The first orbit panel's largest radius over its trail, µm.
    pub amplitude_um: f64,
    /// The first bolted joint's secant bending stiffness (N·m/rad) and stage (1 or 2).
    pub joint: Option<(f64, u8)>,
    /// Deflection exaggeration.
    pub exaggeration: f64,
    /// The critical speed being crossed (the banner's number), if any.
    pub crossing: Option<usize>,
}

/// One spool's 1× amplitude against speed in the Bode strip.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BodeCurve {
    /// Label, e.g. `1x LP`.
    pub label: String,
    /// Its rotor (colour).
    pub rotor: usize,
    /// `(reference speed rpm, amplitude µm)`, in the order the run passed them.
    pub points: Vec<[f32; 2]>,
}

/// The Bode strip of a run-up: each spool's synchronous (1×) amplitude at the spectrum node
/// against speed, built up as the run goes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BodePanel {
    /// Title.
    pub title: String,
    /// Speed axis label.
    pub x_label: String,
    /// Speed axis range, rpm.
    pub rpm_range: [f32; 2],
    /// Amplitude axis top, µm.
    pub amplitude_top: f32,
    /// One curve per turning spool.
    pub curves: Vec<BodeCurve>,
    /// The current reference speed, rpm.
    pub current_rpm: f32,
}

/// A banner over the 3D view: a critical speed being crossed, or just passed.
#[derive(Debug, Clone, PartialEq)]
pub struct Banner {
    /// Text.
    pub text: String,
    /// The critical speed's number (1, 2, ... by speed among the excited ones).
    pub critical: usize,
    /// True while the speed is inside the band (drawn prominent); false after it.
    pub crossing: bool,
}

/// Everything one picture shows, in plain numbers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Drawing {
    /// Shafts.
    pub tubes: Vec<Tube>,
    /// The mode-shape ghost's shafts (translucent shells), one per rotor; empty without one.
    pub ghosts: Vec<Tube>,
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
    /// The Campbell panel, when the scene has a diagram and shows it.
    pub campbell: Option<CampbellPanel>,
    /// The crossing banner.
    pub banner: Option<Banner>,
    /// The Bode strip (run-ups).
    pub bode: Option<BodePanel>,
    /// Bounds of the undeflected scene, world m (for the camera).
    pub bounds: [[f32; 3]; 2],
}
