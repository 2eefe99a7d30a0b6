//! A flat wall the simulated arm's tool tip can press on (a tissue or table surface): the
//! contact a bilateral slave meets, as a force at the tip rather than a torque at one
//! joint.

use nalgebra::Vector3;

/// A half-space bounded by a plane through `point_m` with outward unit normal `normal`
/// (pointing into free space), both in the arm's base frame. The tool frame's origin
/// (the tip) inside it is pushed out by a spring-damper along the normal, which never
/// pulls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipWall {
    pub point_m: [f64; 3],
    /// Unit length (see [`TipWall::new`]).
    pub normal: [f64; 3],
    /// N/m.
    pub stiffness_n_per_m: f64,
    /// N*s/m.
    pub damping_n_s_per_m: f64,
}

impl TipWall {
    /// `normal` is normalised; `None` for a zero or non-finite normal or a negative or
    /// non-finite stiffness or damping.
    pub fn new(
        point_m: [f64; 3],
        normal: [f64; 3],
        stiffness_n_per_m: f64,
        damping_n_s_per_m: f64,
    ) -> Option<Self> {
        let n = Vector3::from(normal);
        let len = n.norm();
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(len.is_finite() && len > 0.0 && ok(stiffness_n_per_m) && ok(damping_n_s_per_m))
            || point_m.iter().any(|p| !p.is_finite())
        {
            return None;
        }
        let n = n / len;
        Some(Self {
            point_m,
            normal: [n[0], n[1], n[2]],
            stiffness_n_per_m,
            damping_n_s_per_m,
        })
    }

    /// How far the tip at `tip_m` is inside the wall, m (<= 0 outside).
    pub fn depth_m(&self, tip_m: &Vector3<f64>) -> f64 {
        (Vector3::from(self.point_m) - tip_m).dot(&Vector3::from(self.normal))
    }

    /// The force the wall applies to the tip at position `tip_m` moving at
    /// `tip_velocity_m_s`, base frame, N: `n*max(0, k*depth - c*(v.n))` inside, zero
    /// outside.
    pub fn force_n(&self, tip_m: &Vector3<f64>, tip_velocity_m_s: &Vector3<f64>) -> Vector3<f64> {
        let depth = self.depth_m(tip_m);
        if depth <= 0.0 {
            return Vector3::zeros();
        }
        let n = Vector3::from(self.normal);
        let push =
            self.stiffness_n_per_m * depth - self.damping_n_s_per_m * tip_velocity_m_s.dot(&n);
        n * push.max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_pushes_along_its_normal_only_when_penetrated_and_never_pulls() {
        // Floor at z = 0.1 facing up (normal given unnormalised), 2000 N/m, 10 N*s/m.
        let w = TipWall::new([0.0, 0.0, 0.1], [0.0, 0.0, 2.0], 2000.0, 10.0).unwrap();
        assert_eq!(w.normal, [0.0, 0.0, 1.0]);
        let still = Vector3::zeros();
        assert_eq!(
            w.force_n(&Vector3::new(0.3, 0.0, 0.11), &still),
            Vector3::zeros()
        );
        // 2 mm deep, moving down at 0.05 m/s: 2000*0.002 + 10*0.05 = 4.5 N up.
        let f = w.force_n(
            &Vector3::new(0.3, -0.2, 0.098),
            &Vector3::new(1.0, 0.0, -0.05),
        );
        assert!((f - Vector3::new(0.0, 0.0, 4.5)).norm() < 1e-12, "{f}");
        // Leaving fast: damping would pull, the wall does not.
        let f = w.force_n(&Vector3::new(0.0, 0.0, 0.099), &Vector3::new(0.0, 0.0, 1.0));
        assert_eq!(f, Vector3::zeros());
        assert!(TipWall::new([0.0; 3], [0.0; 3], 1.0, 0.0).is_none());
        assert!(TipWall::new([0.0; 3], [0.0, 0.0, 1.0], -1.0, 0.0).is_none());
    }
}
