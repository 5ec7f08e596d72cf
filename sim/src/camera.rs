//! The front camera: 640×360 with the PTAM ATAN ("FOV") model tum_ardrone calibrated
//! for the AR.Drone 2.0 (fx/W 0.771557, fy/H 1.368560, cx/W 0.552779, cy/H 0.444056,
//! ω 1.156010 rad): about 71° across, with the lens's strong barrel distortion.
//!
//! Camera frame: x right, y down, z forward (out of the lens).

use crate::dynamics::Body;

/// Where the lens sits on the airframe: 0.21 m ahead of the centre.
pub const FRONT_CAMERA_OFFSET: f64 = 0.21;
/// And above the airframe's reference point, which rests on the ground when landed.
pub const FRONT_CAMERA_HEIGHT: f64 = 0.05;

#[derive(Debug, Clone)]
pub struct Camera {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// ATAN model distortion parameter, radians (0 = pinhole).
    pub omega: f64,
    /// Per-pixel ray directions in the camera frame (unit length), row-major.
    rays: Vec<[f32; 3]>,
}

impl Camera {
    pub fn new(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64, omega: f64) -> Self {
        let mut cam = Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            omega,
            rays: Vec::new(),
        };
        cam.rays = (0..height)
            .flat_map(|v| (0..width).map(move |u| (u, v)))
            .map(|(u, v)| {
                let d = cam.unproject(u as f64 + 0.5, v as f64 + 0.5);
                [d[0] as f32, d[1] as f32, d[2] as f32]
            })
            .collect();
        cam
    }

    /// The AR.Drone 2.0 front camera at 640×360.
    pub fn ardrone_front() -> Self {
        let (w, h) = (640.0, 360.0);
        Self::new(
            640,
            360,
            0.771557 * w,
            1.368560 * h,
            0.552779 * w,
            0.444056 * h,
            1.156010,
        )
    }

    /// Radial distortion: undistorted radius (on the z = 1 plane) to distorted.
    fn distort(&self, ru: f64) -> f64 {
        if self.omega == 0.0 || ru < 1e-9 {
            return ru;
        }
        (2.0 * ru * (self.omega / 2.0).tan()).atan() / self.omega
    }

    fn undistort(&self, rd: f64) -> f64 {
        if self.omega == 0.0 || rd < 1e-9 {
            return rd;
        }
        (rd * self.omega).tan() / (2.0 * (self.omega / 2.0).tan())
    }

    /// The pixel a point in the camera frame lands on, if it is in front of the lens.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        if p[2] <= 1e-6 {
            return None;
        }
        let (x, y) = (p[0] / p[2], p[1] / p[2]);
        let ru = x.hypot(y);
        let scale = if ru < 1e-12 {
            1.0
        } else {
            self.distort(ru) / ru
        };
        Some([self.fx * x * scale + self.cx, self.fy * y * scale + self.cy])
    }

    /// The unit ray through a pixel position, in the camera frame.
    pub fn unproject(&self, u: f64, v: f64) -> [f64; 3] {
        let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        let rd = xd.hypot(yd);
        let scale = if rd < 1e-12 {
            1.0
        } else {
            self.undistort(rd) / rd
        };
        let (x, y) = (xd * scale, yd * scale);
        let n = (x * x + y * y + 1.0).sqrt();
        [x / n, y / n, 1.0 / n]
    }

    /// The precomputed ray of pixel `i` (row-major).
    pub fn ray(&self, i: usize) -> [f32; 3] {
        self.rays[i]
    }

    /// The widest angle between the optical axis and a pixel's ray (a corner's),
    /// radians: nothing farther off the axis is in the picture.
    pub fn max_ray_angle(&self) -> f64 {
        let (w, h) = (self.width as usize, self.height as usize);
        [0, w - 1, (h - 1) * w, h * w - 1]
            .into_iter()
            .filter_map(|i| self.rays.get(i))
            .map(|r| f64::from(r[2]).clamp(-1.0, 1.0).acos())
            .fold(0.0, f64::max)
    }

    pub fn pixels(&self) -> usize {
        self.rays.len()
    }
}

/// A camera's placement in the world: its centre and its axes (world vectors).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub origin: [f64; 3],
    pub right: [f64; 3],
    pub down: [f64; 3],
    pub forward: [f64; 3],
}

impl Pose {
    /// The airframe's axes in the world (x north, y east, z up; yaw clockwise,
    /// pitch < 0 nose down, roll > 0 right side down).
    pub fn of_body(
        body: &Body,
    ) -> (
        /* forward */ [f64; 3],
        /* right */ [f64; 3],
        /* up */ [f64; 3],
    ) {
        let (sy, cy) = body.yaw.sin_cos();
        let (sp, cp) = body.pitch.sin_cos();
        let (sr, cr) = body.roll.sin_cos();
        let f_h = [cy, sy, 0.0];
        let r_h = [-sy, cy, 0.0];
        let up = [0.0, 0.0, 1.0];
        let forward = add(scale(f_h, cp), scale(up, sp));
        let up1 = sub(scale(up, cp), scale(f_h, sp));
        let right = sub(scale(r_h, cr), scale(up1, sr));
        let up2 = add(scale(up1, cr), scale(r_h, sr));
        (forward, right, up2)
    }

    /// The front camera of a drone with this body state.
    pub fn front_camera(body: &Body) -> Self {
        let (forward, right, up) = Self::of_body(body);
        let lens = add(
            scale(forward, FRONT_CAMERA_OFFSET),
            scale(up, FRONT_CAMERA_HEIGHT),
        );
        Self {
            origin: add(body.position, lens),
            right,
            down: scale(up, -1.0),
            forward,
        }
    }

    /// A world point in this camera's frame.
    pub fn to_camera(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.origin);
        [dot(d, self.right), dot(d, self.down), dot(d, self.forward)]
    }

    /// A camera-frame direction in the world.
    pub fn to_world_dir(&self, d: [f32; 3]) -> [f64; 3] {
        let [x, y, z] = d.map(f64::from);
        [
            self.right[0] * x + self.down[0] * y + self.forward[0] * z,
            self.right[1] * x + self.down[1] * y + self.forward[1] * z,
            self.right[2] * x + self.down[2] * y + self.forward[2] * z,
        ]
    }
}

pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub fn scale(a: [f64; 3], k: f64) -> [f64; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_and_unproject_are_inverse() {
        let cam = Camera::ardrone_front();
        for &(u, v) in &[(10.0, 10.0), (320.0, 180.0), (630.0, 350.0), (100.0, 300.0)] {
            let ray = cam.unproject(u, v);
            let back = cam
                .project([ray[0] * 3.0, ray[1] * 3.0, ray[2] * 3.0])
                .unwrap();
            assert!(
                (back[0] - u).abs() < 1e-6 && (back[1] - v).abs() < 1e-6,
                "{u},{v} -> {back:?}"
            );
        }
        assert!(cam.project([0.0, 0.0, -1.0]).is_none());
    }

    #[test]
    fn field_of_view_is_about_71_degrees() {
        let cam = Camera::ardrone_front();
        let left = cam.unproject(0.0, cam.cy);
        let right = cam.unproject(640.0, cam.cy);
        let hfov = (left[0].atan2(left[2]).abs() + right[0].atan2(right[2])).to_degrees();
        assert!((68.0..75.0).contains(&hfov), "{hfov}");
    }

    #[test]
    fn camera_looks_along_the_nose() {
        let body = Body::at([0.0, 0.0, 1.0], 0.0);
        let pose = Pose::front_camera(&body);
        assert_eq!(
            pose.origin,
            [FRONT_CAMERA_OFFSET, 0.0, 1.0 + FRONT_CAMERA_HEIGHT]
        );
        // A point 5 m north, 1 m east, level with the lens: ahead, to the right.
        let p = pose.to_camera([5.0, 1.0, 1.0 + FRONT_CAMERA_HEIGHT]);
        assert!(p[2] > 4.0 && p[0] > 0.9 && p[1].abs() < 1e-9);
        // Facing east (yaw 90° clockwise), north is to the left.
        let east = Pose::front_camera(&Body::at([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2));
        assert!(east.to_camera([1.0, 5.0, 1.0])[0] < 0.0);
        // Nose down: the camera looks below the horizon, a level point is higher in
        // the image (negative y is up).
        let mut tilted = body;
        tilted.pitch = -0.2;
        assert!(Pose::front_camera(&tilted).to_camera([5.0, 0.0, 1.0])[1] < 0.0);
    }
}
