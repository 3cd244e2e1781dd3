//! Renders frames through WebGL2 into an offscreen texture and reads the pixels back.
#![cfg(target_arch = "wasm32")]

use std::cell::Cell;
use std::rc::Rc;
use usar_core::grid::{Dir, GridConfig, GridSim};
use usar_core::map::{Cell as MapCell, CellIdx};
use usar_core::trial::PlayerFrame;
use usar_web::camera;
use usar_web::gpu::Gpu;
use usar_web::render::{Renderer, View, Viewport};
use usar_web::scene::{self, EYE_HEIGHT, FLOOR, Memory, WALL};
use wasm_bindgen::JsCast;
use wasm_bindgen_test::*;

const W: u32 = 64;
const H: u32 = 64;

async fn sleep_ms(ms: i32) {
    let p = js_sys::Promise::new(&mut |resolve, _| {
        web_sys::window()
            .unwrap()
            .set_timeout_with_callback_and_timeout_and_arguments_0(&resolve, ms)
            .unwrap();
    });
    wasm_bindgen_futures::JsFuture::from(p).await.unwrap();
}

/// Places agent 0 on `cell` facing `dir` and renders its first-person view; returns RGBA rows.
async fn render(gpu: &Gpu, sim: &mut GridSim, cell: CellIdx, dir: Dir) -> Vec<u8> {
    sim.set_agent_pose(0, cell, dir).unwrap();
    let mut frame = PlayerFrame {
        cell,
        dir,
        ..Default::default()
    };
    sim.compact_obs(0, &mut frame.obs);
    let mut mem = Memory::new(sim.building(), sim.config().roles);
    mem.update(&frame);
    let mut boxes = Vec::new();
    scene::first_person(&mem, &frame, &mut boxes);
    let w = sim.building().width;
    let (x, z) = (
        (cell as usize % w) as f32 + 0.5,
        (cell as usize / w) as f32 + 0.5,
    );
    let vp = camera::mul(
        &camera::perspective_h(51f32.to_radians(), 1.0, 0.05, 200.0),
        &camera::fps_view([x, EYE_HEIGHT, z], camera::yaw_of(dir as u8)),
    );
    let format = wgpu::TextureFormat::Rgba8Unorm;
    let mut r = Renderer::new(&gpu.device, format);
    let tex = gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("target"),
        size: wgpu::Extent3d {
            width: W,
            height: H,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let view = tex.create_view(&Default::default());
    r.draw(
        &gpu.device,
        &gpu.queue,
        &view,
        (W, H),
        &[View {
            viewport: Viewport {
                x: 0.0,
                y: 0.0,
                w: W as f32,
                h: H as f32,
            },
            view_proj: vp,
            boxes: &boxes,
            key: 0,
        }],
    );
    let buf = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: (W * H * 4) as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    enc.copy_texture_to_buffer(
        tex.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buf,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(W * 4),
                rows_per_image: Some(H),
            },
        },
        wgpu::Extent3d {
            width: W,
            height: H,
            depth_or_array_layers: 1,
        },
    );
    gpu.queue.submit([enc.finish()]);
    let done = Rc::new(Cell::new(false));
    let d = done.clone();
    buf.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        r.unwrap();
        d.set(true);
    });
    for _ in 0..500 {
        let _ = gpu.device.poll(wgpu::PollType::Poll);
        if done.get() {
            break;
        }
        sleep_ms(5).await;
    }
    assert!(done.get(), "readback never completed");
    let px = buf.slice(..).get_mapped_range().unwrap().to_vec();
    buf.unmap();
    px
}

fn pixel(px: &[u8], x: u32, y: u32) -> [f32; 3] {
    let k = ((y * W + x) * 4) as usize;
    [0, 1, 2].map(|i| px[k + i] as f32 / 255.0)
}

fn near(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

fn shaded(c: [f32; 3], s: f32) -> [f32; 3] {
    c.map(|v| v * s)
}

/// A floor cell with a wall right in front (north) and one with `n` floor cells ahead.
fn find_cells(sim: &GridSim) -> (CellIdx, CellIdx) {
    let b = sim.building();
    let walkable = |c: CellIdx| b.cell(c) == MapCell::Floor && sim.enterable(c);
    let mut wall = None;
    let mut open = None;
    for r in 1..b.height {
        for c in 0..b.width {
            let k = b.idx(r, c);
            if !walkable(k) {
                continue;
            }
            if wall.is_none() && b.cell(b.idx(r - 1, c)) == MapCell::Wall {
                wall = Some(k);
            }
            if open.is_none()
                && r >= 12
                && (1..=12).all(|d| {
                    let q = b.idx(r - d, c);
                    walkable(q) && sim.victim_at(q).is_none() && sim.rubble()[q as usize] == 0
                })
            {
                open = Some(k);
            }
        }
    }
    (
        wall.expect("a cell facing a wall"),
        open.expect("a long open corridor"),
    )
}

#[wasm_bindgen_test]
async fn webgl2_wall_in_front_is_wall_coloured_and_floor_is_not() {
    let doc = web_sys::window().unwrap().document().unwrap();
    let canvas: web_sys::HtmlCanvasElement =
        doc.create_element("canvas").unwrap().dyn_into().unwrap();
    canvas.set_width(W);
    canvas.set_height(H);
    doc.body().unwrap().append_child(&canvas).unwrap();
    let gpu = Gpu::new(canvas, false).await.expect("a WebGL2 device");
    assert_eq!(gpu.backend, "webgl2");

    let mut sim = GridSim::new(GridConfig::default(), 1).unwrap();
    let (wall_cell, open_cell) = find_cells(&sim);

    // Facing a wall half a metre away: the whole view is the wall's south face (shade 0.7).
    let px = render(&gpu, &mut sim, wall_cell, Dir::North).await;
    let want_wall = shaded(WALL, 0.7);
    for (x, y) in [(W / 2, H / 2), (8, 8), (W - 8, H - 8)] {
        let p = pixel(&px, x, y);
        assert!(
            near(p, want_wall, 0.03),
            "({x},{y}) = {p:?}, want wall {want_wall:?}"
        );
    }

    // Looking down a corridor: the bottom middle is floor (top face, full shade), not wall.
    let px = render(&gpu, &mut sim, open_cell, Dir::North).await;
    let p = pixel(&px, W / 2, H - 3);
    assert!(near(p, FLOOR, 0.03), "bottom = {p:?}, want floor {FLOOR:?}");
    assert!(!near(p, want_wall, 0.1));
}
