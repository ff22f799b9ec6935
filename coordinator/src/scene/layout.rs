//! Where each robot stands in the world frame: robots that share a reference would overlap,
//! so each gets a base offset on a grid, row by row in fleet order, the cells as wide as the
//! largest robot's footprint. Deterministic: the same fleet is laid out the same way live
//! and in every recording.

use nalgebra::Vector3;

/// Room between two robots' footprints (m).
pub const MARGIN: f64 = 0.5;

/// The base offsets of robots whose footprints (radius around the base, m) are `radii`, in
/// the same order: a grid of ⌈√n⌉ columns along x, rows along y.
pub fn grid(radii: &[f64]) -> Vec<Vector3<f64>> {
    let n = radii.len();
    let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
    let widest = radii
        .iter()
        .copied()
        .filter(|r| r.is_finite())
        .fold(0.0, f64::max);
    let cell = 2.0 * widest + MARGIN;
    (0..n)
        .map(|i| Vector3::new((i % cols) as f64 * cell, (i / cols) as f64 * cell, 0.0))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robots_are_laid_out_apart_in_fleet_order() {
        let g = grid(&[1.0, 1.6, 0.2, 1.0, 1.0]);
        assert_eq!(g.len(), 5);
        let cell = 2.0 * 1.6 + MARGIN;
        assert_eq!(g[0], Vector3::zeros());
        assert_eq!(g[1], Vector3::new(cell, 0.0, 0.0));
        assert_eq!(g[2], Vector3::new(2.0 * cell, 0.0, 0.0));
        assert_eq!(g[3], Vector3::new(0.0, cell, 0.0));
        for i in 0..5 {
            for j in 0..i {
                assert!((g[i] - g[j]).norm() >= cell - 1e-12, "{i} and {j} overlap");
            }
        }
        assert_eq!(grid(&[]), Vec::<Vector3<f64>>::new());
    }
}
