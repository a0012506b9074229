//! Directions (docs/CONVENTIONS.md §2): x → right ear, y → front, z → up. Azimuth θ in (−180°,
//! 180°], 0° front, +90° right; elevation φ in [−90°, 90°]. Unit vector
//! `(cos φ sin θ, cos φ cos θ, sin φ)`.

use serde::{Deserialize, Serialize};

/// A direction in degrees, docs/CONVENTIONS.md §2 convention.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Direction {
    pub azimuth: f32,
    pub elevation: f32,
}

impl Direction {
    /// A direction with the azimuth wrapped into (−180, 180] and elevation clamped to ±90.
    pub fn new(azimuth: f32, elevation: f32) -> Self {
        Self { azimuth: wrap_azimuth(azimuth), elevation: elevation.clamp(-90.0, 90.0) }
    }

    /// The unit vector (x right, y front, z up).
    pub fn to_vector(self) -> [f32; 3] {
        let (t, p) = (self.azimuth.to_radians(), self.elevation.to_radians());
        [p.cos() * t.sin(), p.cos() * t.cos(), p.sin()]
    }

    /// The direction of a (not necessarily unit) vector; `None` for the zero vector.
    pub fn from_vector(v: [f32; 3]) -> Option<Self> {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n > 1e-12) {
            return None;
        }
        let el = (v[2] / n).clamp(-1.0, 1.0).asin().to_degrees();
        let az = if v[0].abs() < 1e-12 * n && v[1].abs() < 1e-12 * n { 0.0 } else { v[0].atan2(v[1]).to_degrees() };
        Some(Self::new(az, el))
    }

    /// Great-circle angle to another direction, degrees.
    pub fn angle_to(self, other: Direction) -> f32 {
        angle_between(self.to_vector(), other.to_vector())
    }
}

/// The cone of confusion through `d`: `n` directions evenly spaced around the circle of all
/// directions with `d`'s lateral angle (the angle from the median plane towards the ear
/// axis, `asin x`), starting at `d` itself. A rigid spherical head gives every direction on
/// it the same ITD and ILD, so only the pinna's spectral cues tell them apart (front/back
/// and up/down). It shrinks to the ear point at ±90° and is the median plane at 0°.
pub fn cone_of_confusion(d: Direction, n: usize) -> Vec<Direction> {
    let (lateral, polar0) = interaural_polar((f64::from(d.azimuth), f64::from(d.elevation)));
    let lateral = lateral.to_radians() as f32;
    (0..n)
        .map(|i| {
            let psi = polar0.to_radians() as f32 + std::f32::consts::TAU * i as f32 / n as f32;
            let v = [lateral.sin(), lateral.cos() * psi.cos(), lateral.cos() * psi.sin()];
            Direction::from_vector(v).unwrap_or(d)
        })
        .collect()
}

/// Interaural-polar coordinates `(lateral λ, polar ψ)` in degrees of an (azimuth, elevation)
/// direction: `λ = asin x` in [−90°, 90°] (+ right), `ψ = atan2(z, y)` in (−180°, 180°]
/// (0° front, 90° up, ±180° back). The cone of confusion is the set of one λ.
pub fn interaural_polar((az, el): (f64, f64)) -> (f64, f64) {
    let (t, p) = (az.to_radians(), el.to_radians());
    let (x, y, z) = (p.cos() * t.sin(), p.cos() * t.cos(), p.sin());
    (x.clamp(-1.0, 1.0).asin().to_degrees(), z.atan2(y).to_degrees())
}

/// Wraps an azimuth in degrees into (−180, 180].
pub fn wrap_azimuth(az: f32) -> f32 {
    let mut a = az % 360.0;
    if a <= -180.0 {
        a += 360.0;
    } else if a > 180.0 {
        a -= 360.0;
    }
    a
}

/// Angle between two vectors in degrees (0 when either is zero).
pub fn angle_between(a: [f32; 3], b: [f32; 3]) -> f32 {
    let dot = f64::from(a[0]) * f64::from(b[0]) + f64::from(a[1]) * f64::from(b[1]) + f64::from(a[2]) * f64::from(b[2]);
    let na = (a.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>()).sqrt();
    let nb = (b.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>()).sqrt();
    if na < 1e-12 || nb < 1e-12 {
        return 0.0;
    }
    (dot / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees() as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interaural_polar_coordinates_follow_the_spec_axes() {
        let near =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-9 && crate::metrics::azimuth_gap(a.1, b.1) < 1e-9;
        assert!(near(interaural_polar((0.0, 0.0)), (0.0, 0.0)), "front");
        assert!(near(interaural_polar((180.0, 0.0)), (0.0, 180.0)), "back");
        assert!(near(interaural_polar((0.0, 90.0)), (0.0, 90.0)), "up");
        assert!(near(interaural_polar((0.0, -40.0)), (0.0, -40.0)), "median plane below");
        assert!((interaural_polar((90.0, 0.0)).0 - 90.0).abs() < 1e-9, "right ear");
        assert!((interaural_polar((-30.0, 0.0)).0 + 30.0).abs() < 1e-9, "30° left");
        // One cone: az 60° at el 0 and az 120° (its front/back mirror) share λ = 60°,
        // with ψ 0° and 180°; az 90° el 30° lies on the λ = 60° cone straight up.
        let (a, b, c) = (interaural_polar((60.0, 0.0)), interaural_polar((120.0, 0.0)), interaural_polar((90.0, 30.0)));
        assert!(near(a, (60.0, 0.0)) && near(b, (60.0, 180.0)) && near(c, (60.0, 90.0)), "{a:?} {b:?} {c:?}");
    }

    #[test]
    fn the_cone_of_confusion_keeps_the_lateral_angle_and_holds_the_front_back_mirror() {
        let d = Direction::new(40.0, 10.0);
        let ring = cone_of_confusion(d, 72);
        assert_eq!(ring.len(), 72);
        assert!(ring[0].angle_to(d) < 1e-3, "starts at the direction itself: {:?}", ring[0]);
        let x = d.to_vector()[0];
        for p in &ring {
            assert!((p.to_vector()[0] - x).abs() < 1e-5, "{p:?} is off the cone");
        }
        // The front/back mirror (180° − θ, same elevation) and the up/down one lie on it.
        for m in [Direction::new(140.0, 10.0), Direction::new(40.0, -10.0)] {
            let near = ring.iter().map(|p| p.angle_to(m)).fold(f32::INFINITY, f32::min);
            assert!(near < 3.0, "{m:?} is {near}° from the ring");
        }
        // Neighbours are evenly spaced: chord angle 360°/72 times the cone's radius cos λ.
        let step = ring[0].angle_to(ring[1]);
        let want = 5.0 * x.asin().cos();
        assert!((step - want).abs() < 0.05, "{step} vs {want}");
        // The median plane is a great circle through front, up, back, down; the ear a point.
        let median = cone_of_confusion(Direction::new(0.0, 0.0), 4);
        let want = [(0.0, 0.0), (0.0, 90.0), (180.0, 0.0), (0.0, -90.0)];
        for (p, (az, el)) in median.iter().zip(want) {
            assert!(p.angle_to(Direction::new(az, el)) < 1e-3, "{p:?}");
        }
        assert!(cone_of_confusion(Direction::new(-90.0, 0.0), 8)
            .iter()
            .all(|p| p.angle_to(Direction::new(-90.0, 0.0)) < 0.1));
    }

    #[test]
    fn axes_follow_spec() {
        let v = Direction::new(90.0, 0.0).to_vector();
        assert!((v[0] - 1.0).abs() < 1e-6 && v[1].abs() < 1e-6, "+90° is the right ear (x)");
        let v = Direction::new(0.0, 0.0).to_vector();
        assert!((v[1] - 1.0).abs() < 1e-6, "0° is the front (y)");
        let v = Direction::new(0.0, 90.0).to_vector();
        assert!((v[2] - 1.0).abs() < 1e-6, "+90° elevation is up (z)");
    }

    #[test]
    fn round_trip_and_wrap() {
        for az in (-179..=180).step_by(7) {
            for el in (-80..=80).step_by(20) {
                let d = Direction::new(az as f32, el as f32);
                let back = Direction::from_vector(d.to_vector()).unwrap();
                assert!(d.angle_to(back) < 1e-2, "{d:?} -> {back:?}");
            }
        }
        assert_eq!(wrap_azimuth(-180.0), 180.0);
        assert_eq!(wrap_azimuth(270.0), -90.0);
        assert_eq!(wrap_azimuth(540.0), 180.0);
        assert!(Direction::from_vector([0.0; 3]).is_none());
        assert!((Direction::new(179.0, 0.0).angle_to(Direction::new(-179.0, 0.0)) - 2.0).abs() < 1e-3);
    }
}
