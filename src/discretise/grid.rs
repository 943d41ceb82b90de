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
}
