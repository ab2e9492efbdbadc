//! The order of the coupled QP's sweeps over the tree of buildings, and
//! the sweeps themselves on threads.

use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};

use models::Topology;

use crate::dmpc::coordination::on_threads;

/// Which way a sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Toward {
    /// From the leaves to the center: a building after its neighbours away
    /// from the center (the elimination).
    Center,
    /// From the center to the leaves: a building after its neighbour
    /// toward the center (the substitution).
    Leaves,
}

/// What the threads of a sweep share: the buildings ready to run, how
/// many each one still waits for, and how many are left.
struct Queue {
    ready: Vec<usize>,
    waits: Vec<usize>,
    left: usize,
    /// A building's work panicked: the other threads stop taking work.
    panicked: bool,
}

/// A lock's guard, also after a thread panicked holding it (the panic
/// reaches the caller through the thread's join).
pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A lock's value, also after a thread panicked holding it.
pub(super) fn into_inner<T>(m: Mutex<T>) -> T {
    m.into_inner().unwrap_or_else(PoisonError::into_inner)
}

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

impl Elimination {
    /// Every building in an order of the sweep `toward` (each after those
    /// it waits for).
    fn order(&self, toward: Toward) -> Vec<usize> {
        let mut order: Vec<usize> = self.branches.iter().flatten().copied().collect();
        if !self.up.is_empty() {
            order.push(self.root);
        }
        if toward == Toward::Leaves {
            order.reverse();
        }
        order
    }

    /// The hosted buildings that wait for building b in the sweep `toward`.
    fn dependents<'a>(
        &'a self,
        toward: Toward,
        b: usize,
        hosted: &'a (impl Fn(usize) -> bool + Sync),
    ) -> impl Iterator<Item = usize> + 'a {
        let next: Vec<usize> = match toward {
            Toward::Center => self.up[b].map(|(p, _)| p).into_iter().collect(),
            Toward::Leaves => self.down[b].iter().map(|&(c, _)| c).collect(),
        };
        next.into_iter().filter(move |&d| hosted(d))
    }

    /// Runs `work(b)` once for every building `hosted(b)`, each after the
    /// hosted buildings it waits for in the sweep `toward` (a building not
    /// hosted here is waited for by the carrier's messages), on up to
    /// `threads` threads, each taking any building that is ready: on a tree
    /// the threads share the work whatever the sizes of the center's
    /// branches (the street of 1000's are 899, 521 and 36 buildings: one
    /// thread a branch left the second idle two fifths of every sweep). A
    /// building's work reads its own data and the messages of those it
    /// waited for only, so what it computes does not depend on the thread
    /// or the order. The results by building; None where not hosted.
    pub(super) fn sweep<T: Send>(
        &self,
        toward: Toward,
        threads: usize,
        hosted: impl Fn(usize) -> bool + Sync,
        work: impl Fn(usize) -> T + Sync,
    ) -> Vec<Option<T>> {
        let n = self.up.len();
        let mut results: Vec<Option<T>> = (0..n).map(|_| None).collect();
        if threads <= 1 {
            for b in self.order(toward).into_iter().filter(|&b| hosted(b)) {
                results[b] = Some(work(b));
            }
            return results;
        }
        let mut waits = vec![0usize; n];
        let mut left = 0;
        for b in (0..n).filter(|&b| hosted(b)) {
            left += 1;
            for d in self.dependents(toward, b, &hosted) {
                waits[d] += 1;
            }
        }
        let ready = self
            .order(toward)
            .into_iter()
            .filter(|&b| hosted(b) && waits[b] == 0)
            .collect();
        let queue = Mutex::new(Queue {
            ready,
            waits,
            left,
            panicked: false,
        });
        let wake = Condvar::new();
        let worker = || {
            let mut done = Vec::new();
            loop {
                let b = {
                    let mut q = lock(&queue);
                    loop {
                        if q.panicked || q.left == 0 {
                            return done;
                        }
                        if let Some(b) = q.ready.pop() {
                            break b;
                        }
                        q = wake.wait(q).unwrap_or_else(PoisonError::into_inner);
                    }
                };
                let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(b)));
                let mut q = lock(&queue);
                match out {
                    Ok(t) => {
                        done.push((b, t));
                        q.left -= 1;
                        for d in self.dependents(toward, b, &hosted) {
                            q.waits[d] -= 1;
                            if q.waits[d] == 0 {
                                q.ready.push(d);
                            }
                        }
                    }
                    Err(payload) => {
                        q.panicked = true;
                        drop(q);
                        wake.notify_all();
                        std::panic::resume_unwind(payload);
                    }
                }
                drop(q);
                wake.notify_all();
            }
        };
        for (b, t) in on_threads(threads.min(left.max(1)), worker) {
            results[b] = Some(t);
        }
        results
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

    /// A tree whose center has branches of very different sizes: a line
    /// of 9 from 0 with a second line of 3 on building 4 and a leaf on 2.
    fn uneven() -> Elimination {
        let mut parents: Vec<Option<usize>> = vec![None];
        parents.extend((1..9).map(|i| Some(i - 1)));
        parents.extend([Some(4), Some(9), Some(10), Some(2)]);
        Elimination::new(&Topology::from_parents(&parents).expect("a tree"))
    }

    #[test]
    fn a_sweep_runs_every_hosted_building_once_after_those_it_waits_for() {
        let order = uneven();
        let hosted = |b: usize| b != 11;
        for toward in [Toward::Center, Toward::Leaves] {
            for threads in [1, 2, 3, 8] {
                let clock = std::sync::atomic::AtomicUsize::new(0);
                let ran = order.sweep(toward, threads, hosted, |b| {
                    // Some work, longer on the first buildings.
                    let spin = if b < 3 { 20_000 } else { 10 };
                    let x = (0..spin).fold(b as u64, |a, k| a.wrapping_mul(31).wrapping_add(k));
                    (clock.fetch_add(1, std::sync::atomic::Ordering::SeqCst), x)
                });
                let at = |b: usize| ran[b].map(|(t, _)| t);
                for (b, r) in ran.iter().enumerate() {
                    assert_eq!(r.is_some(), hosted(b), "{toward:?}, {threads} threads");
                    let Some(t) = at(b) else { continue };
                    let waited: Vec<usize> = match toward {
                        Toward::Center => order.down[b].iter().map(|&(c, _)| c).collect(),
                        Toward::Leaves => order.up[b].map(|(p, _)| p).into_iter().collect(),
                    };
                    for w in waited.into_iter().filter(|&w| hosted(w)) {
                        let before = at(w).expect("hosted");
                        assert!(before < t, "{toward:?}, {threads} threads: {w} after {b}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_panic_in_a_sweep_reaches_its_caller() {
        let order = uneven();
        for threads in [1, 2] {
            let caught = std::panic::catch_unwind(|| {
                order.sweep(
                    Toward::Center,
                    threads,
                    |_| true,
                    |b| {
                        assert!(b != 5, "building 5 fails");
                        b
                    },
                )
            });
            let payload = caught.expect_err("the panic is resumed");
            let message = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                .unwrap_or_default();
            assert!(
                message.contains("building 5 fails"),
                "{threads} threads: {message}"
            );
        }
    }
}
