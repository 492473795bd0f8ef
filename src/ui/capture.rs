//! A redraw: egui's panels around the 3D view, the shared [`Renderer`] into the window's
//! surface, and what is captured from it — screenshots, PNG recording, the last frame for
//! tests (read back from the surface where it allows, else from an offscreen twin).

use super::*;
use crate::render::StillText;

/// The offscreen target in `slot`, made anew only when the size changed.
fn offscreen<'a>(
    slot: &'a mut Option<Offscreen>,
    device: &wgpu::Device,
    size: [u32; 2],
    format: wgpu::TextureFormat,
) -> &'a Offscreen {
    if slot.as_ref().is_none_or(|o| o.size() != size) {
        *slot = Some(Offscreen::with_format(device, size, format));
    }
    slot.get_or_insert_with(|| Offscreen::with_format(device, size, format))
}

impl App {
    pub(super) fn toggle_recording(&mut self) {
        if let Some((dir, n)) = self.recording.take() {
            self.state.message = Some((format!("recorded {n} frames in {}", dir.display()), false));
        } else {
            let stamp = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            let dir = PathBuf::from(format!("rotorscope-recording-{stamp}"));
            match std::fs::create_dir_all(&dir) {
                Ok(()) => {
                    self.state.message = Some((format!("recording into {}", dir.display()), false));
                    self.recording = Some((dir, 0));
                }
                Err(e) => {
                    self.state.message =
                        Some((format!("cannot record: {}: {e}", dir.display()), true))
                }
            }
        }
    }

    pub(super) fn redraw(&mut self) -> Result<(), ViewerError> {
        let lap = Lap::new();
        self.drain();
        let Some(mut gfx) = self.gfx.take() else {
            return Ok(());
        };
        let result = self.redraw_with(&mut gfx, lap);
        self.gfx = Some(gfx);
        result
    }

    /// Draws a frame; `lap` was started before the simulation's samples were drained.
    pub(super) fn redraw_with(&mut self, gfx: &mut Gfx, mut lap: Lap) -> Result<(), ViewerError> {
        let drain_s = lap.split();
        let raw = gfx.egui_state.take_egui_input(&gfx.window);
        let ctx = self.ctx.clone();
        let mut scene_rect = egui::Rect::NOTHING;
        let mut layout = None;
        let dropped = self.drops.while_paced(self.sim.dropped());
        let info = vec![
            self.state.origin.clone(),
            format!(
                "{}  {:.0} frames/s  sim {:.2}× real time  dropped {}",
                if self.state.paused {
                    "paused"
                } else {
                    "running"
                },
                self.fps,
                self.rt_factor,
                dropped
            ),
        ];
        // The input and the overlay's lines above go to no stage (the profile's `between`).
        lap.split();
        self.scene.drawing(&mut self.drawing, &info);
        let scene_s = lap.split();
        gfx.renderer.style.labels = self.opts.teaching;
        let ppp = ctx.pixels_per_point();
        let mut panel_rect = egui::Rect::NOTHING;
        let still = gfx.still.clone();
        let mut still_out = None;
        let full = ctx.run_ui(raw, |ui| {
            // The panel is not filled: the cleared background shows through, which spares a
            // software rasteriser a large blended fill.
            panel_rect = egui::Panel::left("controls")
                .frame(egui::Frame::side_top_panel(ui.style()).fill(Color32::TRANSPARENT))
                .resizable(true)
                .default_size(300.0)
                .show(ui, |ui| self.controls_ui(ui))
                .response
                .rect;
            egui::CentralPanel::no_frame().show(ui, |ui| {
                let (rect, l) = self.scene_ui(ui, &gfx.renderer, &still, &mut still_out, ppp);
                scene_rect = rect;
                layout = Some(l);
            });
            self.windows_ui(ui.ctx(), scene_rect);
        });
        self.handle_keys();
        gfx.egui_state
            .handle_platform_output(&gfx.window, full.platform_output);
        let ui_s = lap.split();
        // The primitives clipped inside the controls panel's rectangle go to its cached
        // layer, drawn again only when they change and copied over exactly that rectangle,
        // where nothing else is drawn beneath; the rest (popups, windows, the picture's text,
        // the panel's separator on its edge) is drawn on top every frame.
        let (panel_prims, prims): (Vec<_>, Vec<_>) = ctx
            .tessellate(full.shapes, full.pixels_per_point)
            .into_iter()
            .partition(|p| panel_rect.contains_rect(p.clip_rect));
        // The texture changes of frames that were not drawn go with this one: a renderer that
        // missed a texture's first upload could not take its later updates.
        let [mut textures, still_pending] = std::mem::take(&mut gfx.pending);
        textures.append(full.textures_delta);
        let mut still_pending = Some(still_pending);
        let still_prims = still_out.map(|o| {
            let p = still.tessellate(o.shapes, o.pixels_per_point);
            let mut t = still_pending.take().unwrap_or_default();
            t.append(o.textures_delta);
            (p, t)
        });
        let tessellate_s = lap.split();
        let Some(layout) = layout else {
            gfx.pending = [textures, unsent(still_prims, still_pending)];
            return Ok(());
        };
        let frame = match gfx.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f)
            | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            other => {
                if matches!(
                    other,
                    wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost
                ) {
                    gfx.surface.configure(&gfx.device, &gfx.config);
                }
                gfx.pending = [textures, unsent(still_prims, still_pending)];
                return Ok(());
            }
        };
        let acquire_s = lap.split();
        let view = frame.texture.create_view(&Default::default());
        let size = [gfx.config.width, gfx.config.height];
        let mut encoder = gfx.device.create_command_encoder(&Default::default());
        gfx.panel.update(
            &gfx.device,
            &gfx.queue,
            &mut encoder,
            size,
            &panel_prims,
            &textures,
            full.pixels_per_point,
            panel_rect,
        );
        let overlay = Overlay {
            primitives: &prims,
            textures: &textures,
            pixels_per_point: full.pixels_per_point,
            cached: Some(&gfx.panel),
            backdrop: still_prims
                .as_ref()
                .map(|(primitives, textures)| StillText {
                    primitives,
                    textures,
                }),
        };
        let start = gfx.renderer.render(
            &gfx.device,
            &gfx.queue,
            &mut encoder,
            Target {
                view: &view,
                size,
                texture: gfx.copy_dst.then_some(&frame.texture),
            },
            &layout,
            &self.drawing,
            &self.camera,
            overlay,
        );
        gfx.panel.free(&textures);
        (
            self.report.last_from_backdrop,
            self.report.last_panel_copied,
        ) = (start.backdrop, start.layer);
        let last = self.exit_due(1);
        let capture =
            self.screenshot || self.recording.is_some() || (last && self.opts.last_frame.is_some());
        let from_surface = capture && gfx.copy_src;
        if from_surface {
            let off = offscreen(&mut gfx.capture, &gfx.device, size, gfx.config.format);
            off.copy_from(&mut encoder, &frame.texture);
        }
        gfx.queue.submit([encoder.finish()]);
        gfx.window.pre_present_notify();
        let mut rgba = Vec::new();
        if let (true, Some(off)) = (from_surface, &gfx.capture) {
            off.read(&gfx.device, &mut rgba)?;
        }
        let encode_s = lap.split();
        // Under `--bench`, wait for the device before presenting, so that the profile tells
        // the rasteriser (on a software adapter) from the hand-over to the window system;
        // otherwise the present waits for it by itself.
        let raster_s = if self.opts.bench.is_some() {
            // A failed wait only merges the two rows: the present still waits.
            let _ = gfx.device.poll(wgpu::PollType::wait_indefinitely());
            lap.split()
        } else {
            0.0
        };
        gfx.queue.present(frame);
        let present_s = lap.split();
        if !capture {
            self.clock.add([
                drain_s,
                scene_s,
                ui_s,
                tessellate_s,
                acquire_s,
                encode_s,
                raster_s,
                present_s,
            ]);
        }
        if capture {
            // The twin draws the whole of egui, the panel first as in the layer.
            let all = [panel_prims, prims].concat();
            let still = still_prims.as_ref().map(|(p, _)| p.as_slice());
            self.save_captures(
                gfx,
                &layout,
                &all,
                still,
                full.pixels_per_point,
                last,
                from_surface,
                rgba,
            )?;
        }
        self.frames += 1;
        self.campbell_frames = if matches!(self.campbell, CampbellState::Ready(_)) {
            self.campbell_frames + 1
        } else {
            0
        };
        self.meter();
        Ok(())
    }

    /// The 3D view's area: camera drag, wheel and double-click, and the picture's text
    /// painted by `renderer` (the still text laid out by `still`, its output left in
    /// `still_out`); returns the area (egui points) and its layout (px).
    fn scene_ui(
        &mut self,
        ui: &mut egui::Ui,
        renderer: &Renderer,
        still: &egui::Context,
        still_out: &mut Option<egui::FullOutput>,
        ppp: f32,
    ) -> (egui::Rect, Layout) {
        let scene_rect = ui.max_rect();
        let resp = ui.allocate_rect(scene_rect, egui::Sense::click_and_drag());
        let d = resp.drag_delta();
        self.camera.yaw -= 0.008 * d.x;
        self.camera.pitch = (self.camera.pitch + 0.008 * d.y).clamp(-1.4, 1.4);
        if resp.hovered() {
            let s = ui.input(|i| i.smooth_scroll_delta.y);
            self.camera.zoom = (self.camera.zoom * (1.0 + 0.002 * s)).clamp(0.2, 20.0);
        }
        if resp.double_clicked() {
            self.camera = Camera::default();
        }
        let px = |v: f32| v * ppp;
        let l = Layout::new(
            Rect::new(
                px(scene_rect.min.x),
                px(scene_rect.min.y),
                px(scene_rect.width()),
                px(scene_rect.height()),
            ),
            self.drawing.orbits.len(),
            self.drawing.campbell.is_some(),
            self.drawing.bode.is_some(),
            ppp,
        );
        renderer.paint_text_apart(
            still,
            ui.painter(),
            &self.drawing,
            &l,
            &self.camera,
            ppp,
            still_out,
        );
        (scene_rect, l)
    }

    /// The help and teaching windows, placed beside the 3D view `scene_rect`.
    fn windows_ui(&self, ctx: &egui::Context, scene_rect: egui::Rect) {
        if self.help {
            egui::Window::new("Keyboard shortcuts")
                .collapsible(false)
                .show(ctx, |ui| {
                    egui::Grid::new("keys").show(ui, |ui| {
                        for (k, what) in SHORTCUTS {
                            ui.label(RichText::new(*k).strong());
                            ui.label(*what);
                            ui.end_row();
                        }
                    });
                });
        }
        if self.opts.teaching {
            egui::Window::new("What is on screen")
                .default_width(340.0)
                .default_pos(egui::pos2(
                    scene_rect.right() - 360.0,
                    scene_rect.top() + 10.0,
                ))
                .show(ctx, |ui| {
                    for (title, text) in EXPLANATIONS {
                        ui.label(RichText::new(*title).strong());
                        ui.label(*text);
                    }
                });
        }
    }

    /// Draws the offscreen twin where needed and writes the captures asked for: a
    /// screenshot, a recorded frame, the last frame (and its twin) for tests. `rgba` is the
    /// frame read from the surface (empty when it could not be read).
    #[allow(clippy::too_many_arguments)] // the frame's parts, drawn once by the caller
    fn save_captures(
        &mut self,
        gfx: &mut Gfx,
        layout: &Layout,
        prims: &[egui::ClippedPrimitive],
        still: Option<&[egui::ClippedPrimitive]>,
        pixels_per_point: f32,
        last: bool,
        from_surface: bool,
        mut rgba: Vec<u8>,
    ) -> Result<(), ViewerError> {
        let size = [gfx.config.width, gfx.config.height];
        // The same frame drawn offscreen: the capture where the surface cannot be read,
        // and, for the last frame, the comparison the window test makes.
        let want_twin = !from_surface || (last && self.opts.last_frame.is_some());
        let mut twin = Vec::new();
        if want_twin {
            let off = offscreen(&mut gfx.twin, &gfx.device, size, gfx.config.format);
            let mut enc = gfx.device.create_command_encoder(&Default::default());
            // Textures were uploaded in the first pass; an empty delta now.
            let none = egui::TexturesDelta::default();
            gfx.renderer.render(
                &gfx.device,
                &gfx.queue,
                &mut enc,
                Target {
                    view: off.view(),
                    size,
                    texture: None,
                },
                layout,
                &self.drawing,
                &self.camera,
                Overlay {
                    primitives: prims,
                    textures: &none,
                    pixels_per_point,
                    cached: None,
                    // Drawn whole: the target cannot be copied into.
                    backdrop: still.map(|primitives| StillText {
                        primitives,
                        textures: &none,
                    }),
                },
            );
            off.copy(&mut enc);
            gfx.queue.submit([enc.finish()]);
            off.read(&gfx.device, &mut twin)?;
            if !from_surface {
                rgba.clone_from(&twin);
            }
        }
        if self.screenshot {
            self.screenshot = false;
            let stamp = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_millis())
                .unwrap_or(0);
            let path = PathBuf::from(format!("rotorscope-{stamp}.png"));
            write_png(&path, &rgba, size)?;
            self.state.message = Some((format!("saved {}", path.display()), false));
        }
        if let Some((dir, n)) = &mut self.recording {
            *n += 1;
            write_png(&dir.join(format!("frame_{:05}.png", *n)), &rgba, size)?;
        }
        if last && let Some(p) = &self.opts.last_frame {
            write_png(p, &rgba, size)?;
            write_png(&p.with_extension("offscreen.png"), &twin, size)?;
            self.report.captured_from_surface = from_surface;
            self.report.last_frame_written = true;
        }
        Ok(())
    }
}

/// A stopwatch that reads the time since its last reading.
pub(super) struct Lap(Instant);

impl Lap {
    fn new() -> Self {
        Self(Instant::now())
    }

    /// Seconds since the last split (or the start).
    fn split(&mut self) -> f64 {
        let now = Instant::now();
        let s = now.duration_since(self.0).as_secs_f64();
        self.0 = now;
        s
    }
}

/// The still context's texture changes a frame that was not drawn leaves for the next one.
fn unsent(
    still_prims: Option<(Vec<egui::ClippedPrimitive>, egui::TexturesDelta)>,
    pending: Option<egui::TexturesDelta>,
) -> egui::TexturesDelta {
    still_prims.map(|(_, t)| t).or(pending).unwrap_or_default()
}
