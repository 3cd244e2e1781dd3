//! Column-major 4×4 matrices for the two views (wgpu clip space, depth 0..1).

use crate::scene::EYE_HEIGHT;

pub type Mat4 = [f32; 16];

pub fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut m = [0.0; 16];
    for c in 0..4 {
        for r in 0..4 {
            m[c * 4 + r] = (0..4).map(|k| a[k * 4 + r] * b[c * 4 + k]).sum();
        }
    }
    m
}

/// Perspective projection from a horizontal field of view (radians).
pub fn perspective_h(hfov: f32, aspect: f32, near: f32, far: f32) -> Mat4 {
    let sx = 1.0 / (hfov / 2.0).tan();
    let sy = sx * aspect;
    let a = far / (near - far);
    [
        sx,
        0.0,
        0.0,
        0.0, //
        0.0,
        sy,
        0.0,
        0.0, //
        0.0,
        0.0,
        a,
        -1.0, //
        0.0,
        0.0,
        a * near,
        0.0,
    ]
}

/// View matrix of an eye at `eye` looking along heading `yaw` (radians; 0 = north = −z,
/// π/2 = east = +x), level.
pub fn fps_view(eye: [f32; 3], yaw: f32) -> Mat4 {
    look_view(eye, yaw, 0.0)
}

/// View matrix of an eye at `eye` looking along heading `yaw` (as
/// [`fps_view`]) and tilted down by `pitch` radians.
pub fn look_view(eye: [f32; 3], yaw: f32, pitch: f32) -> Mat4 {
    let (sp, cp) = (pitch.sin(), pitch.cos());
    let f = [yaw.sin() * cp, -sp, -yaw.cos() * cp];
    let r = [yaw.cos(), 0.0, yaw.sin()];
    // up = r × f
    let u = [
        r[1] * f[2] - r[2] * f[1],
        r[2] * f[0] - r[0] * f[2],
        r[0] * f[1] - r[1] * f[0],
    ];
    let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    [
        r[0],
        u[0],
        -f[0],
        0.0, //
        r[1],
        u[1],
        -f[1],
        0.0, //
        r[2],
        u[2],
        -f[2],
        0.0, //
        -dot(r, eye),
        -dot(u, eye),
        dot(f, eye),
        1.0,
    ]
}

/// Vertical field of view of the first-person camera (radians, 69°): a
/// game's usual, wide enough to see the cell in front on the floor.
pub const VFOV: f32 = 1.2;
/// How far the first-person camera looks down (radians, 21°): what lies on
/// the cell in front is drawn a fifth of the way up the view, above the
/// target line, and 14° above the horizontal are still in the picture.
pub const PITCH: f32 = 0.36;
/// How far behind the cell centre the eye sits (m), so the cell in front is
/// in the picture; at most 0.45, so the near plane (0.05 m) stays inside the
/// participant's own cell even with a wall behind.
pub const EYE_BACK: f32 = 0.45;

/// The horizontal field of view of the first-person camera for a viewport
/// of `aspect`: that of [`VFOV`], and never narrower than `hfov` (the
/// participant's field of view).
pub fn view_hfov(hfov: f32, aspect: f32) -> f32 {
    let h = 2.0 * ((VFOV / 2.0).tan() * aspect).atan();
    h.max(hfov)
}

/// Top-down orthographic view of the rectangle `[0,w]×[0,h]` (x east, z south; north up),
/// fitted into a viewport of aspect `aspect` (width / height), top-aligned. Higher y is nearer.
pub fn map_view(w: f32, h: f32, aspect: f32) -> Mat4 {
    let (mut hw, mut hh) = (w / 2.0 * 1.03, h / 2.0 * 1.03);
    if hw / hh < aspect {
        hw = hh * aspect;
    } else {
        hh = hw / aspect;
    }
    // Centred horizontally, aligned to the top (the chat panel sits below the plan).
    let (cx, cz) = (w / 2.0, hh - h * 0.015);
    [
        1.0 / hw,
        0.0,
        0.0,
        0.0, //
        0.0,
        0.0,
        -0.1,
        0.0, //
        0.0,
        -1.0 / hh,
        0.0,
        0.0, //
        -cx / hw,
        cz / hh,
        0.5,
        1.0,
    ]
}

/// [`map_view`] of the rectangle [x0, x0+w]×[z0, z0+h] (a part of the plan).
pub fn map_view_rect(x0: f32, z0: f32, w: f32, h: f32, aspect: f32) -> Mat4 {
    let mut t = [0.0; 16];
    for k in 0..4 {
        t[k * 5] = 1.0;
    }
    t[12] = -x0;
    t[14] = -z0;
    mul(&map_view(w, h, aspect), &t)
}

/// Projects a world point with `m`; returns normalized device x, y (−1..1).
pub fn project(m: &Mat4, p: [f32; 3]) -> [f32; 2] {
    let v = [p[0], p[1], p[2], 1.0];
    let o: [f32; 4] = std::array::from_fn(|r| (0..4).map(|k| m[k * 4 + r] * v[k]).sum());
    [o[0] / o[3], o[1] / o[3]]
}

/// Heading angle of a direction index (0 north, 1 east, 2 south, 3 west).
pub fn yaw_of(dir: u8) -> f32 {
    dir as f32 * std::f32::consts::FRAC_PI_2
}

/// Interpolates between two headings the short way round.
pub fn lerp_yaw(a: f32, b: f32, t: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let mut d = (b - a) % TAU;
    if d > PI {
        d -= TAU;
    } else if d < -PI {
        d += TAU;
    }
    a + d * t
}

/// The first-person camera of an agent a fraction `t` (0..=1) of the way from
/// pose `from` to pose `to` (cell index on a plan `width` cells wide, direction
/// index), with horizontal field of view `hfov` (radians). A move of more than
/// 3.5 cells (a jump) is not interpolated.
pub fn follow(
    width: usize,
    from: (u32, u8),
    to: (u32, u8),
    t: f32,
    hfov: f32,
    aspect: f32,
) -> Mat4 {
    let (x, z, yaw) = eye_pose(width, from, to, t);
    let (f, r) = ([yaw.sin(), -yaw.cos()], EYE_BACK);
    mul(
        &perspective_h(view_hfov(hfov, aspect), aspect, 0.05, 200.0),
        &look_view([x - f[0] * r, EYE_HEIGHT, z - f[1] * r], yaw, PITCH),
    )
}

/// Where the first-person eye is (cell-centre x, z and heading) a fraction
/// `t` of the way from pose `from` to pose `to`; a move of more than 3.5
/// cells (a jump) is not interpolated.
pub fn eye_pose(width: usize, from: (u32, u8), to: (u32, u8), t: f32) -> (f32, f32, f32) {
    let centre = |c: u32| {
        (
            (c as usize % width) as f32 + 0.5,
            (c as usize / width) as f32 + 0.5,
        )
    };
    let (x1, z1) = centre(to.0);
    let (x0, z0) = centre(from.0);
    let (x, z) = if (x1 - x0).abs() + (z1 - z0).abs() > 3.5 {
        (x1, z1)
    } else {
        (x0 + (x1 - x0) * t, z0 + (z1 - z0) * t)
    };
    (x, z, lerp_yaw(yaw_of(from.1), yaw_of(to.1), t))
}

/// Projects a world point with `m` into a viewport `(x, y, w, h)` (CSS
/// pixels); `None` when it is behind the camera.
pub fn to_screen(m: &Mat4, p: [f32; 3], vp: (f32, f32, f32, f32)) -> Option<(f32, f32)> {
    let v = [p[0], p[1], p[2], 1.0];
    let o: [f32; 4] = std::array::from_fn(|r| (0..4).map(|k| m[k * 4 + r] * v[k]).sum());
    if o[3] <= 0.05 {
        return None;
    }
    let (nx, ny) = (o[0] / o[3], o[1] / o[3]);
    Some((
        vp.0 + (nx + 1.0) / 2.0 * vp.2,
        vp.1 + (1.0 - ny) / 2.0 * vp.3,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apply(m: &Mat4, p: [f32; 3]) -> [f32; 3] {
        let v = [p[0], p[1], p[2], 1.0];
        let mut o = [0.0; 4];
        for r in 0..4 {
            o[r] = (0..4).map(|k| m[k * 4 + r] * v[k]).sum();
        }
        [o[0] / o[3], o[1] / o[3], o[2] / o[3]]
    }

    #[test]
    fn looking_east_puts_east_in_the_centre_and_south_on_the_right() {
        let vp = mul(
            &perspective_h(51f32.to_radians(), 1.5, 0.05, 100.0),
            &fps_view([0.0, 1.6, 0.0], yaw_of(1)),
        );
        let c = apply(&vp, [5.0, 1.6, 0.0]);
        assert!(c[0].abs() < 1e-4 && c[1].abs() < 1e-4 && c[2] > 0.0 && c[2] < 1.0);
        let s = apply(&vp, [5.0, 1.6, 1.0]);
        assert!(s[0] > 0.0, "south is to the right when facing east");
        // 25.5° off-axis is at the edge of the view.
        let e = apply(&vp, [5.0, 1.6, 5.0 * 25.5f32.to_radians().tan()]);
        assert!((e[0] - 1.0).abs() < 1e-3);
    }

    #[test]
    fn map_view_rect_fits_the_rectangle() {
        let m = map_view_rect(50.0, 10.0, 20.0, 20.0, 1.0);
        let a = project(&m, [50.0, 0.0, 10.0]);
        let b = project(&m, [70.0, 0.0, 30.0]);
        assert!(a[0] < -0.9 && a[1] > 0.9, "{a:?}");
        assert!(b[0] > 0.9 && b[1] < -0.9, "{b:?}");
    }

    #[test]
    fn the_first_person_camera_sees_the_cell_in_front() {
        // Facing east from cell (5, 5) of a plan 10 wide: the far half of
        // the cell in front, on the floor, is in the picture, below the centre.
        let m = follow(10, (55, 1), (55, 1), 1.0, 51f32.to_radians(), 1.2);
        let p = apply(&m, [6.8, 0.0, 5.5]);
        assert!(p[0].abs() < 0.05 && p[1] > -1.0 && p[1] < 0.0, "{p:?}");
        // The horizon is above the centre.
        let h = apply(&m, [20.0, EYE_HEIGHT, 5.5]);
        assert!(h[1] > 0.0 && h[1] < 1.0, "{h:?}");
        assert!(view_hfov(51f32.to_radians(), 1.2) > 51f32.to_radians());
    }

    #[test]
    fn map_is_north_up() {
        let m = map_view(100.0, 50.0, 1.0);
        let nw = apply(&m, [0.0, 0.0, 0.0]);
        let se = apply(&m, [100.0, 0.0, 50.0]);
        assert!(nw[0] < 0.0 && se[0] > 0.0 && nw[1] > se[1]);
        assert!(nw[1] > 0.95 && nw[1] <= 1.0, "top-aligned: {nw:?}");
        assert!(apply(&m, [0.0, 0.3, 0.0])[2] < apply(&m, [0.0, 0.0, 0.0])[2]);
    }
}
