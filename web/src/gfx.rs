//! The page's canvas and its renderer, recreated when the graphics context is
//! lost (`webglcontextlost`, a WebGPU device lost) without touching the
//! simulation: the mode keeps stepping and drawing resumes once the new
//! context is up.
//!
//! Recovery does not wait for `webglcontextrestored` (which never comes after
//! `WEBGL_lose_context.loseContext()` alone): the lost canvas is replaced by a
//! fresh one with the same id and a new device is requested on it.

use crate::dom::{self, BACKEND, PERF};
use crate::gpu::Gpu;
use crate::render::{Renderer, View};
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

/// Set by a WebGPU device-lost callback (which must be `Send`, hence a static).
static DEVICE_LOST: AtomicBool = AtomicBool::new(false);

#[derive(Debug, Default)]
struct Shared {
    ready: Option<(Gpu, Renderer)>,
    lost: bool,
    rebuilding: bool,
    /// Which canvas is current (a late `webglcontextlost` from a replaced one is ignored).
    generation: u32,
    error: Option<String>,
}

#[derive(Debug)]
pub struct Gfx {
    canvas: HtmlCanvasElement,
    shared: Rc<RefCell<Shared>>,
    allow_webgpu: bool,
    /// Contexts lost and contexts (re)created so far (for tests: `#perf` data).
    pub losses: u32,
    pub restores: Rc<RefCell<u32>>,
}

fn listen_for_loss(canvas: &HtmlCanvasElement, shared: &Rc<RefCell<Shared>>) {
    let s = shared.clone();
    let generation = shared.borrow().generation;
    let on_lost = Closure::<dyn FnMut(web_sys::Event)>::new(move |ev: web_sys::Event| {
        // Asks the browser to restore it later; we rebuild on a fresh canvas anyway.
        ev.prevent_default();
        let mut s = s.borrow_mut();
        if s.generation == generation {
            s.lost = true;
        }
    });
    let _ = canvas
        .add_event_listener_with_callback("webglcontextlost", on_lost.as_ref().unchecked_ref());
    on_lost.forget();
}

fn context_lost(canvas: &HtmlCanvasElement) -> bool {
    // `getContext('webgl2')` returns the existing context (or null for a WebGPU canvas).
    let Ok(f) = js_sys::Reflect::get(canvas, &"getContext".into()) else {
        return false;
    };
    let Ok(f) = f.dyn_into::<js_sys::Function>() else {
        return false;
    };
    let Ok(ctx) = f.call1(canvas, &"webgl2".into()) else {
        return false;
    };
    if ctx.is_null() || ctx.is_undefined() {
        return false;
    }
    js_sys::Reflect::get(&ctx, &"isContextLost".into())
        .ok()
        .and_then(|f| f.dyn_into::<js_sys::Function>().ok())
        .and_then(|f| f.call0(&ctx).ok())
        .and_then(|v| v.as_bool())
        .unwrap_or(false)
}

async fn make(canvas: HtmlCanvasElement, allow_webgpu: bool) -> Result<(Gpu, Renderer), String> {
    let gpu = Gpu::new(canvas, allow_webgpu).await?;
    gpu.device.set_device_lost_callback(|reason, _msg| {
        if reason != wgpu::DeviceLostReason::Destroyed {
            DEVICE_LOST.store(true, Ordering::SeqCst);
        }
    });
    let renderer = Renderer::new(&gpu.device, gpu.config.format);
    Ok((gpu, renderer))
}

impl Gfx {
    /// Sets up the renderer on `canvas` (sized to its CSS box × device pixel ratio).
    pub async fn new(canvas: HtmlCanvasElement) -> Result<Gfx, String> {
        let dpr = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio());
        canvas.set_width(((canvas.client_width() as f64) * dpr).max(1.0) as u32);
        canvas.set_height(((canvas.client_height() as f64) * dpr).max(1.0) as u32);
        let ready = make(canvas.clone(), true).await?;
        let backend = ready.0.backend;
        dom::set_attr(BACKEND, "data-backend", backend);
        dom::set_text(BACKEND, backend);
        let shared = Rc::new(RefCell::new(Shared {
            ready: Some(ready),
            ..Default::default()
        }));
        listen_for_loss(&canvas, &shared);
        Ok(Gfx {
            canvas,
            shared,
            allow_webgpu: true,
            losses: 0,
            restores: Rc::new(RefCell::new(0)),
        })
    }

    pub fn canvas(&self) -> &HtmlCanvasElement {
        &self.canvas
    }

    /// Drawing is possible now (false while a lost context is being replaced).
    pub fn ready(&self) -> bool {
        self.shared.borrow().ready.is_some()
    }

    /// Checks for a lost context and starts the recovery.
    fn check_lost(&mut self) {
        let lost = {
            let s = self.shared.borrow();
            s.lost
                || DEVICE_LOST.load(Ordering::SeqCst)
                || (s.ready.as_ref().is_some_and(|r| r.0.backend == "webgl2")
                    && context_lost(&self.canvas))
        };
        if !lost || self.shared.borrow().rebuilding {
            return;
        }
        DEVICE_LOST.store(false, Ordering::SeqCst);
        self.losses += 1;
        dom::set_attr(PERF, "data-context-losses", &self.losses.to_string());
        {
            let mut s = self.shared.borrow_mut();
            s.ready = None;
            s.lost = false;
            s.rebuilding = true;
            s.generation += 1;
        }
        // A fresh canvas in place of the lost one.
        let Some(doc) = web_sys::window().and_then(|w| w.document()) else {
            return;
        };
        let Ok(fresh) = doc
            .create_element("canvas")
            .map_err(|_| ())
            .and_then(|e| e.dyn_into::<HtmlCanvasElement>().map_err(|_| ()))
        else {
            return;
        };
        fresh.set_id(&self.canvas.id());
        let _ = fresh.set_attribute("tabindex", "0");
        fresh.set_class_name(&self.canvas.class_name());
        fresh.set_width(self.canvas.width());
        fresh.set_height(self.canvas.height());
        if let Some(parent) = self.canvas.parent_node() {
            let _ = parent.replace_child(&fresh, &self.canvas);
        }
        self.canvas = fresh.clone();
        listen_for_loss(&fresh, &self.shared);
        let shared = self.shared.clone();
        let restores = self.restores.clone();
        let allow = self.allow_webgpu;
        wasm_bindgen_futures::spawn_local(async move {
            let r = make(fresh, allow).await;
            let mut s = shared.borrow_mut();
            s.rebuilding = false;
            match r {
                Ok(ready) => {
                    s.ready = Some(ready);
                    *restores.borrow_mut() += 1;
                    dom::set_attr(
                        PERF,
                        "data-context-restores",
                        &restores.borrow().to_string(),
                    );
                }
                Err(e) => {
                    web_sys::console::error_1(&format!("recreating the renderer: {e}").into());
                    s.error = Some(e);
                    // Try again on the next frame.
                    s.lost = true;
                }
            }
        });
    }

    /// Resizes the canvas to its CSS box; returns its size in physical pixels, or
    /// `None` when nothing can be drawn this frame.
    pub fn prepare(&mut self) -> Option<(u32, u32)> {
        self.check_lost();
        let mut s = self.shared.borrow_mut();
        let (gpu, _) = s.ready.as_mut()?;
        let dpr = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio());
        let cw = (self.canvas.client_width() as f64 * dpr).round().max(1.0) as u32;
        let ch = (self.canvas.client_height() as f64 * dpr).round().max(1.0) as u32;
        let max = gpu.device.limits().max_texture_dimension_2d;
        let (cw, ch) = (cw.min(max), ch.min(max));
        if (self.canvas.width(), self.canvas.height()) != (cw, ch) {
            self.canvas.set_width(cw);
            self.canvas.set_height(ch);
        }
        gpu.resize(cw, ch);
        Some((cw, ch))
    }

    /// Draws `views` into the canvas and presents; false if nothing was drawn.
    pub fn draw(&mut self, size: (u32, u32), views: &[View<'_>]) -> bool {
        let mut s = self.shared.borrow_mut();
        let Some((gpu, renderer)) = s.ready.as_mut() else {
            return false;
        };
        let frame = match gpu.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f)
            | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            _ => {
                gpu.surface.configure(&gpu.device, &gpu.config);
                return false;
            }
        };
        let view = frame.texture.create_view(&Default::default());
        renderer.draw(&gpu.device, &gpu.queue, &view, size, views);
        gpu.queue.present(frame);
        true
    }
}
