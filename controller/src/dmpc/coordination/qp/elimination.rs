//! The order of the coupled QP's sweeps over the tree of buildings.

use models::Topology;

/// The order of the coupled QP's sweeps: the tree of buildings rooted at
/// its center (the middle of a longest path), so that the elimination runs
/// from every leaf toward the center and the root's branches, independent,
/// run at once (on a line of N, two chains of N/2 toward the middle
/// instead of one of N toward the producer). An edge's rows belong to the
/// building farther from the center.
#[derive(Debug, Clone)]
pub(in crate::dmpc::coordination) struct Elimination {
    pub(super) root: usize,
    /// Every building's neighbour toward the center, and their edge.
    pub(super) up: Vec<Option<(usize, usize)>>,
    /// Every building's neighbours away from the center, with their edges.
    pub(super) down: Vec<Vec<(usize, usize)>>,
    /// The root's branches, each in an order with every building after its
    /// neighbours away from the center.
    pub(super) branches: Vec<Vec<usize>>,
}

impl Elimination {
    /// The order for the tree of buildings `topology`.
    pub fn new(topology: &Topology) -> Self {
        let n = topology.len();
        let mut adjacent: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for (e, &(p, c)) in topology.edges().iter().enumerate() {
            adjacent[p].push((c, e));
            adjacent[c].push((p, e));
        }
        // Breadth first from `from`: the buildings by distance, and each
        // one's neighbour toward `from`.
        let search = |from: usize| {
            let mut order = vec![from];
            let mut toward: Vec<Option<(usize, usize)>> = vec![None; n];
            let mut seen = vec![false; n];
            seen[from] = true;
            let mut i = 0;
            while let Some(&b) = order.get(i) {
                for &(o, e) in &adjacent[b] {
                    if !seen[o] {
                        seen[o] = true;
                        toward[o] = Some((b, e));
                        order.push(o);
                    }
                }
                i += 1;
            }
            (order, toward)
        };
        let (order, _) = search(topology.root());
        let far = order.last().copied().unwrap_or(0);
        let (order, toward) = search(far);
        let mut path = vec![order.last().copied().unwrap_or(far)];
        while let Some((next, _)) = path.last().and_then(|&b| toward[b]) {
            path.push(next);
        }
        let root = path[path.len() / 2];
        let (order, up) = search(root);
        let mut down: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        let mut branch_of = vec![0usize; n];
        let mut branches: Vec<Vec<usize>> = Vec::new();
        for &b in order.iter().skip(1) {
            let Some((p, e)) = up[b] else { continue };
            down[p].push((b, e));
            branch_of[b] = if p == root {
                branches.push(Vec::new());
                branches.len() - 1
            } else {
                branch_of[p]
            };
        }
        for &b in order.iter().skip(1).rev() {
            branches[branch_of[b]].push(b);
        }
        Elimination {
            root,
            up,
            down,
            branches,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweeps_run_from_the_leaves_to_the_center() {
        let line = Elimination::new(&Topology::line(5));
        assert_eq!(line.root, 2);
        assert_eq!(line.branches, vec![vec![0, 1], vec![4, 3]]);
        assert_eq!(line.up[0], Some((1, 0)));
        assert_eq!(line.up[3], Some((2, 2)));
        // A → B → C → D and A → E → F → G: the center is A.
        let parents = [None, Some(0), Some(1), Some(2), Some(0), Some(4), Some(5)];
        let tree = Elimination::new(&Topology::from_parents(&parents).expect("a tree"));
        assert_eq!(tree.root, 0);
        assert_eq!(tree.branches, vec![vec![3, 2, 1], vec![6, 5, 4]]);
        let one = Elimination::new(&Topology::line(1));
        assert_eq!((one.root, one.branches.len()), (0, 0));
    }
}
