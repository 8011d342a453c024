//! Global refinement over the keyframe graph: least squares over adjacent and
//! non-adjacent links, so the error of one link does not accumulate along the row.

/// One measured relative position `pos[to] - pos[from] ≈ delta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Index of the first keyframe.
    pub from: usize,
    /// Index of the second keyframe.
    pub to: usize,
    /// Measured `pos[to] - pos[from]`, pixels.
    pub delta: [f64; 2],
    /// Weight (inverse variance, relative).
    pub weight: f64,
}

/// Conjugate-gradient stop: squared residual norm relative to the right-hand side's.
const CG_TOLERANCE: f64 = 1e-22;
/// Floor of the divisors of the Jacobi preconditioner and the CG updates
/// (guards against dividing by an exact zero).
const CG_TINY: f64 = 1e-300;
/// CG iterations beyond the node count: exact arithmetic converges in `n`
/// steps; the cap `CG_ITERS_PER_NODE * n + CG_EXTRA_ITERS` leaves room for
/// rounding on long, weakly coupled chains.
const CG_ITERS_PER_NODE: usize = 4;
/// See [`CG_ITERS_PER_NODE`].
const CG_EXTRA_ITERS: usize = 20;

/// Solves `min Σ w (x[to] - x[from] - delta)^2` with `x[0]` held at `x0`, for
/// one coordinate, by conjugate gradients on the (sparse) graph Laplacian.
///
/// Hand-written because the workspace has no sparse solver and the system is
/// a weighted graph Laplacian (symmetric positive definite once node 0 is
/// eliminated), for which plain CG is the textbook method.
fn solve_axis(n: usize, links: &[Link], axis: usize, x0: f64, init: &[f64]) -> Vec<f64> {
    // A x = b over the free nodes; node 0 is fixed (identity row, b[0] = x0)
    // and its couplings are moved to the right-hand side.
    let mut b = vec![0.0; n];
    let mut diag = vec![0.0; n];
    for l in links {
        let d = l.delta[axis] * l.weight;
        b[l.to] += d;
        b[l.from] -= d;
        diag[l.to] += l.weight;
        diag[l.from] += l.weight;
        if l.from == 0 && l.to != 0 {
            b[l.to] += l.weight * x0;
        } else if l.to == 0 && l.from != 0 {
            b[l.from] += l.weight * x0;
        }
    }
    b[0] = x0;
    diag[0] = 1.0;
    for (i, d) in diag.iter_mut().enumerate() {
        if *d <= 0.0 {
            // An isolated node: keep it where it is (identity row).
            *d = 1.0;
            b[i] = init[i];
        }
    }
    let apply = |x: &[f64], out: &mut [f64]| {
        for (o, (&d, &xi)) in out.iter_mut().zip(diag.iter().zip(x)) {
            *o = d * xi;
        }
        for l in links {
            if l.from == 0 || l.to == 0 {
                continue;
            }
            out[l.to] -= l.weight * x[l.from];
            out[l.from] -= l.weight * x[l.to];
        }
    };
    let mut x = init.to_vec();
    x[0] = x0;
    let mut ax = vec![0.0; n];
    apply(&x, &mut ax);
    // Jacobi-preconditioned CG.
    let mut r: Vec<f64> = b.iter().zip(&ax).map(|(b, a)| b - a).collect();
    let mut z: Vec<f64> = r
        .iter()
        .zip(&diag)
        .map(|(r, d)| r / d.max(CG_TINY))
        .collect();
    let mut p = z.clone();
    let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
    let b_norm: f64 = b.iter().map(|v| v * v).sum::<f64>().max(CG_TINY);
    let mut ap = vec![0.0; n];
    for _ in 0..(CG_ITERS_PER_NODE * n + CG_EXTRA_ITERS) {
        let r_norm: f64 = r.iter().map(|v| v * v).sum();
        if r_norm <= CG_TOLERANCE * b_norm {
            break;
        }
        apply(&p, &mut ap);
        let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
        if pap <= 0.0 {
            break;
        }
        let alpha = rz / pap;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        for i in 0..n {
            z[i] = r[i] / diag[i].max(CG_TINY);
        }
        let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let beta = rz_new / rz.max(CG_TINY);
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    x
}

/// Positions of `n` keyframes from their links, keyframe 0 held at `init[0]`;
/// `init` (e.g. the chained estimate) starts the iteration.
///
/// Every keyframe must be reachable from keyframe 0 through the links
/// (callers add weak chain links to guarantee it).
pub fn solve(n: usize, links: &[Link], init: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if n == 0 {
        return Vec::new();
    }
    let ix: Vec<f64> = init.iter().map(|p| p[0]).collect();
    let iy: Vec<f64> = init.iter().map(|p| p[1]).collect();
    let x = solve_axis(n, links, 0, ix[0], &ix);
    let y = solve_axis(n, links, 1, iy[0], &iy);
    x.into_iter().zip(y).map(|(a, b)| [a, b]).collect()
}

/// [`solve`] over `links` plus the always-kept `weak` links (which keep the
/// graph connected), then one re-solve without the links whose residual
/// exceeds `max_residual`: returns the positions and the links kept.
pub fn solve_robust(
    n: usize,
    links: Vec<Link>,
    weak: &[Link],
    init: &[[f64; 2]],
    max_residual: f64,
) -> (Vec<[f64; 2]>, Vec<Link>) {
    let solve_with = |links: &[Link]| {
        let mut all = links.to_vec();
        all.extend_from_slice(weak);
        solve(n, &all, init)
    };
    let pos = solve_with(&links);
    let res = residuals(&pos, &links);
    let before = links.len();
    let kept: Vec<Link> = links
        .into_iter()
        .zip(res)
        .filter(|(_, r)| *r <= max_residual)
        .map(|(l, _)| l)
        .collect();
    if kept.len() == before {
        return (pos, kept);
    }
    (solve_with(&kept), kept)
}

/// Residual `|pos[to] - pos[from] - delta|` of each link, pixels.
pub fn residuals(pos: &[[f64; 2]], links: &[Link]) -> Vec<f64> {
    links
        .iter()
        .map(|l| {
            let ex = pos[l.to][0] - pos[l.from][0] - l.delta[0];
            let ey = pos[l.to][1] - pos[l.from][1] - l.delta[1];
            ex.hypot(ey)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_adjacent_links_remove_chain_drift() {
        // Truth: x_k = 10 k. Adjacent links carry a +0.3 bias each; the
        // two-step links are exact and ten times as trusted.
        let n = 50;
        let mut links = Vec::new();
        for k in 0..n - 1 {
            links.push(Link {
                from: k,
                to: k + 1,
                delta: [10.3, 0.0],
                weight: 1.0,
            });
        }
        for k in 0..n - 2 {
            links.push(Link {
                from: k,
                to: k + 2,
                delta: [20.0, 1.0],
                weight: 10.0,
            });
        }
        let init: Vec<[f64; 2]> = (0..n).map(|k| [10.3 * k as f64, 0.0]).collect();
        let pos = solve(n, &links, &init);
        let chain_drift = 0.3 * (n - 1) as f64;
        let drift = (pos[n - 1][0] - 10.0 * (n - 1) as f64).abs();
        assert!(
            drift < chain_drift / 5.0,
            "drift {drift} vs chain {chain_drift}"
        );
        assert!(pos[0][0].abs() < 1e-6);
        // Closed form for a uniform least-squares problem: the y solution is
        // exact to the weighted mean of increments, monotone.
        assert!(pos[n - 1][1] > 0.0);
    }

    #[test]
    fn exact_links_are_reproduced() {
        let links = [
            Link {
                from: 0,
                to: 1,
                delta: [5.0, -1.0],
                weight: 1.0,
            },
            Link {
                from: 1,
                to: 2,
                delta: [4.0, 2.0],
                weight: 1.0,
            },
            Link {
                from: 0,
                to: 2,
                delta: [9.0, 1.0],
                weight: 1.0,
            },
        ];
        let pos = solve(3, &links, &[[1.0, 1.0], [0.0, 0.0], [0.0, 0.0]]);
        assert!(
            (pos[1][0] - 6.0).abs() < 1e-6 && (pos[2][1] - 2.0).abs() < 1e-6,
            "{pos:?}"
        );
        assert!(residuals(&pos, &links).iter().all(|&r| r < 1e-6));
    }
}
