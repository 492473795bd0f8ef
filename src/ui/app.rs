//! The viewer's life: the window and its device, the simulation's stream drained into the
//! scene each redraw, the controls' outcomes sent on, the keyboard, the frame-rate meter, and
//! winit's event loop.

use super::*;

/// The highest speed the viewer's Campbell diagram is drawn for, rpm: twice the starting
/// speed, at least 2400 rpm (the diagram reaches a quarter beyond it).
fn campbell_range(rpm: f64) -> f64 {
    (2.0 * rpm).max(2400.0)
}

/// On a software rasteriser every triangle costs: the controls' widgets (text fields, buttons,
/// combo boxes) get square corners and egui's anti-aliasing feather strips are left out.
/// Under Xvfb at 1280×720 that halves egui's triangles (5 664 → 2 276) and takes the frame's
/// rasterisation from 16.5 to 12.8 ms; the widgets are axis-aligned rectangles, which need
/// no anti-aliasing, and the text (glyph textures) is unchanged. On a GPU egui keeps its look.
fn lighten_for_software(ctx: &egui::Context) {
    ctx.all_styles_mut(|style| {
        let w = &mut style.visuals.widgets;
        for v in [
            &mut w.noninteractive,
            &mut w.inactive,
            &mut w.hovered,
            &mut w.active,
            &mut w.open,
        ] {
            v.corner_radius = egui::CornerRadius::ZERO;
        }
    });
    ctx.tessellation_options_mut(|o| o.feathering = false);
}

impl App {
    pub(super) fn new(opts: ViewerOptions) -> Result<Self, ViewerError> {
        let scene = Scene::new(&opts.model, opts.scene.clone())?;
        let mut state = ViewerState::new(opts.model.clone(), opts.origin.clone(), opts.rpm);
        if opts.bench.is_some() {
            state.controls.pace = PaceChoice::RealTime;
        }
        let sim = spawn(
            opts.model.clone(),
            SimConfig {
                profile: SpeedProfile::Constant { rpm: opts.rpm },
                steps_per_frame: pace_steps(crate::sim::Pace::Max, opts.model.integrator.dt),
                frames: None,
                capacity: 64,
                delivery: Delivery::Lossy,
                trace_dofs: scene.trace_dofs().to_vec(),
                pace: crate::sim::Pace::Max,
                trace_backlog: scene.history_steps(),
            },
        )?;
        let campbell = compute_campbell(opts.model.clone(), campbell_range(opts.rpm));
        let ctx = egui::Context::default();
        let orbit_choice = opts.scene.orbit_nodes.clone();
        let spectrum_choice = opts.scene.spectrum_node;
        let full_spectrum = opts.scene.full_spectrum;
        Ok(Self {
            drawing: Drawing::default(),
            camera: Camera::default(),
            frames: 0,
            campbell_frames: 0,
            started: Instant::now(),
            fps: 0.0,
            rt_factor: 0.0,
            last_meter: (Instant::now(), 0, 0.0),
            bench_meter: None,
            clock: Default::default(),
            report: ViewerReport::default(),
            error: None,
            sim_error: None,
            campbell,
            ghost_mode: 0,
            mode_alone: None,
            screenshot: false,
            recording: None,
            help: false,
            full_spectrum,
            waterfall: false,
            auto_exaggeration: opts.scene.exaggeration.is_none(),
            exaggeration: opts.scene.exaggeration.unwrap_or(1000.0),
            orbit_choice,
            spectrum_choice,
            drops: Default::default(),
            ctx,
            gfx: None,
            sim,
            scene,
            state,
            opts,
        })
    }

    pub(super) fn init_gfx(&mut self, el: &ActiveEventLoop) -> Result<(), ViewerError> {
        let attrs = Window::default_attributes()
            .with_title(format!("rotorscope — {}", self.opts.model.name))
            .with_inner_size(winit::dpi::PhysicalSize::new(
                self.opts.size[0],
                self.opts.size[1],
            ));
        let window = Arc::new(
            el.create_window(attrs)
                .map_err(|e| ViewerError::NoWindow(e.to_string()))?,
        );
        let (instance, backends) = gpu::instance(
            wgpu::InstanceDescriptor::new_with_display_handle(Box::new(el.owned_display_handle())),
        );
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| ViewerError::Surface(e.to_string()))?;
        let adapter = gpu::request_adapter(&instance, &backends, Some(&surface))?;
        let (device, queue) = request_device(&adapter)?;
        if adapter.get_info().device_type == wgpu::DeviceType::Cpu {
            lighten_for_software(&self.ctx);
        }
        let size = window.inner_size();
        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| {
                matches!(
                    f,
                    wgpu::TextureFormat::Bgra8UnormSrgb | wgpu::TextureFormat::Rgba8UnormSrgb
                )
            })
            .ok_or_else(|| {
                ViewerError::Surface(format!("no 8-bit sRGB format among {:?}", caps.formats))
            })?;
        let mut config = surface
            .get_default_config(&adapter, size.width.max(1), size.height.max(1))
            .ok_or_else(|| ViewerError::Surface("the adapter cannot present to it".into()))?;
        config.format = format;
        let copy_src = caps.usages.contains(wgpu::TextureUsages::COPY_SRC);
        if copy_src {
            config.usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let copy_dst = caps.usages.contains(wgpu::TextureUsages::COPY_DST);
        if copy_dst {
            config.usage |= wgpu::TextureUsages::COPY_DST;
        }
        config.present_mode = if self.opts.bench.is_some() {
            wgpu::PresentMode::AutoNoVsync
        } else {
            wgpu::PresentMode::AutoVsync
        };
        surface.configure(&device, &config);
        let renderer = Renderer::new(&device, format);
        let egui_state = egui_winit::State::new(
            self.ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(device.limits().max_texture_dimension_2d as usize),
        );
        let adapter = summary(&adapter);
        eprintln!("adapter: {adapter}");
        self.report.adapter = adapter.to_string();
        let panel = LayerCache::new(&device, config.format);
        self.gfx = Some(Gfx {
            window,
            surface,
            device,
            queue,
            config,
            renderer,
            egui_state,
            adapter,
            copy_src,
            copy_dst,
            still: egui::Context::default(),
            pending: Default::default(),
            capture: None,
            twin: None,
            panel,
        });
        Ok(())
    }

    pub(super) fn send_outcome(&mut self, o: state::Outcome) {
        for c in o.commands {
            self.sim.send(c);
        }
        // Before the scene is rebuilt, so that the new scene does not take the old diagram.
        if o.recompute_campbell {
            self.campbell = compute_campbell(
                self.state.model.clone(),
                campbell_range(self.state.target_rpm),
            );
            self.scene.set_campbell(None);
        }
        if o.rebuild_scene {
            self.stop_mode_alone();
            self.rebuild_scene();
            // A restart runs through its start-up transient again before the pace applies.
            self.drops.settling(self.sim.dropped());
            let steps = pace_steps(crate::sim::Pace::Max, self.state.model.integrator.dt);
            self.sim.send(Command::Pace(crate::sim::Pace::Max, steps));
        }
    }

    pub(super) fn rebuild_scene(&mut self) {
        let model = &self.state.model;
        let mut o = SceneOptions::defaults(model, (self.state.target_rpm * 2.0).max(6000.0));
        let fits = |n: &GlobalNode| {
            n.rotor < model.rotors.len() && n.node < model.rotors[n.rotor].n_nodes()
        };
        if self.orbit_choice.iter().all(fits) && !self.orbit_choice.is_empty() {
            o.orbit_nodes = self.orbit_choice.clone();
        } else {
            self.orbit_choice = o.orbit_nodes.clone();
        }
        if fits(&self.spectrum_choice) {
            o.spectrum_node = self.spectrum_choice;
        } else {
            self.spectrum_choice = o.spectrum_node;
        }
        o.full_spectrum = self.full_spectrum;
        o.waterfall = self.waterfall;
        o.exaggeration = (!self.auto_exaggeration).then_some(self.exaggeration);
        o.campbell = self.scene.options().campbell;
        o.campbell_all_lines = self.scene.options().campbell_all_lines;
        match Scene::new(model, o) {
            Ok(s) => {
                self.scene = s;
                if let CampbellState::Ready((c, ghosts)) = &self.campbell {
                    self.scene.set_campbell(Some(c.clone()));
                    self.scene.set_crossing_ghosts(ghosts.clone());
                }
                if self.ghost_mode > 0 {
                    self.set_ghost_mode(self.ghost_mode);
                }
                self.sim.send(Command::Trace {
                    dofs: self.scene.trace_dofs().to_vec(),
                    backlog: self.scene.history_steps(),
                });
            }
            Err(e) => self.state.message = Some((e.to_string(), true)),
        }
    }

    pub(super) fn drain(&mut self) {
        self.poll_campbell();
        if let Some((m, k)) = &mut self.mode_alone {
            let f = m.frame(*k);
            *k += 1;
            self.scene.push(&f);
            return;
        }
        if !self.drops.is_paced() && self.scene.time() >= SETTLE {
            self.drops.paced(self.sim.dropped());
            let o = self.state.apply(Action::ApplyPace);
            self.send_outcome(o);
        }
        // At most this many messages a redraw, so that a flood cannot starve the window.
        for _ in 0..=4096 {
            match self.scene.feed(&self.sim, false) {
                Fed::Empty => break,
                Fed::Frame(_) | Fed::Finished(_) => {}
                Fed::Failed(e) => {
                    self.sim_error = Some(format!(
                        "the simulation stopped: {e}. Change a setting and press Restart."
                    ));
                }
            }
        }
    }

    pub(super) fn handle_keys(&mut self) {
        if self.ctx.egui_wants_keyboard_input() {
            return;
        }
        let ctx = self.ctx.clone();
        let pressed = |k: Key| ctx.input(|i| i.key_pressed(k));
        let mut actions = Vec::new();
        if pressed(Key::Space) {
            actions.push(Action::TogglePause);
        }
        if pressed(Key::N) {
            actions.push(Action::Step);
        }
        if pressed(Key::R) {
            actions.push(Action::Restart);
        }
        for (k, p) in [
            (Key::Num1, PaceChoice::RealTime),
            (Key::Num2, PaceChoice::SlowMotion),
            (Key::Num3, PaceChoice::Max),
        ] {
            if pressed(k) {
                self.state.controls.pace = p;
                actions.push(Action::ApplyPace);
            }
        }
        for (k, d) in [(Key::ArrowUp, 50.0), (Key::ArrowDown, -50.0)] {
            if pressed(k) {
                let rpm = (self.state.target_rpm + d).max(0.0);
                self.state.controls.rpm = format!("{rpm}");
                actions.push(Action::ApplySpeed);
            }
        }
        if pressed(Key::F) {
            self.full_spectrum = !self.full_spectrum;
            self.rebuild_scene();
        }
        if pressed(Key::W) {
            self.waterfall = !self.waterfall;
            self.scene.set_waterfall(self.waterfall);
        }
        if pressed(Key::T) {
            self.teaching_toggle();
        }
        if pressed(Key::C) {
            self.camera = Camera::default();
        }
        if pressed(Key::P) {
            self.screenshot = true;
        }
        if pressed(Key::V) {
            self.toggle_recording();
        }
        if pressed(Key::H) || pressed(Key::F1) {
            self.help = !self.help;
        }
        for a in actions {
            let o = self.state.apply(a);
            self.send_outcome(o);
        }
    }

    pub(super) fn meter(&mut self) {
        let now = Instant::now();
        let (t0, f0, s0) = self.last_meter;
        let dt = now.duration_since(t0).as_secs_f64();
        if dt >= 0.5 {
            self.fps = (self.frames - f0) as f64 / dt;
            self.rt_factor = (self.scene.time() - s0).max(0.0) / dt;
            self.last_meter = (now, self.frames, self.scene.time());
        }
        if self.opts.bench.is_some()
            && self.bench_meter.is_none()
            && self.started.elapsed() > Duration::from_secs(1)
        {
            self.clock.restart();
            self.bench_meter = Some(Meter {
                start: now,
                frames0: self.frames,
                sim0: self.scene.time(),
            });
        }
    }

    pub(super) fn finish(&mut self) {
        if let Some(m) = &self.bench_meter {
            let dt = m.start.elapsed().as_secs_f64().max(1e-9);
            self.report.fps = (self.frames - m.frames0) as f64 / dt;
            self.report.real_time_factor = (self.scene.time() - m.sim0) / dt;
        } else {
            self.report.fps = self.fps;
            self.report.real_time_factor = self.rt_factor;
        }
        self.report.frames = self.frames;
        if let Some(g) = &self.gfx {
            (self.report.panel_drawn, self.report.panel_reused) = (g.panel.redrawn, g.panel.reused);
            let b = g.renderer.backdrop_stats();
            (self.report.backdrop_drawn, self.report.backdrop_reused) = (b.drawn, b.reused);
        }
        self.report.profile = self.clock.profile();
        self.report.banner = self.drawing.banner.as_ref().map(|b| b.text.clone());
        self.report.mode_alone = self
            .mode_alone
            .as_ref()
            .and(self.scene.ghost())
            .map(|g| g.title.clone());
        let total = self.sim.dropped();
        self.report.dropped = self.drops.while_paced(total);
        self.report.dropped_settling = total.saturating_sub(self.report.dropped);
        self.report.recording = self.recording.clone();
        if let Some(g) = &self.gfx {
            self.report.size = [g.config.width, g.config.height];
        }
        self.sim.stop();
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gfx.is_none()
            && let Err(e) = self.init_gfx(el)
        {
            self.error = Some(e);
            el.exit();
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        if let Some(g) = &mut self.gfx
            && !matches!(event, WindowEvent::Destroyed)
        {
            let resp = g.egui_state.on_window_event(&g.window, &event);
            if resp.repaint {
                g.window.request_redraw();
            }
        }
        match event {
            WindowEvent::CloseRequested => el.exit(),
            // Destroyed from outside (not through the close button): nothing may touch it.
            WindowEvent::Destroyed => {
                self.gfx = None;
                el.exit();
            }
            WindowEvent::KeyboardInput { event, .. }
                if event.logical_key
                    == winit::keyboard::Key::Named(winit::keyboard::NamedKey::Escape)
                    && !self.ctx.egui_wants_keyboard_input() =>
            {
                el.exit()
            }
            WindowEvent::Resized(size) => {
                if let Some(g) = &mut self.gfx
                    && size.width > 0
                    && size.height > 0
                {
                    g.config.width = size.width;
                    g.config.height = size.height;
                    g.surface.configure(&g.device, &g.config);
                }
            }
            WindowEvent::RedrawRequested => {
                let minimised = self
                    .gfx
                    .as_ref()
                    .is_some_and(|g| g.config.width == 0 || g.config.height == 0);
                if !minimised && let Err(e) = self.redraw() {
                    self.error = Some(e);
                    el.exit();
                }
                if self.exit_due(0)
                    || self
                        .opts
                        .bench
                        .is_some_and(|s| self.started.elapsed().as_secs_f64() >= s + 1.0)
                {
                    el.exit();
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        if self
            .opts
            .cancel
            .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
        {
            self.report.interrupted = true;
            el.exit();
            return;
        }
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
    }
}
