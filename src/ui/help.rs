//! What the viewer explains: the teaching mode's four explanations and the keyboard
//! shortcuts of the help overlay.

/// Explanations shown in teaching mode.
pub(super) const EXPLANATIONS: &[(&str, &str)] = &[
    (
        "What you see",
        "Two shafts on one axis: the LP rotor (blue) and the HP rotor (orange, drawn \
         see-through around it). Four ball bearings hold them: three to the casing and one \
         intershaft bearing between the spools. The bolted joint (the coloured collar) \
         softens when it bends past Φ0: green is its first-stage stiffness, red the second.",
    ),
    (
        "Whirl",
        "Each cross-section moves on a small orbit (the panels below, in µm). Forward whirl \
         turns the same way as the shaft, backward whirl against it. The dot on each orbit \
         marks where the section was once per revolution of its own rotor, like a \
         Keyphasor: a dot that stands still means motion locked to that rotor's speed.",
    ),
    (
        "Critical speeds",
        "Unbalance pushes each rotor once per revolution. When that push (1×LP or 1×HP in \
         the Campbell diagram) meets a natural frequency, little damping is left to resist \
         it and the orbit grows: a critical speed. A dual rotor has two excitations, so one \
         mode can be crossed twice: by 1×LP first, then by 1×HP.",
    ),
    (
        "Ball-pass frequency",
        "The balls of a bearing roll with the cage. Each time a ball passes under the load \
         the bearing's stiffness changes, so the bearing shakes the rotor at Nb × cage \
         speed: the BP lines of the spectrum. The intershaft bearing's cage speed mixes \
         both spools' speeds.",
    ),
];

/// The keyboard shortcuts, as shown in the help overlay.
pub const SHORTCUTS: &[(&str, &str)] = &[
    ("Space", "pause / resume"),
    ("N", "single step (while paused)"),
    ("R", "restart from rest"),
    ("1 / 2 / 3", "real time / slow motion / as fast as possible"),
    ("Up / Down", "ωH +/− 50 rpm"),
    ("F", "half / full spectrum"),
    ("W", "waterfall of past spectra on / off"),
    ("T", "teaching mode (labels, explanations)"),
    ("C", "reset the camera"),
    ("P", "save a screenshot (PNG)"),
    ("V", "start / stop recording a PNG sequence"),
    ("H or F1", "this help"),
    ("Esc", "quit"),
];
