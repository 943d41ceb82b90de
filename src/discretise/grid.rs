//! Cell faces, centres and widths over the domain.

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
        let bump = |z: f64| width * ((z - centre) / width).atan();
        let (bump_b, bump_t) = (bump(zb), bump(zt));
        let a = fraction / (1.0 - fraction) * (zt - zb) / (bump_t - bump_b);
        // Cumulative density F(z), increasing from 0 at z_b; face k solves F(z) = F(z_t)·k/cells.
        let cdf = |z: f64| (z - zb) + a * (bump(z) - bump_b);
        let density = |z: f64| 1.0 + a / (1.0 + ((z - centre) / width).powi(2));
        let total = cdf(zt);
        let mut faces = Vec::with_capacity(cells + 1);
        faces.push(zb);
        let (mut lo, mut z) = (zb, zb);
        for k in 1..cells {
            let target = total * k as f64 / cells as f64;
            // Newton from the previous face, kept inside the bracket [lo, hi] by bisection.
            let mut hi = zt;
            for _ in 0..200 {
                let r = cdf(z) - target;
                if r < 0.0 {
                    lo = z;
                } else {
                    hi = z;
                }
                let next = z - r / density(z);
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

    /// A grid from strictly increasing face positions; centres are the face midpoints.
    pub fn from_faces(faces: Vec<f64>) -> Self {
        let centres = faces.windows(2).map(|f| 0.5 * (f[0] + f[1])).collect();
        let widths = faces.windows(2).map(|f| f[1] - f[0]).collect();
        Grid { faces, centres, widths }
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

    #[test]
    fn clustered_grid_with_the_centre_at_an_end_still_covers_the_domain() {
        let g = Grid::clustered([0.1, 0.9], 50, 0.9, 0.01, 0.3);
        assert!(g.widths().iter().all(|&w| w > 0.0));
        assert!(g.widths()[49] < g.widths()[0] / 10.0);
    }
}
