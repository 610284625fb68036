//! Swarm generators: initial poses and desired edges of large formations.
//!
//! Each generator is a pure function returning a [`Formation`]: poses $(x, y, \theta)$ in the world
//! frame (m, rad), 0-based desired edges (tail, head) and the robots without out-edges (the
//! leaders). Robots are placed so that every desired edge starts with its head inside the tail's
//! triangle $T_{tail}$ with every side distance $\delta_k$ above the requested margin; a spacing
//! that cannot do so is refused with the admissible range.
//!
//! Theorem 1 ($\operatorname{sym}(\bar L) \succeq 0$, [`DiGraph::theorem1`]) holds for the chain,
//! for the uncoupled lattice, and for shallow trees only; each generator says when.

use crate::error::ConfigError;
use crate::geometry::Fov;
use crate::graph::DiGraph;
use nalgebra::Vector3;

/// Poses, desired edges and leaders of a generated swarm.
#[derive(Debug, Clone, PartialEq)]
pub struct Formation {
    /// Initial pose (x m, y m, θ rad) of every robot, world frame.
    pub poses: Vec<Vector3<f64>>,
    /// Desired edges (tail, head), 0-based: the tail sees the head.
    pub edges: Vec<(usize, usize)>,
    /// Robots without out-edges, ascending: the ones to drive by an exogenous input.
    pub leaders: Vec<usize>,
}

impl Formation {
    /// The desired graph.
    pub fn graph(&self) -> DiGraph {
        DiGraph::new(self.poses.len(), &self.edges).expect("generated edges are valid")
    }

    /// The smallest side distance $\min_e \min_k \delta_k$ (m) over the desired edges at the
    /// initial poses ($+\infty$ without edges).
    pub fn min_side_distance_m(&self, fov: &Fov) -> f64 {
        let mut d_min = f64::INFINITY;
        for &(i, j) in &self.edges {
            let (a, b) = (self.poses[i], self.poses[j]);
            let d = fov.side_distances(&a.xy(), a.z, &b.xy());
            d_min = d_min.min(d[0]).min(d[1]).min(d[2]);
        }
        d_min
    }

    fn checked(self, fov: &Fov, margin_m: f64, what: &str) -> Result<Self, ConfigError> {
        let d = self.min_side_distance_m(fov);
        if d > margin_m {
            Ok(self)
        } else {
            Err(ConfigError::new(
                "spacing_m",
                format!(
                    "a spacing that keeps every {what} edge inside the field of view with side distances above {margin_m} m"
                ),
                format!("a spacing whose smallest side distance is {d} m"),
            ))
        }
    }
}

fn common(robots: usize, spacing_m: f64, margin_m: f64) -> Result<(), ConfigError> {
    if robots == 0 {
        return Err(ConfigError::new("robots", "at least 1 robot", 0));
    }
    crate::error::positive("spacing_m", spacing_m)?;
    crate::error::non_negative("margin_m", margin_m)?;
    Ok(())
}

/// A directed chain along +x: robot k at $(k s, 0)$ heading 0 sees robot k + 1, so the head sits on
/// the tail's axis at distance s with side distances $(s \sin\alpha, s \sin\alpha, R\cos\alpha - s)$;
/// needs $\text{margin} < s \sin\alpha$ and $s < R\cos\alpha - \text{margin}$.
///
/// The leader is the last robot. Theorem 1 holds for every length: sym(BᵀB₊) of a path of m edges
/// has $\lambda_{\min} = 1 - \cos(\pi/(m+1)) > 0$.
pub fn chain(
    robots: usize,
    spacing_m: f64,
    fov: &Fov,
    margin_m: f64,
) -> Result<Formation, ConfigError> {
    common(robots, spacing_m, margin_m)?;
    let poses = (0..robots)
        .map(|k| Vector3::new(k as f64 * spacing_m, 0.0, 0.0))
        .collect();
    let edges = (1..robots).map(|k| (k - 1, k)).collect();
    Formation {
        poses,
        edges,
        leaders: vec![robots - 1],
    }
    .checked(fov, margin_m, "chain")
}

/// An in-tree toward one leader with branching factor b: every robot but the leader sees its
/// parent, the leader has b children, every other robot up to b, filled level by level.
///
/// Layout: the leader at the origin heading 0; a robot placed in the direction φ from its parent
/// sits at $p_{parent} + s (\cos\varphi, \sin\varphi)$ with heading $\varphi + \pi$, so its parent is
/// straight ahead at distance s (side distances as in [`chain`]). The leader's children take the
/// directions $2\pi c / b$, and the children of a robot in direction φ with sector w take
/// $\varphi + (c - (b-1)/2) w / b$ with sector w / b. Robots of different branches may come close;
/// the nominal law has no collision term. Indices: breadth first from the leader, reversed, so the
/// leader is the last robot.
///
/// Theorem 1: every robot has one out-edge, so $\operatorname{sym}(B^\top B_+) = I - \tfrac12 A$ with A
/// the adjacency matrix of the tree without its leader, and Theorem 1 holds iff the spectral
/// radius ρ(A) ≤ 2 ($\lambda_{\min} = 1 - \rho/2$). For b = 1 (a chain) it always holds. For b ≥ 2 it
/// holds only for shallow trees: a complete tree with L levels below the leader has
/// $\rho = 2\sqrt b \cos(\pi/(L+1))$, so it passes up to L = 3 for b = 2 (15 robots), L = 2 for
/// b = 3 and b = 4 (13 and 21 robots, the latter with λ_min = 0), L = 1 for b ≥ 5; deeper trees
/// fail, and for b = 2 and b = 4 so does any robot beyond these levels.
pub fn tree(
    robots: usize,
    branching: usize,
    spacing_m: f64,
    fov: &Fov,
    margin_m: f64,
) -> Result<Formation, ConfigError> {
    common(robots, spacing_m, margin_m)?;
    if branching == 0 {
        return Err(ConfigError::new(
            "branching",
            "at least 1 child per robot",
            0,
        ));
    }
    let b = branching;
    // Breadth-first: node k > 0 has parent (k − 1) / b and is child (k − 1) % b.
    let mut pos = vec![Vector3::zeros(); robots];
    let mut dir = vec![0.0; robots];
    let mut sector = vec![std::f64::consts::TAU; robots];
    for k in 1..robots {
        let (p, c) = ((k - 1) / b, (k - 1) % b);
        let (phi, w) = if p == 0 {
            (
                std::f64::consts::TAU * c as f64 / b as f64,
                std::f64::consts::TAU / b as f64,
            )
        } else {
            let w = sector[p] / b as f64;
            (dir[p] + (c as f64 - (b as f64 - 1.0) / 2.0) * w, w)
        };
        dir[k] = phi;
        sector[k] = w;
        let (s, co) = phi.sin_cos();
        pos[k] = Vector3::new(
            pos[p].x + spacing_m * co,
            pos[p].y + spacing_m * s,
            phi + std::f64::consts::PI,
        );
    }
    // Reverse the indices: the leader becomes robot n − 1.
    let rev = |k: usize| robots - 1 - k;
    let poses = (0..robots).map(|i| pos[rev(i)]).collect();
    let edges = (1..robots).map(|k| (rev(k), rev((k - 1) / b))).collect();
    Formation {
        poses,
        edges,
        leaders: vec![robots - 1],
    }
    .checked(fov, margin_m, "tree")
}

/// The most rows [`lattice`] takes for `robots` robots: two columns at least, so that the
/// platoon has edges (`rows` = `robots` would make every robot a leader of its own); one robot
/// is one row.
pub fn lattice_max_rows(robots: usize) -> usize {
    robots.saturating_sub(1).max(1)
}

/// A platoon on a lattice of `rows` rows along +x, all heading 0: column c (back to front) at
/// x = c s, row r at y = r s / 2; the back column holds the robots left over when `robots` is not a
/// multiple of `rows`. Every robot sees the robot ahead in its row, (s, 0) in its frame.
/// `rows` is between 1 and `robots - 1` (at least two columns; 1 for one robot), else a
/// [`ConfigError`] on `rows`.
///
/// * `cross_links = false`: the rows are independent chains, each led by its front robot.
///   Theorem 1 holds (the blocks are directed paths), but no robot is reached from all
///   (Assumption 1 fails for rows ≥ 2).
/// * `cross_links = true`: robots of rows r ≥ 1 also see the robot ahead in row r − 1, at (s, −s/2)
///   (inside for α > atan ½), and the front robots of rows r ≥ 1 turn to −y and see the front robot
///   of row r − 1 at distance s / 2: one leader (the front robot of row 0) reached from all.
///   **Theorem 1 does not hold** for any such lattice with two rows or more (λ_min(sym(BᵀB₊)) < 0:
///   −0.118 for 2 × 2, −0.43 for 4 × 10): coupling the rows toward one leader is what breaks it.
///
/// Leaders are listed ascending; indices run column by column from the back, rows descending, so
/// the front robot of row 0 is the last robot.
pub fn lattice(
    robots: usize,
    rows: usize,
    spacing_m: f64,
    cross_links: bool,
    fov: &Fov,
    margin_m: f64,
) -> Result<Formation, ConfigError> {
    common(robots, spacing_m, margin_m)?;
    let most = lattice_max_rows(robots);
    if rows == 0 || rows > most {
        return Err(ConfigError::new(
            "rows",
            format!("between 1 and robots - 1 = {most} rows (two columns at least)"),
            rows,
        ));
    }
    let cols = robots.div_ceil(rows);
    let back = robots - rows * (cols - 1);
    // (column, row) of every index; rows descending within a column.
    let mut cell = Vec::with_capacity(robots);
    for c in 0..cols {
        let n_rows = if c == 0 { back } else { rows };
        for r in (0..n_rows).rev() {
            cell.push((c, r));
        }
    }
    // The back column has rows 0..back; columns c ≥ 1 are full.
    let index = |c: usize, r: usize| -> usize {
        if c == 0 {
            back - 1 - r
        } else {
            back + (c - 1) * rows + (rows - 1 - r)
        }
    };
    let front = cols - 1;
    let poses = cell
        .iter()
        .map(|&(c, r)| {
            let theta = if cross_links && c == front && r >= 1 && cols > 1 {
                -std::f64::consts::FRAC_PI_2
            } else {
                0.0
            };
            Vector3::new(c as f64 * spacing_m, r as f64 * spacing_m / 2.0, theta)
        })
        .collect();
    let mut edges = Vec::new();
    let mut leaders = Vec::new();
    for (i, &(c, r)) in cell.iter().enumerate() {
        if c < front {
            edges.push((i, index(c + 1, r)));
            if cross_links && r >= 1 {
                edges.push((i, index(c + 1, r - 1)));
            }
        } else if cross_links && r >= 1 && cols > 1 {
            edges.push((i, index(c, r - 1)));
        } else {
            leaders.push(i);
        }
    }
    if cross_links && cols == 1 {
        // A single column has nothing ahead: every robot leads.
        leaders = (0..robots).collect();
        edges.clear();
    }
    leaders.sort_unstable();
    Formation {
        poses,
        edges,
        leaders,
    }
    .checked(fov, margin_m, "lattice")
}

#[cfg(test)]
mod tests {
    use super::*;

    const MARGIN: f64 = 0.5;

    fn inside_all(f: &Formation, fov: &Fov) -> bool {
        f.edges
            .iter()
            .all(|&(i, j)| fov.contains(&f.poses[i].xy(), f.poses[i].z, &f.poses[j].xy(), MARGIN))
    }

    #[test]
    fn chain_starts_inside_and_passes_theorem1_with_its_closed_form() {
        let fov = Fov::default();
        let f = chain(50, 4.0, &fov, MARGIN).unwrap();
        assert!(inside_all(&f, &fov));
        let g = f.graph();
        let want = 1.0 - (std::f64::consts::PI / 50.0).cos();
        assert!((g.lambda_min() - want).abs() < 1e-12, "{}", g.lambda_min());
        assert_eq!(g.spanning_tree_root(), Some(49));
        assert_eq!(f.leaders, vec![49]);
        // Too wide for the triangle's depth R cos α = 7.07 m, or too tight for the margin.
        assert_eq!(chain(5, 7.0, &fov, MARGIN).unwrap_err().field, "spacing_m");
        assert_eq!(chain(5, 0.5, &fov, MARGIN).unwrap_err().field, "spacing_m");
    }

    #[test]
    fn trees_start_inside_and_pass_theorem1_only_while_shallow() {
        let fov = Fov::default();
        // (branching, robots, Theorem 1 as documented)
        for (b, n, holds) in [
            (1, 40, true),
            (2, 15, true),
            (2, 16, false),
            (2, 31, false),
            (3, 13, true),
            (3, 40, false),
            (4, 21, true),
            (5, 6, true),
            (5, 31, false),
        ] {
            let f = tree(n, b, 3.0, &fov, MARGIN).unwrap();
            assert!(inside_all(&f, &fov), "b = {b}, n = {n}");
            let g = f.graph();
            assert_eq!(g.edge_count(), n - 1);
            assert_eq!(
                g.spanning_tree_root(),
                Some(n - 1),
                "the leader is the root"
            );
            assert_eq!(
                g.theorem1(),
                holds,
                "b = {b}, n = {n}: λ_min {}",
                g.lambda_min()
            );
            for v in 0..n - 1 {
                assert_eq!(g.out_degree(v), 1);
                assert!(g.in_degree(v) <= b);
            }
        }
        // A complete binary tree with L levels below the leader: λ_min = 1 − √2 cos(π/(L+1)).
        for (levels, n) in [(2usize, 7usize), (3, 15), (4, 31)] {
            let g = tree(n, 2, 3.0, &fov, MARGIN).unwrap().graph();
            let want = 1.0 - 2f64.sqrt() * (std::f64::consts::PI / (levels as f64 + 1.0)).cos();
            assert!(
                (g.lambda_min() - want.min(1.0)).abs() < 1e-9,
                "L = {levels}"
            );
        }
    }

    #[test]
    fn lattices_start_inside_with_the_stated_theorem1_outcome() {
        let fov = Fov::default();
        for (rows, n) in [(0, 10), (10, 10), (2, 1), (2, 2)] {
            let err = lattice(n, rows, 4.0, false, &fov, MARGIN).unwrap_err();
            assert_eq!(err.field, "rows", "{rows} rows of {n}: {err}");
        }
        assert_eq!(
            lattice(1, 1, 4.0, false, &fov, MARGIN).unwrap().edges.len(),
            0
        );
        // The most rows: a back column of one robot, the others in the front column.
        for (n, rows, edges) in [(10, 9, 1), (3, 2, 1)] {
            let f = lattice(n, rows, 4.0, false, &fov, MARGIN).unwrap();
            assert_eq!(f.edges.len(), edges, "{n} robots, {rows} rows");
            assert!(inside_all(&f, &fov));
        }
        for (n, rows) in [(40, 4), (43, 4), (10, 1), (7, 3)] {
            let f = lattice(n, rows, 4.0, false, &fov, MARGIN).unwrap();
            assert_eq!(f.poses.len(), n);
            assert!(inside_all(&f, &fov));
            let g = f.graph();
            assert!(g.theorem1(), "uncoupled rows pass");
            assert_eq!(f.leaders.len(), rows.min(n));
            assert_eq!(g.spanning_tree_root().is_some(), rows == 1);
            let c = lattice(n, rows, 4.0, true, &fov, MARGIN).unwrap();
            assert!(inside_all(&c, &fov));
            let gc = c.graph();
            assert_eq!(c.leaders, vec![n - 1]);
            assert_eq!(gc.spanning_tree_root(), Some(n - 1));
            assert_eq!(gc.theorem1(), rows == 1, "{n} robots, {rows} rows");
        }
    }
}
