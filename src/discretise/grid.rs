//! Cell faces, centres and widths over the domain.

/// Narrowest cell a grid may have. Cells this narrow are still ≥ 45 doubles wide anywhere in
/// [0, 1], so faces and centres are distinct, and the face coefficients ∝ P/Δz of the finite
/// volumes stay far from overflow.
pub const MIN_CELL_WIDTH: f64 = 1e-14;

/// A one-dimensional finite-volume grid on [z_b, z_t].
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    faces: Vec<f64>,
    centres: Vec<f64>,
    widths: Vec<f64>,
}

impl Grid {
    /// `cells` equal cells on `domain`.
    pub fn uniform(domain: [f64; 2], cells: usize) -> Self {
        let [zb, zt] = domain;
        let h = (zt - zb) / cells as f64;
        // The top face is set exactly so that z_t = 1 never leaks past the domain by rounding.
        let faces = (0..=cells).map(|i| if i == cells { zt } else { zb + i as f64 * h }).collect();
        Self::from_faces(faces)
    }

    /// `cells` cells on `domain`, clustered around `centre`: the cell density is proportional
    /// to 1 + A/(1 + u²), u = (z − centre)/width, with A chosen so that the bump holds
    /// `fraction` of the cells. When the bump lies inside the domain, half of those cells are
    /// within one width of the centre, whatever the width. The bump's algebraic tails (rather
    /// than, say, sech²) keep neighbouring cells of similar size where the density falls off.
    pub fn clustered(domain: [f64; 2], cells: usize, centre: f64, width: f64, fraction: f64) -> Self {
        let [zb, zt] = domain;
        let cluster = Cluster::new(domain, centre, width, fraction);
        // Face k solves F(z) = F(z_t)·k/cells for the cumulative density F.
        let total = cluster.cdf(zt);
        let mut faces = Vec::with_capacity(cells + 1);
        faces.push(zb);
        let (mut lo, mut z) = (zb, zb);
        for k in 1..cells {
            let target = total * k as f64 / cells as f64;
            // Newton from the previous face, kept inside the bracket [lo, hi] by bisection.
            let mut hi = zt;
            for _ in 0..200 {
                let r = cluster.cdf(z) - target;
                if r < 0.0 {
                    lo = z;
                } else {
                    hi = z;
                }
                let next = z - r / cluster.density(z);
                let next = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
                if next == z || hi - lo <= 4.0 * f64::EPSILON * hi.abs().max(1.0) {
                    z = next;
                    break;
                }
                z = next;
            }
            faces.push(z);
            lo = z;
        }
        faces.push(zt);
        Self::from_faces(faces)
    }

    /// The smallest cell [`Grid::clustered`] would make with these arguments, predicted
    /// without building it: total/(cells · the largest density), which its cells approach as
    /// they grow many.
    pub fn clustered_smallest_cell(domain: [f64; 2], cells: usize, centre: f64, width: f64, fraction: f64) -> f64 {
        let cluster = Cluster::new(domain, centre, width, fraction);
        let peak = cluster.density(centre.max(domain[0]).min(domain[1]));
        cluster.cdf(domain[1]) / (cells as f64 * peak)
    }

    /// A grid from strictly increasing face positions; centres are the face midpoints.
    pub fn from_faces(faces: Vec<f64>) -> Self {
        let centres = faces.windows(2).map(|f| 0.5 * (f[0] + f[1])).collect();
        let widths = faces.windows(2).map(|f| f[1] - f[0]).collect();
        Grid { faces, centres, widths }
    }

    /// The first cell narrower than [`MIN_CELL_WIDTH`] or whose centre is not strictly
    /// between its faces, if any: such a grid cannot carry the finite volumes.
    pub fn unresolved_cell(&self) -> Option<usize> {
        (0..self.len()).find(|&i| {
            let (lo, hi, z) = (self.faces[i], self.faces[i + 1], self.centres[i]);
            !(self.widths[i] >= MIN_CELL_WIDTH && lo < z && z < hi && hi.is_finite() && lo.is_finite())
        })
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Whether the grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Face positions, `len() + 1` of them.
    pub fn faces(&self) -> &[f64] {
        &self.faces
    }

    /// Cell centres.
    pub fn centres(&self) -> &[f64] {
        &self.centres
    }

    /// Cell widths.
    pub fn widths(&self) -> &[f64] {
        &self.widths
    }
}

/// The cell density 1 + A/(1 + u²), u = (z − centre)/width, of [`Grid::clustered`].
struct Cluster {
    zb: f64,
    centre: f64,
    width: f64,
    /// A.
    a: f64,
    /// The bump's integral at z_b, where the cumulative density starts.
    bump_b: f64,
}

impl Cluster {
    /// A is chosen so that the bump holds `fraction` of the cells.
    fn new(domain: [f64; 2], centre: f64, width: f64, fraction: f64) -> Self {
        let [zb, zt] = domain;
        let bump = |z: f64| width * ((z - centre) / width).atan();
        let a = fraction / (1.0 - fraction) * (zt - zb) / (bump(zt) - bump(zb));
        Cluster { zb, centre, width, a, bump_b: bump(zb) }
    }

    /// Cumulative density F(z), increasing from 0 at z_b.
    fn cdf(&self, z: f64) -> f64 {
        (z - self.zb) + self.a * (self.width * ((z - self.centre) / self.width).atan() - self.bump_b)
    }

    fn density(&self, z: f64) -> f64 {
        1.0 + self.a / (1.0 + ((z - self.centre) / self.width).powi(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_grid_covers_the_domain() {
        let g = Grid::uniform([0.1, 0.9], 8);
        assert_eq!(g.len(), 8);
        assert_eq!(g.faces()[8], 0.9);
        assert!((g.widths().iter().sum::<f64>() - 0.8).abs() < 1e-15);
        assert!((g.centres()[0] - 0.15).abs() < 1e-15);
    }

    #[test]
    fn clustered_grid_concentrates_cells_at_the_centre() {
        let (centre, width) = (0.7, 1e-3);
        let g = Grid::clustered([0.0, 1.0], 400, centre, width, 0.5);
        assert_eq!(g.len(), 400);
        assert_eq!((g.faces()[0], g.faces()[400]), (0.0, 1.0));
        assert!(g.widths().iter().all(|&w| w > 0.0), "faces strictly increase");
        assert!((g.widths().iter().sum::<f64>() - 1.0).abs() < 1e-14);
        // Half the cells lie in the bump, and half of those within one width of the centre.
        let near = g.centres().iter().filter(|&&z| (z - centre).abs() < width).count();
        assert!((95..=105).contains(&near), "{near} cells within one width");
        let smallest = g.widths().iter().cloned().fold(f64::INFINITY, f64::min);
        // 1/(density at the centre) of the total: π·width/(fraction·cells) for a narrow bump.
        let predicted = std::f64::consts::PI * width / (0.5 * 400.0);
        assert!((smallest / predicted - 1.0).abs() < 0.05, "smallest cell {smallest} vs {predicted}");
        // Neighbouring cells differ smoothly in size.
        let ratio = g.widths().windows(2).map(|w| (w[1] / w[0]).max(w[0] / w[1])).fold(1.0, f64::max);
        assert!(ratio < 1.5, "largest neighbour ratio {ratio}");
    }

    /// The smallest cells of the narrowest allowed cluster (width 1e-7) at 10⁷ cells are
    /// ~6e-14 wide; 10⁶ cells at width 1e-8 make cells as small, with less memory.
    #[test]
    fn narrowest_cluster_keeps_faces_apart() {
        let g = Grid::clustered([0.0, 1.0], 1_000_000, 0.5, 1e-8, 0.5);
        let smallest = g.widths().iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(smallest > 100.0 * f64::EPSILON * 0.5 && smallest < 1e-13, "smallest cell {smallest}");
        assert!(g.faces().windows(2).all(|f| f[1] > f[0]));
    }

    /// The prediction validation uses for clustered grids, against the grids themselves.
    #[test]
    fn predicted_smallest_clustered_cell_is_the_built_one() {
        for (domain, cells, centre, width, fraction) in [
            ([0.0, 1.0], 400, 0.7, 1e-3, 0.5),
            ([0.1, 0.9], 1000, 0.9, 0.01, 0.3),
            ([0.0, 1.0], 20_000, 0.5, 1e-7, 0.99),
            ([0.4, 0.4 + 1e-9], 50, 0.4 + 3e-10, 1e-7, 0.5),
        ] {
            let g = Grid::clustered(domain, cells, centre, width, fraction);
            let built = g.widths().iter().cloned().fold(f64::INFINITY, f64::min);
            let predicted = Grid::clustered_smallest_cell(domain, cells, centre, width, fraction);
            assert!((predicted / built - 1.0).abs() < 0.05, "{domain:?} {cells}: {predicted:e} vs {built:e}");
            assert_eq!(g.unresolved_cell(), None);
        }
    }

    #[test]
    fn cells_narrower_than_doubles_resolve_are_found() {
        // One double wide in all: every face but the last coincides with z_b.
        let g = Grid::uniform([0.5, 0.5000000000000001], 200);
        assert_eq!(g.unresolved_cell(), Some(0));
        let g = Grid::uniform([0.5, 0.5 + 150.0 * MIN_CELL_WIDTH], 100);
        assert_eq!(g.unresolved_cell(), None);
        let g = Grid::from_faces(vec![0.0, 0.5, 0.5 + 1e-15, 1.0]);
        assert_eq!(g.unresolved_cell(), Some(1));
    }

    #[test]
    fn clustered_grid_with_the_centre_at_an_end_still_covers_the_domain() {
        let g = Grid::clustered([0.1, 0.9], 50, 0.9, 0.01, 0.3);
        assert!(g.widths().iter().all(|&w| w > 0.0));
        assert!(g.widths()[49] < g.widths()[0] / 10.0);
    }
}
