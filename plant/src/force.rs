//! The internal wrench of a grasp: of the wrenches the arms put on the object, the part
//! that cancels across them (squeezes, pulls apart or twists the object) as opposed to the
//! part that carries its weight and accelerates it.
//!
//! With every wrench taken about one point (the object's centre), the grasp matrix maps
//! the arms' wrenches `w_i` to their sum; its pseudo-inverse shares the sum equally, so the
//! internal part of arm `i`'s wrench is `w_i - mean(w)` (it sums to zero). Pure math, no
//! allocation.

use nalgebra::Vector3;

/// A wrench on the object about its centre, world axes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Force (N).
    pub force: Vector3<f64>,
    /// Torque about the object's centre (N m).
    pub torque: Vector3<f64>,
}

/// The largest internal force (N) and torque (N m) of one arm among `wrenches` (zero for
/// fewer than two arms: one arm cannot squeeze).
pub fn internal(wrenches: &[Wrench]) -> (f64, f64) {
    if wrenches.len() < 2 {
        return (0.0, 0.0);
    }
    let n = wrenches.len() as f64;
    let (mut f, mut t) = (Vector3::zeros(), Vector3::zeros());
    for w in wrenches {
        f += w.force;
        t += w.torque;
    }
    let (f, t) = (f / n, t / n);
    wrenches.iter().fold((0.0f64, 0.0f64), |(fm, tm), w| {
        (fm.max((w.force - f).norm()), tm.max((w.torque - t).norm()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(f: [f64; 3], t: [f64; 3]) -> Wrench {
        Wrench {
            force: Vector3::from(f),
            torque: Vector3::from(t),
        }
    }

    #[test]
    fn carrying_the_weight_is_no_internal_force_and_a_squeeze_is() {
        // Each arm holds half of a 1 kg object: no internal force.
        let carry = [
            w([0.0, 0.0, 4.905], [0.0; 3]),
            w([0.0, 0.0, 4.905], [0.0; 3]),
        ];
        assert_eq!(internal(&carry), (0.0, 0.0));
        // The same, plus 3 N of squeeze along x and a 0.2 N m twist about x.
        let squeeze = [
            w([3.0, 0.0, 4.905], [0.2, 0.0, 0.0]),
            w([-3.0, 0.0, 4.905], [-0.2, 0.0, 0.0]),
        ];
        let (f, t) = internal(&squeeze);
        assert!(
            (f - 3.0).abs() < 1e-12 && (t - 0.2).abs() < 1e-12,
            "{f} {t}"
        );
        // One arm carrying all of it: each arm's share differs from the mean by half.
        let (f, _) = internal(&[w([0.0, 0.0, 9.81], [0.0; 3]), w([0.0; 3], [0.0; 3])]);
        assert!((f - 4.905).abs() < 1e-12);
    }

    #[test]
    fn one_arm_has_no_internal_wrench() {
        assert_eq!(internal(&[w([5.0; 3], [1.0; 3])]), (0.0, 0.0));
        assert_eq!(internal(&[]), (0.0, 0.0));
    }
}
