//! The Campbell panel and the crossing banner. The scene is given the model's Campbell
//! diagram ([`Scene::set_campbell`]: the export computes it before its frames, the viewer on a
//! worker) and draws it with the current speed: the tracked modes (backward whirl dashed), the
//! 1× line of each spool (and, when asked, the 2× and ball-pass lines), the critical speeds
//! (those a spool's unbalance excites prominent and numbered), and where the current speed
//! meets each line. While the speed is inside an excited critical speed's band (the linear
//! model's half-power band) a banner says which is being crossed; after it, by how much the
//! amplitude peaked.

use super::{Banner, CampbellBranch, CampbellLine, CampbellPanel, CriticalMark, Drawing, Scene};
use crate::analysis::campbell::{Campbell, Crossing, Source};
use crate::analysis::modes::Whirl;

/// How far past a band's edge (as a share of the critical speed) the "passed" banner stays.
const AFTER_BAND: f64 = 0.03;

/// The banner's memory: the crossing being passed, or the last one passed, with the peak of
/// the amplitude meanwhile.
#[derive(Debug, Clone, Default)]
pub(super) struct CrossingWatch {
    /// Index into the diagram's crossings of the band the speed is in.
    inside: Option<usize>,
    /// The crossing last left: index, and the peak then.
    passed: Option<(usize, Peak)>,
    /// The peak while inside the band.
    peak: Peak,
}

/// The largest orbit radius seen (µm) over the orbit panels, where and at what speed.
#[derive(Debug, Clone, Default)]
struct Peak {
    um: f64,
    rpm: f64,
    /// Orbit panel index.
    panel: usize,
}

/// The excited crossings of `c` (1× lines meeting modes that do not whirl backward), by
/// speed: critical speed 1, 2, ...
pub fn excited_crossings(c: &Campbell) -> Vec<usize> {
    let mut v: Vec<usize> = (0..c.crossings.len())
        .filter(|&i| c.crossings[i].excited)
        .collect();
    v.sort_by(|a, b| c.crossings[*a].rpm.total_cmp(&c.crossings[*b].rpm));
    v
}

/// "critical speed 1 (1514 rpm): mode 3, forward on LP, 25.2 Hz, excited by 1x LP".
fn describe(x: &Crossing, number: usize) -> String {
    format!(
        "critical speed {number} ({:.0} rpm): mode {}, {} on {}, {:.1} Hz, excited by {}",
        x.rpm,
        x.branch,
        x.whirl.word(),
        x.rotor,
        x.freq_hz,
        x.excitation
    )
}

impl Scene {
    /// Gives the scene its model's Campbell diagram (or takes it away): the Campbell panel
    /// and the crossing banner are drawn from it.
    pub fn set_campbell(&mut self, c: Option<Campbell>) {
        self.campbell = c;
        self.watch = CrossingWatch::default();
    }

    /// Shows or hides the Campbell panel and the banner (`show`), with or without the 2× and
    /// ball-pass lines (`all_lines`).
    pub fn set_campbell_options(&mut self, show: bool, all_lines: bool) {
        self.opts.campbell = show;
        self.opts.campbell_all_lines = all_lines;
    }

    /// The crossing (index into the diagram's crossings) whose band holds the speed.
    pub(super) fn watch_inside(&self) -> Option<usize> {
        self.watch.inside
    }

    /// The Campbell diagram given, if any.
    pub fn campbell(&self) -> Option<&Campbell> {
        self.campbell.as_ref()
    }

    /// Fills the Campbell panel of `out` (none without a diagram, or when hidden).
    pub(super) fn campbell_panel(&self, out: &mut Drawing) {
        let (Some(c), true) = (&self.campbell, self.opts.campbell) else {
            out.campbell = None;
            return;
        };
        let rpm_max = c.rpm.last().copied().unwrap_or(0.0).max(1.0);
        let sync_top = c
            .excitations
            .iter()
            .filter(|e| e.source.is_synchronous())
            .map(|e| e.hz_per_rev_s * rpm_max / 60.0)
            .fold(0.0_f64, f64::max);
        let hz_max = if sync_top > 0.0 {
            1.3 * sync_top
        } else {
            c.branches
                .iter()
                .flat_map(|b| b.freq_hz.iter().copied())
                .fold(1.0, f64::max)
        };
        let branches = c
            .branches
            .iter()
            .filter(|b| b.freq_hz.iter().any(|f| *f <= hz_max))
            .map(|b| CampbellBranch {
                mode: b.index,
                points: c
                    .rpm
                    .iter()
                    .zip(&b.freq_hz)
                    .map(|(r, f)| [*r as f32, *f as f32])
                    .collect(),
                backward: b.whirl.iter().map(|w| *w == Whirl::Backward).collect(),
            })
            .collect();
        let current = self.reference_rpm().unwrap_or(0.0);
        let mut lines = Vec::new();
        let mut current_points = Vec::new();
        for e in &c.excitations {
            let shown = e.source.is_synchronous() || self.opts.campbell_all_lines;
            if !shown || e.hz_per_rev_s <= 0.0 {
                continue;
            }
            // From the origin to where the line leaves the panel (its top or right side).
            let end_rpm = rpm_max.min(hz_max * 60.0 / e.hz_per_rev_s);
            lines.push(CampbellLine {
                label: e.label.clone(),
                to: [end_rpm as f32, (e.hz_per_rev_s * end_rpm / 60.0) as f32],
                rotor: match e.source {
                    Source::Order { rotor, .. } => Some(rotor),
                    Source::BallPass { .. } => None,
                },
                synchronous: e.source.is_synchronous(),
            });
            current_points.push([current as f32, (e.hz_per_rev_s * current / 60.0) as f32]);
        }
        let numbers = excited_crossings(c);
        let criticals = c
            .crossings
            .iter()
            .enumerate()
            .filter(|(_, x)| {
                (x.source.is_synchronous() || self.opts.campbell_all_lines) && x.freq_hz <= hz_max
            })
            .map(|(i, x)| CriticalMark {
                rpm: x.rpm as f32,
                hz: x.freq_hz as f32,
                excited: x.excited,
                number: numbers.iter().position(|&k| k == i).map(|k| k + 1),
                active: self.watch.inside == Some(i),
            })
            .collect();
        out.campbell = Some(CampbellPanel {
            title: format!("Campbell diagram ({})", self.model.name),
            x_label: format!("rpm ({})", self.model.reference_name()),
            rpm_range: [0.0, rpm_max as f32],
            hz_range: [0.0, hz_max as f32],
            branches,
            lines,
            criticals,
            current_rpm: current as f32,
            current_points,
        });
    }

    /// Updates the crossing watch with the current speed and amplitude (the first orbit
    /// panel's peak, µm) and sets the banner of `out`.
    pub(super) fn crossing_banner(&mut self, out: &mut Drawing) {
        out.banner = None;
        let (Some(c), true) = (&self.campbell, self.opts.campbell) else {
            return;
        };
        let Some(rpm) = self.reference_rpm() else {
            return;
        };
        // The largest amplitude over the orbit panels now.
        let (panel, amp) = out
            .orbits
            .iter()
            .enumerate()
            .map(|(i, o)| (i, o.peak as f64))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let now = Peak {
            um: amp,
            rpm,
            panel,
        };
        let numbers = excited_crossings(c);
        // The excited crossing whose band holds the speed (the nearest where bands overlap).
        let inside = numbers
            .iter()
            .copied()
            .filter(|&i| {
                let (lo, hi) = c.crossings[i].band_rpm;
                rpm >= lo && rpm <= hi
            })
            .min_by(|a, b| {
                (c.crossings[*a].rpm - rpm)
                    .abs()
                    .total_cmp(&(c.crossings[*b].rpm - rpm).abs())
            });
        let w = &mut self.watch;
        match (inside, w.inside) {
            (Some(i), Some(j)) if i == j => {
                if now.um > w.peak.um {
                    w.peak = now;
                }
            }
            (Some(i), before) => {
                if let Some(j) = before {
                    w.passed = Some((j, w.peak.clone()));
                }
                w.inside = Some(i);
                w.peak = now;
            }
            (None, Some(j)) => {
                w.passed = Some((j, w.peak.clone()));
                w.inside = None;
            }
            (None, None) => {}
        }
        let number = |i: usize| numbers.iter().position(|&k| k == i).map_or(0, |k| k + 1);
        if let Some(i) = w.inside {
            out.banner = Some(Banner {
                text: format!("crossing {}", describe(&c.crossings[i], number(i))),
                critical: number(i),
                crossing: true,
            });
            return;
        }
        if let Some((j, peak)) = &w.passed {
            let (j, x) = (*j, &c.crossings[*j]);
            let (lo, hi) = x.band_rpm;
            let margin = AFTER_BAND * x.rpm;
            if rpm < lo - margin || rpm > hi + margin {
                w.passed = None;
                return;
            }
            out.banner = Some(Banner {
                text: format!(
                    "passed critical speed {} ({:.0} rpm): the orbit of {} peaked at {:.1} µm at \
                     {:.0} rpm",
                    number(j),
                    x.rpm,
                    self.opts
                        .orbit_nodes
                        .get(peak.panel)
                        .map(|n| self.model.node_label(*n))
                        .unwrap_or_default(),
                    peak.um,
                    peak.rpm
                ),
                critical: number(j),
                crossing: false,
            });
        }
    }
}
