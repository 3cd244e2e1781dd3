//! Browser graphics context: WebGPU when the browser offers it, WebGL2 otherwise.

use web_sys::HtmlCanvasElement;

#[derive(Debug)]
pub struct Gpu {
    pub surface: wgpu::Surface<'static>,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub config: wgpu::SurfaceConfiguration,
    /// `webgpu` or `webgl2`.
    pub backend: &'static str,
}

/// How long the WebGPU probe waits for an adapter before WebGL2 is used.
const WEBGPU_PROBE_MS: i32 = 2000;

/// Whether `navigator.gpu.requestAdapter()` gives an adapter within `ms`.
async fn webgpu_answers(ms: i32) -> bool {
    use js_sys::{Array, Function, Promise, Reflect};
    use wasm_bindgen::{JsCast, JsValue};
    let Some(window) = web_sys::window() else {
        return false;
    };
    let gpu = Reflect::get(&window, &"navigator".into())
        .and_then(|n| Reflect::get(&n, &"gpu".into()))
        .unwrap_or(JsValue::UNDEFINED);
    if gpu.is_undefined() || gpu.is_null() {
        return false;
    }
    let request = Reflect::get(&gpu, &"requestAdapter".into())
        .ok()
        .and_then(|f| f.dyn_into::<Function>().ok())
        .and_then(|f| f.call0(&gpu).ok())
        .and_then(|p| p.dyn_into::<Promise>().ok());
    let Some(request) = request else {
        return false;
    };
    let timeout = Promise::new(&mut |resolve, _| {
        let _ = window.set_timeout_with_callback_and_timeout_and_arguments_0(&resolve, ms);
    });
    let race = Promise::race(&Array::of2(&request, &timeout));
    match wasm_bindgen_futures::JsFuture::from(race).await {
        Ok(adapter) => !adapter.is_undefined() && !adapter.is_null(),
        Err(_) => false,
    }
}

impl Gpu {
    /// Sets up a surface on `canvas`. `allow_webgpu = false` forces WebGL2 (tests).
    pub async fn new(canvas: HtmlCanvasElement, allow_webgpu: bool) -> Result<Gpu, String> {
        let (w, h) = (canvas.width().max(1), canvas.height().max(1));
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = if allow_webgpu {
            wgpu::Backends::BROWSER_WEBGPU | wgpu::Backends::GL
        } else {
            wgpu::Backends::GL
        };
        // wgpu's own detection awaits `navigator.gpu.requestAdapter()` with no
        // limit; in a headless Chromium running several pages it sometimes
        // never answers after a reload, which left the page loading forever.
        if allow_webgpu && !webgpu_answers(WEBGPU_PROBE_MS).await {
            desc.backends.remove(wgpu::Backends::BROWSER_WEBGPU);
        }
        let instance = wgpu::Instance::new(desc);
        let surface = instance
            .create_surface(wgpu::SurfaceTarget::Canvas(canvas))
            .map_err(|e| format!("create_surface: {e}"))?;
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::default(),
                force_fallback_adapter: false,
                compatible_surface: Some(&surface),
                ..Default::default()
            })
            .await
            .map_err(|e| format!("request_adapter: {e}"))?;
        let backend = match adapter.get_info().backend {
            wgpu::Backend::BrowserWebGpu => "webgpu",
            _ => "webgl2",
        };
        let required_limits = if backend == "webgl2" {
            wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits())
        } else {
            wgpu::Limits::default().using_resolution(adapter.limits())
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("usar"),
                required_limits,
                ..Default::default()
            })
            .await
            .map_err(|e| format!("request_device: {e}"))?;
        let mut config = surface
            .get_default_config(&adapter, w, h)
            .ok_or("surface not supported by the adapter")?;
        // Prefer a non-sRGB-view-less plain format the renderer knows; keep the default.
        config.present_mode = wgpu::PresentMode::Fifo;
        surface.configure(&device, &config);
        Ok(Gpu {
            surface,
            adapter,
            device,
            queue,
            config,
            backend,
        })
    }

    pub fn resize(&mut self, w: u32, h: u32) {
        let (w, h) = (w.max(1), h.max(1));
        if (w, h) != (self.config.width, self.config.height) {
            self.config.width = w;
            self.config.height = h;
            self.surface.configure(&self.device, &self.config);
        }
    }
}
