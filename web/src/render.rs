//! One wgpu pipeline: instanced coloured boxes, drawn into two viewports
//! (top-down map on the left 40 %, first-person view on the right 60 %).
//!
//! The first-person view (a perspective camera) is lit: ambient plus one
//! directional light on per-face normals, distance fog, and a 1 m grid on the
//! floor. The map (an orthographic camera) keeps flat top-down shading.
//! Instances whose alpha is below 0.5 are emissive (not shaded).

use crate::camera::Mat4;
use crate::scene::{INSTANCE_FLOATS, Instance, SKY};
use wgpu::util::DeviceExt;

const SHADER: &str = r#"
struct U { vp: mat4x4<f32> };
@group(0) @binding(0) var<uniform> u: U;

struct Out {
    @builtin(position) pos: vec4<f32>,
    @location(0) color: vec4<f32>,
    @location(1) world: vec3<f32>,
    @location(2) n: vec3<f32>,
    @location(3) depth: f32,
};

// A perspective camera (the first-person view) has a clip w that depends on
// the point; the orthographic map's is always 1.
fn perspective() -> bool {
    return abs(u.vp[0][3]) + abs(u.vp[1][3]) + abs(u.vp[2][3]) > 0.0001;
}

@vertex
fn vs(@location(0) p: vec3<f32>, @location(1) n: vec3<f32>,
      @location(2) center: vec3<f32>, @location(3) size: vec3<f32>, @location(4) color: vec4<f32>) -> Out {
    var o: Out;
    let world = center + p * size;
    o.pos = u.vp * vec4<f32>(world, 1.0);
    o.color = color;
    o.world = world;
    o.n = n;
    o.depth = o.pos.w;
    return o;
}

const FOG: vec3<f32> = vec3<f32>(0.055, 0.06, 0.075);
const SUN: vec3<f32> = vec3<f32>(0.6, 0.75, 0.2);

@fragment
fn fs(i: Out) -> @location(0) vec4<f32> {
    let n = i.n;
    var c = i.color.rgb;
    if (!perspective()) {
        // The map, seen from above: tops at full colour.
        let shade = 1.0 * max(n.y, 0.0) + 0.55 * max(-n.y, 0.0) + 0.85 * abs(n.x) + 0.7 * abs(n.z);
        return vec4<f32>(c * shade, 1.0);
    }
    // Alpha below 0.5 marks an emissive box (cues, labels): not shaded.
    if (i.color.a >= 0.5) {
        // Ambient plus one directional light; each face of a box gets its
        // own brightness, so walls at right angles read apart.
        let sun = normalize(SUN);
        let shade = 0.40 + 0.55 * max(dot(n, sun), 0.0) + 0.12 * abs(n.z);
        c = c * shade * 1.15;
        // A 1 m grid on the floor's top faces.
        if (n.y > 0.5 && abs(i.world.y) < 0.03) {
            let g = abs(fract(i.world.xz) - vec2<f32>(0.5, 0.5));
            if (max(g.x, g.y) > 0.475) {
                c = c * 0.55;
            }
        }
    }
    // Distance fog: near things crisp, far things fade into the dark.
    let f = clamp((i.depth - 5.0) / 18.0, 0.0, 0.85);
    c = mix(c, FOG, f);
    return vec4<f32>(c, 1.0);
}
"#;

/// Unit cube centred on the origin: 36 vertices of (position, normal).
fn cube() -> Vec<u8> {
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ];
    let mut out = Vec::new();
    for (n, a, b) in faces {
        let corner =
            |s: f32, t: f32| [0, 1, 2].map(|k| 0.5 * n[k] + 0.5 * s * a[k] + 0.5 * t * b[k]);
        let quad = [
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        ];
        for p in quad {
            for v in p.iter().chain(&n) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    out
}

/// A viewport in physical pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Viewport {
    pub x: f32,
    pub y: f32,
    pub w: f32,
    pub h: f32,
}

/// One batch of boxes drawn with one camera into one viewport.
#[derive(Debug)]
pub struct View<'a> {
    pub viewport: Viewport,
    pub view_proj: Mat4,
    pub boxes: &'a [Instance],
    /// Version of `boxes`: when every view's key is non-zero and equal to the
    /// previous frame's, the instance buffer is reused (no re-upload). 0: always upload.
    pub key: u64,
}

#[derive(Debug)]
pub struct Renderer {
    pub format: wgpu::TextureFormat,
    pipeline: wgpu::RenderPipeline,
    cube: wgpu::Buffer,
    uniforms: Vec<(wgpu::Buffer, wgpu::BindGroup)>,
    layout: wgpu::BindGroupLayout,
    instances: Option<wgpu::Buffer>,
    depth: Option<(u32, u32, wgpu::TextureView)>,
    bytes: Vec<u8>,
    /// Keys and instance ranges of the last upload.
    uploaded: Vec<u64>,
    ranges: Vec<(u64, u32)>,
}

pub const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth24Plus;

impl Renderer {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Renderer {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("boxes"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                // The fragment shader reads the camera too (lit or flat).
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("boxes"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let vertex_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attrs =
            wgpu::vertex_attr_array![2 => Float32x3, 3 => Float32x3, 4 => Float32x4];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("boxes"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[
                    Some(wgpu::VertexBufferLayout {
                        array_stride: 24,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &vertex_attrs,
                    }),
                    Some(wgpu::VertexBufferLayout {
                        array_stride: (INSTANCE_FLOATS * 4) as u64,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes: &instance_attrs,
                    }),
                ],
            },
            primitive: wgpu::PrimitiveState {
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let cube = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("cube"),
            contents: &cube(),
            usage: wgpu::BufferUsages::VERTEX,
        });
        Renderer {
            format,
            pipeline,
            cube,
            uniforms: Vec::new(),
            layout,
            instances: None,
            depth: None,
            bytes: Vec::new(),
            uploaded: Vec::new(),
            ranges: Vec::new(),
        }
    }

    /// Draws `views` into `target` (size `w`×`h` physical pixels), clearing it first.
    pub fn draw(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        target: &wgpu::TextureView,
        (w, h): (u32, u32),
        views: &[View<'_>],
    ) {
        if self.depth.as_ref().is_none_or(|d| (d.0, d.1) != (w, h)) {
            let t = device.create_texture(&wgpu::TextureDescriptor {
                label: Some("depth"),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            });
            self.depth = Some((w, h, t.create_view(&Default::default())));
        }
        while self.uniforms.len() < views.len() {
            let buf = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("camera"),
                size: 64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("camera"),
                layout: &self.layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buf.as_entire_binding(),
                }],
            });
            self.uniforms.push((buf, bg));
        }
        for (v, (buf, _)) in views.iter().zip(&self.uniforms) {
            let m: Vec<u8> = v.view_proj.iter().flat_map(|f| f.to_le_bytes()).collect();
            queue.write_buffer(buf, 0, &m);
        }
        let reuse = self.instances.is_some()
            && views.iter().all(|v| v.key != 0)
            && views
                .iter()
                .map(|v| v.key)
                .eq(self.uploaded.iter().copied());
        if !reuse {
            self.bytes.clear();
            self.ranges.clear();
            for v in views {
                let start = self.bytes.len() as u64;
                for b in v.boxes {
                    b.write(&mut self.bytes);
                }
                self.ranges.push((start, v.boxes.len() as u32));
            }
            let need = (self.bytes.len() as u64).max(64);
            if self.instances.as_ref().is_none_or(|b| b.size() < need) {
                self.instances = Some(device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("instances"),
                    size: need.next_power_of_two(),
                    usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }));
            }
            if !self.bytes.is_empty() {
                queue.write_buffer(self.instances.as_ref().unwrap(), 0, &self.bytes);
            }
            self.uploaded = views.iter().map(|v| v.key).collect();
        }
        let instances = self.instances.as_ref().unwrap();
        let ranges = self.ranges.clone();
        let mut enc = device.create_command_encoder(&Default::default());
        {
            let depth = &self.depth.as_ref().unwrap().2;
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: SKY[0],
                            g: SKY[1],
                            b: SKY[2],
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_vertex_buffer(0, self.cube.slice(..));
            for ((v, (_, bg)), (start, n)) in views.iter().zip(&self.uniforms).zip(ranges) {
                let vp = v.viewport;
                let x0 = vp.x.max(0.0).min(w as f32);
                let y0 = vp.y.max(0.0).min(h as f32);
                let x1 = (vp.x + vp.w).min(w as f32);
                let y1 = (vp.y + vp.h).min(h as f32);
                if n == 0 || x1 - x0 < 1.0 || y1 - y0 < 1.0 {
                    continue;
                }
                pass.set_viewport(x0, y0, x1 - x0, y1 - y0, 0.0, 1.0);
                pass.set_scissor_rect(x0 as u32, y0 as u32, (x1 - x0) as u32, (y1 - y0) as u32);
                pass.set_bind_group(0, bg, &[]);
                pass.set_vertex_buffer(1, instances.slice(start..));
                pass.draw(0..36, 0..n);
            }
        }
        queue.submit([enc.finish()]);
    }
}
