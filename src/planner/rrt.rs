//! The RRT of Alg. 1 over the joint space, with EXTEND of Alg. 2.
//!
//! Every tree node stores its configuration x and the α valid there (Sec. III-A: "we
//! store the full state (α, x) for every node"); an edge parent → child is traversed under
//! the parent's α. EXTEND's switch states become nodes, so the α changes along a walk are
//! explicit in the tree and in every path extracted from it.
//!
//! Beyond the paper, [`Rrt::grow_connect`] keeps a second tree rooted at a verified goal
//! configuration x_g ([`GoalTree`]) once the forward tree's leader comes near the goal, and
//! extends the two trees towards each other after each new forward node (RRT-Connect's
//! idea). With [`GoalTree::growth`] > 0 the goal tree is rooted when the attempt begins and
//! that share of the iterations grows it towards samples of its own, each new goal node
//! pulling the forward tree's nearest node towards it: the search is then bidirectional
//! everywhere, not only near the goal. A joined path is the forward path to the meeting
//! state, then the goal tree's path back to x_g; [`solution_path`] gives each state of it
//! the α its next segment was verified under.

use std::time::Instant;

use nalgebra::DMatrix;
use rand::RngExt;
use rand::rngs::StdRng;

use super::extend::{ExtendPath, ExtendStatus, Extender};
use super::nn::{FlatPoints, NearestIndex};
use super::sampling::StateSampler;
use super::validity::{GeometryChecker, NetworkOracle};

/// The search tree T.
pub struct Tree {
    points: FlatPoints,
    index: NearestIndex,
    parent: Vec<usize>,
    alpha_of: Vec<usize>,
    alphas: Vec<DMatrix<f64>>,
}

/// The largest joint dimension 2N whose trees index nodes in an
/// [`ExactKdTree`](super::nn::ExactKdTree) from the root.
const EXACT_TREE_MAX_DIM: usize = 6;

/// Up to this 2N, a tree that starts with the scan moves to the exact k-d tree at
/// [`EXACT_TREE_FROM_NODES`] nodes; beyond it the scan stays (`cargo bench --bench nn`,
/// uniform points: at 2N = 10 the tree takes 4.5 µs against the scan's 3.6 µs at 10³
/// nodes and 14 against 36 µs at 10⁴; at 2N = 12, 6.2 against 3.9 and 29 against
/// 40 µs; at 2N = 16 it loses at every size).
const EXACT_TREE_LATE_MAX_DIM: usize = 12;

/// The index size at which a scan moves to the exact k-d tree.
const EXACT_TREE_FROM_NODES: usize = 4096;

/// Parent of the root.
pub const NO_PARENT: usize = usize::MAX;

impl Tree {
    /// T.init(x_init) with the α solved at x_init.
    pub fn new(root: &[f64], alpha: DMatrix<f64>) -> Self {
        let mut points = FlatPoints::new(root.len());
        points.push(root);
        // The exact k-d tree beats the scan from 10³ nodes at 2N = 6 (benches/nn.rs); up to
        // 2N = 12 only on larger trees (`add_path` moves them); both give the same node.
        let mut index = if root.len() <= EXACT_TREE_MAX_DIM {
            NearestIndex::exact(root.len())
        } else {
            NearestIndex::scan(root.len())
        };
        index.add(root, 0);
        Self {
            points,
            index,
            parent: vec![NO_PARENT],
            alpha_of: vec![0],
            alphas: vec![alpha],
        }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// Always false: a tree has its root.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Configuration of node `i`.
    pub fn x(&self, i: usize) -> &[f64] {
        self.points.get(i)
    }

    /// α of node `i`.
    pub fn alpha(&self, i: usize) -> &DMatrix<f64> {
        &self.alphas[self.alpha_of[i]]
    }

    /// Parent of node `i` ([`NO_PARENT`] for the root).
    pub fn parent(&self, i: usize) -> usize {
        self.parent[i]
    }

    /// NEAREST(T, x̂): the node closest in the Euclidean joint norm.
    pub fn nearest(&self, q: &[f64]) -> usize {
        self.index.nearest(q).unwrap_or(0)
    }

    /// Adds EXTEND's states as a chain below `from`; returns the last node added.
    pub fn add_path(&mut self, from: usize, path: &ExtendPath) -> usize {
        let mut parent = from;
        let mut alpha = self.alpha_of[from];
        let mut last_slot = None;
        for k in 0..path.len() {
            if let Some(slot) = path.alpha_slot(k)
                && last_slot != Some(slot)
            {
                self.alphas
                    .push(path.alpha(k).expect("slot has an α").clone());
                alpha = self.alphas.len() - 1;
                last_slot = Some(slot);
            }
            let id = self.points.push(path.state(k));
            // A switch state at the parent's very position (α changed on the first step)
            // stays out of the index: NEAREST finds the parent there (the first added
            // wins a tie).
            if self.points.get(parent) != path.state(k) {
                self.index.add(path.state(k), id);
            }
            let dim = self.points.dim();
            if dim <= EXACT_TREE_LATE_MAX_DIM
                && self.index.len() >= EXACT_TREE_FROM_NODES
                && matches!(self.index, NearestIndex::Scan(..))
            {
                let scan = std::mem::replace(&mut self.index, NearestIndex::scan(dim));
                self.index = scan.into_exact();
            }
            self.parent.push(parent);
            self.alpha_of.push(alpha);
            parent = id;
        }
        parent
    }

    /// Node indices from the root to `node`.
    pub fn path_to(&self, node: usize) -> Vec<usize> {
        let mut out = vec![node];
        let mut k = node;
        while self.parent[k] != NO_PARENT {
            k = self.parent[k];
            out.push(k);
        }
        out.reverse();
        out
    }
}

/// When to stop growing (OMPL's PlannerTerminationCondition).
#[derive(Clone, Copy, Debug)]
pub struct Termination {
    /// Wall-clock deadline.
    pub deadline: Option<Instant>,
    /// Iteration budget.
    pub max_iterations: Option<u64>,
}

impl Termination {
    /// True when the budget is spent after `iterations` iterations, or a stop was
    /// requested ([`crate::interrupt`]).
    pub fn reached(&self, iterations: u64) -> bool {
        self.max_iterations.is_some_and(|m| iterations >= m)
            || self.deadline.is_some_and(|d| Instant::now() >= d)
            || crate::interrupt::requested().is_some()
    }
}

/// How the growth ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RrtStatus {
    /// A node in X_g was added: its index.
    Solved(usize),
    /// Node `forward` of the tree equals node `backward` of the goal tree (see
    /// [`GoalTree`]); the path runs to it, then back up the goal tree to its root.
    Connected {
        /// The node of the forward tree.
        forward: usize,
        /// The node of the goal tree at the same configuration.
        backward: usize,
    },
    /// The budget ran out.
    Exhausted,
}

/// Counters of the RRT loop.
#[derive(Clone, Copy, Debug, Default)]
pub struct RrtCounters {
    /// Iterations (samples drawn).
    pub iterations: u64,
    /// Time drawing samples, seconds.
    pub sampling_secs: f64,
    /// Time in NEAREST, seconds.
    pub nn_secs: f64,
}

/// A second tree rooted at a verified goal configuration x_g (a relay chain that serves
/// the leader at its waypoint), grown towards the forward tree's new nodes once their
/// leader is near the goal (RRT-Connect's bidirectional idea, beyond the paper). The last
/// metres of a far waypoint at high a_min need the chain stretched just so; walking out
/// of x_g is easy (the chain may shrink), walking into it by chance is not.
pub struct GoalTree<F> {
    /// The tree, once x_g was found.
    pub tree: Option<Tree>,
    /// True for forward states whose leader is near enough the goal to try a connection.
    pub near_goal: F,
    /// x_g was asked for and could not be verified: do not ask again.
    pub failed: bool,
    /// Share of the iterations that grow the goal tree towards a sample of its own
    /// (0: it grows only towards forward nodes near the goal, and is rooted when the
    /// first of them arrives).
    pub growth: f64,
}

impl<F: Fn(&[f64]) -> bool> GoalTree<F> {
    /// No goal tree yet; `near_goal` decides when to build and grow it.
    pub fn new(near_goal: F) -> Self {
        Self {
            tree: None,
            near_goal,
            failed: false,
            growth: 0.0,
        }
    }

    /// The same, with `growth` of the iterations growing the goal tree on its own.
    pub fn with_growth(mut self, growth: f64) -> Self {
        self.growth = growth;
        self
    }

    /// Roots the tree at the sampler's x_g unless it is rooted or failed before.
    fn root<G, N, S, P>(
        &mut self,
        sampler: &mut S,
        geometry: &mut G,
        network: &mut N,
        goal: &P,
        rng: &mut StdRng,
    ) where
        G: GeometryChecker + ?Sized,
        N: NetworkOracle + ?Sized,
        S: StateSampler + ?Sized,
        P: Fn(&[f64]) -> bool,
    {
        if self.tree.is_none() && !self.failed {
            self.tree = root_goal_tree(sampler, geometry, network, goal, rng);
            self.failed = self.tree.is_none();
        }
    }

    /// The goal tree when this iteration grows it on its own (a draw of `rng` only
    /// when it exists and `growth` > 0, so searches without growth keep their stream).
    fn grows_now(&mut self, rng: &mut StdRng) -> Option<&mut Tree> {
        let tree = self.tree.as_mut().filter(|_| self.growth > 0.0)?;
        (rng.random::<f64>() < self.growth).then_some(tree)
    }
}

/// The path of a [`RrtStatus`] as (configuration, α) pairs, each α the one to use from
/// that state to the next. For a connection, the goal tree's part is reversed: its edge
/// b_j → b_{j+1} was verified under α(b_j) at every point, both ends included, so walked
/// backwards the state b_{j+1} carries α(b_j).
pub fn solution_path(
    tree: &Tree,
    goal_tree: Option<&Tree>,
    status: RrtStatus,
) -> Vec<(Vec<f64>, DMatrix<f64>)> {
    let (forward, backward) = match status {
        RrtStatus::Solved(i) => (i, None),
        RrtStatus::Connected { forward, backward } => (forward, Some(backward)),
        RrtStatus::Exhausted => return Vec::new(),
    };
    let mut path: Vec<(Vec<f64>, DMatrix<f64>)> = tree
        .path_to(forward)
        .into_iter()
        .map(|i| (tree.x(i).to_vec(), tree.alpha(i).clone()))
        .collect();
    if let (Some(b), Some(back)) = (backward, goal_tree) {
        let chain = back.path_to(b);
        // chain = [x_g = b_0, …, b_l]; b_l is the forward path's last state.
        for j in (1..chain.len()).rev() {
            let alpha = back.alpha(chain[j - 1]).clone();
            if j == chain.len() - 1 {
                path.last_mut().expect("the root at least").1 = alpha;
            } else {
                path.push((back.x(chain[j]).to_vec(), alpha));
            }
        }
        if chain.len() > 1 {
            path.push((back.x(chain[0]).to_vec(), back.alpha(chain[0]).clone()));
        }
    }
    path
}

/// The reusable RRT workspace.
pub struct Rrt {
    sample: Vec<f64>,
    path: ExtendPath,
    /// Counters since construction.
    pub counters: RrtCounters,
}

impl Rrt {
    /// A workspace for dimension `dim` and α of size `n_nodes`².
    pub fn new(dim: usize, n_nodes: usize) -> Self {
        Self {
            sample: vec![0.0; dim],
            path: ExtendPath::new(dim, n_nodes),
            counters: RrtCounters::default(),
        }
    }

    /// Alg. 1: grows `tree` until a node satisfies `goal` or `termination` fires.
    #[allow(clippy::too_many_arguments)]
    pub fn grow<G, N, S, F>(
        &mut self,
        tree: &mut Tree,
        extender: &mut Extender,
        geometry: &mut G,
        network: &mut N,
        sampler: &mut S,
        goal: F,
        rng: &mut StdRng,
        termination: &Termination,
    ) -> RrtStatus
    where
        G: GeometryChecker + ?Sized,
        N: NetworkOracle + ?Sized,
        S: StateSampler + ?Sized,
        F: Fn(&[f64]) -> bool,
    {
        let mut none = GoalTree::new(|_: &[f64]| false);
        self.grow_connect(
            tree,
            &mut none,
            extender,
            geometry,
            network,
            sampler,
            goal,
            rng,
            termination,
        )
    }

    /// [`grow`](Self::grow), and after each new forward node whose leader is near the goal,
    /// one EXTEND from it towards the goal tree's nearest node and one from the goal tree's
    /// nearest node towards it; a walk that reaches its target joins the trees. The goal
    /// tree's root x_g comes from [`StateSampler::goal_config`] and must be free, reliable
    /// and in `goal`.
    #[allow(clippy::too_many_arguments)]
    pub fn grow_connect<G, N, S, F, C>(
        &mut self,
        tree: &mut Tree,
        goal_tree: &mut GoalTree<C>,
        extender: &mut Extender,
        geometry: &mut G,
        network: &mut N,
        sampler: &mut S,
        goal: F,
        rng: &mut StdRng,
        termination: &Termination,
    ) -> RrtStatus
    where
        G: GeometryChecker + ?Sized,
        N: NetworkOracle + ?Sized,
        S: StateSampler + ?Sized,
        F: Fn(&[f64]) -> bool,
        C: Fn(&[f64]) -> bool,
    {
        let mut iterations = 0u64;
        if goal_tree.growth > 0.0 {
            goal_tree.root(sampler, geometry, network, &goal, rng);
        }
        loop {
            if termination.reached(iterations) {
                return RrtStatus::Exhausted;
            }
            iterations += 1;
            self.counters.iterations += 1;
            if let Some(back) = goal_tree.grows_now(rng) {
                let joined = self.grow_back(tree, back, extender, geometry, network, sampler, rng);
                if let Some(status) = joined {
                    return status;
                }
                continue;
            }
            let last = match self.step(tree, extender, geometry, network, sampler, &goal, rng) {
                Step::Trapped => continue,
                Step::Solved(last) => return RrtStatus::Solved(last),
                Step::Added(last) => last,
            };
            if !(goal_tree.near_goal)(tree.x(last)) {
                continue;
            }
            goal_tree.root(sampler, geometry, network, &goal, rng);
            let Some(back) = goal_tree.tree.as_mut() else {
                continue;
            };
            let connected = self.connect(tree, back, last, extender, geometry, network, sampler);
            if let Some(status) = connected {
                return status;
            }
        }
    }

    /// One iteration of Alg. 1: x_rand from RANDOMSTATE (or the sampler's own directed
    /// node and target), NEAREST, and EXTEND from it; the walk's states join `tree`.
    #[allow(clippy::too_many_arguments)]
    fn step<G, N, S, F>(
        &mut self,
        tree: &mut Tree,
        extender: &mut Extender,
        geometry: &mut G,
        network: &mut N,
        sampler: &mut S,
        goal: &F,
        rng: &mut StdRng,
    ) -> Step
    where
        G: GeometryChecker + ?Sized,
        N: NetworkOracle + ?Sized,
        S: StateSampler + ?Sized,
        F: Fn(&[f64]) -> bool,
    {
        let t0 = Instant::now();
        let directed = sampler.direct(rng, &mut self.sample);
        if directed.is_none() {
            sampler.sample(rng, &mut self.sample);
        }
        let t1 = Instant::now();
        let near = directed.unwrap_or_else(|| tree.nearest(&self.sample));
        let t2 = Instant::now();
        self.counters.sampling_secs += (t1 - t0).as_secs_f64();
        self.counters.nn_secs += (t2 - t1).as_secs_f64();
        let status = extender.extend(
            geometry,
            network,
            tree.x(near),
            tree.alpha(near),
            &self.sample,
            goal,
            &mut self.path,
        );
        if status == ExtendStatus::Trapped {
            return Step::Trapped;
        }
        let last = tree.add_path(near, &self.path);
        sampler.observe(last, tree.x(last));
        if status == ExtendStatus::GoalReached {
            Step::Solved(last)
        } else {
            Step::Added(last)
        }
    }

    /// Beyond the paper: one iteration of the goal tree `back` (RRT-Connect's swap). It is
    /// extended from its node nearest to a sample x̂ towards x̂, then the forward tree from
    /// its node nearest to the new goal node towards that node; `Some` when the second walk
    /// reaches it and joins the trees. The sampler observes the forward walk's end only.
    #[allow(clippy::too_many_arguments)]
    fn grow_back<G, N, S>(
        &mut self,
        tree: &mut Tree,
        back: &mut Tree,
        extender: &mut Extender,
        geometry: &mut G,
        network: &mut N,
        sampler: &mut S,
        rng: &mut StdRng,
    ) -> Option<RrtStatus>
    where
        G: GeometryChecker + ?Sized,
        N: NetworkOracle + ?Sized,
        S: StateSampler + ?Sized,
    {
        let never = |_: &[f64]| false;
        let t0 = Instant::now();
        sampler.sample(rng, &mut self.sample);
        let t1 = Instant::now();
        let b = back.nearest(&self.sample);
        self.counters.sampling_secs += (t1 - t0).as_secs_f64();
        self.counters.nn_secs += t1.elapsed().as_secs_f64();
        let (xb, ab) = (back.x(b), back.alpha(b));
        let status = extender.extend(
            geometry,
            network,
            xb,
            ab,
            &self.sample,
            never,
            &mut self.path,
        );
        if status == ExtendStatus::Trapped {
            return None;
        }
        let end = back.add_path(b, &self.path);
        let t2 = Instant::now();
        let f = tree.nearest(back.x(end));
        self.counters.nn_secs += t2.elapsed().as_secs_f64();
        self.walk_to_goal_tree(tree, back, f, end, extender, geometry, network, sampler)
    }

    /// EXTEND of the forward tree from its node `from` towards the goal tree's node `to`;
    /// the walk's states join `tree` and the sampler observes its end. `Some` when the
    /// walk reaches `to` and so joins the trees.
    #[allow(clippy::too_many_arguments)]
    fn walk_to_goal_tree<G, N, S>(
        &mut self,
        tree: &mut Tree,
        back: &Tree,
        from: usize,
        to: usize,
        extender: &mut Extender,
        geometry: &mut G,
        network: &mut N,
        sampler: &mut S,
    ) -> Option<RrtStatus>
    where
        G: GeometryChecker + ?Sized,
        N: NetworkOracle + ?Sized,
        S: StateSampler + ?Sized,
    {
        let never = |_: &[f64]| false;
        let (x, alpha) = (tree.x(from), tree.alpha(from));
        let status = extender.extend(
            geometry,
            network,
            x,
            alpha,
            back.x(to),
            never,
            &mut self.path,
        );
        if status == ExtendStatus::Trapped {
            return None;
        }
        let end = tree.add_path(from, &self.path);
        sampler.observe(end, tree.x(end));
        (status == ExtendStatus::Reached && tree.x(end) == back.x(to)).then_some(
            RrtStatus::Connected {
                forward: end,
                backward: to,
            },
        )
    }

    /// Beyond the paper: the two trees walked towards each other from the new forward
    /// node `last`, first the forward tree towards the goal tree's nearest node, then the
    /// goal tree towards `last`. `Some` when a walk reached its target and joined them.
    #[allow(clippy::too_many_arguments)]
    fn connect<G, N, S>(
        &mut self,
        tree: &mut Tree,
        back: &mut Tree,
        last: usize,
        extender: &mut Extender,
        geometry: &mut G,
        network: &mut N,
        sampler: &mut S,
    ) -> Option<RrtStatus>
    where
        G: GeometryChecker + ?Sized,
        N: NetworkOracle + ?Sized,
        S: StateSampler + ?Sized,
    {
        let never = |_: &[f64]| false;
        let b = back.nearest(tree.x(last));
        let joined =
            self.walk_to_goal_tree(tree, back, last, b, extender, geometry, network, sampler);
        if joined.is_some() {
            return joined;
        }
        let b = back.nearest(tree.x(last));
        let status = extender.extend(
            geometry,
            network,
            back.x(b),
            back.alpha(b),
            tree.x(last),
            never,
            &mut self.path,
        );
        if status == ExtendStatus::Trapped {
            return None;
        }
        let end = back.add_path(b, &self.path);
        (status == ExtendStatus::Reached && back.x(end) == tree.x(last)).then_some(
            RrtStatus::Connected {
                forward: last,
                backward: end,
            },
        )
    }
}

/// What one iteration of Alg. 1 did.
enum Step {
    /// EXTEND made no progress.
    Trapped,
    /// The walk's last state, now in the tree.
    Added(usize),
    /// The walk's last state, in the goal set.
    Solved(usize),
}

/// The goal tree's root x_g from [`StateSampler::goal_config`], when it is in the goal set,
/// free, and reliable (a_Δ ≥ 0 under eq. 5, with the α solved there).
fn root_goal_tree<G, N, S, F>(
    sampler: &mut S,
    geometry: &mut G,
    network: &mut N,
    goal: &F,
    rng: &mut StdRng,
) -> Option<Tree>
where
    G: GeometryChecker + ?Sized,
    N: NetworkOracle + ?Sized,
    S: StateSampler + ?Sized,
    F: Fn(&[f64]) -> bool,
{
    let xg = sampler.goal_config(rng)?;
    if !(goal(&xg) && geometry.state_is_free(&xg)) {
        return None;
    }
    let n1 = network.n_nodes();
    let mut alpha = DMatrix::zeros(n1, n1);
    network.load(&xg);
    (network.decide(&mut alpha, 0.0) >= 0.0).then(|| Tree::new(&xg, alpha))
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::planner::RoutingUpdate;
    use crate::planner::extend::tests::{settings, toy};
    use crate::planner::sampling::{GoalBiasedSampler, UniformSampler};
    use crate::world::Bounds;
    use crate::{Point, planner::extend::max_robot_distance};

    fn solve_toy(seed: u64) -> (Tree, RrtStatus, u64) {
        let n = 2;
        let (mut geo, mut net) = toy(n);
        net.range = 7.0;
        let start = [1.0, 1.0, 2.0, 2.0];
        let goal = Point::new(8.5, 8.5);
        let mut alpha = DMatrix::zeros(net.n_nodes(), net.n_nodes());
        net.load(&start);
        assert!(net.solve(&mut alpha) >= 0.0);
        let mut tree = Tree::new(&start, alpha);
        let mut ext = Extender::new(2 * n, settings(RoutingUpdate::Lazy));
        let bounds = Bounds {
            min: Point::new(0.0, 0.0),
            max: Point::new(10.0, 10.0),
        };
        let mut sampler =
            GoalBiasedSampler::new(UniformSampler::new(bounds, 0.2), 2, goal, 0.3, 0.3);
        let mut rrt = Rrt::new(2 * n, net.n_nodes());
        let mut rng = StdRng::seed_from_u64(seed);
        let term = Termination {
            deadline: None,
            max_iterations: Some(20_000),
        };
        let status = rrt.grow(
            &mut tree,
            &mut ext,
            &mut geo,
            &mut net,
            &mut sampler,
            |x| (Point::new(x[2], x[3]) - goal).norm() < 0.3,
            &mut rng,
            &term,
        );
        (tree, status, net.solves as u64)
    }

    #[test]
    fn rrt_solves_the_toy_around_the_obstacle_with_valid_edges() {
        let (tree, status, _) = solve_toy(11);
        let RrtStatus::Solved(last) = status else {
            panic!("no solution")
        };
        let (mut geo, mut net) = toy(2);
        net.range = 7.0;
        let path = tree.path_to(last);
        assert_eq!(path[0], 0);
        let x = tree.x(last);
        assert!((Point::new(x[2], x[3]) - Point::new(8.5, 8.5)).norm() < 0.3);
        for w in path.windows(2) {
            let (a, b) = (tree.x(w[0]), tree.x(w[1]));
            assert!(geo.motion_is_free(a, b));
            // The parent's α certifies the edge at Δx resolution.
            let steps = ((max_robot_distance(a, b) / 0.1).ceil() as usize).max(1);
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                let y: Vec<f64> = a.iter().zip(b).map(|(p, q)| p + t * (q - p)).collect();
                net.load(&y);
                assert!(
                    net.margin_of(tree.alpha(w[0])) >= -1e-9,
                    "edge {w:?} at t = {t}"
                );
            }
            net.load(b);
            assert!(net.margin_of(tree.alpha(w[1])) >= 0.0);
        }
    }

    /// The toy's goal-biased sampler, plus a goal configuration for a goal tree.
    struct WithGoal(GoalBiasedSampler, Vec<f64>);

    impl StateSampler for WithGoal {
        fn sample(&mut self, rng: &mut StdRng, out: &mut [f64]) {
            self.0.sample(rng, out);
        }
        fn goal_config(&mut self, _rng: &mut StdRng) -> Option<Vec<f64>> {
            Some(self.1.clone())
        }
    }

    #[test]
    fn a_goal_tree_connection_gives_a_path_verified_under_each_states_alpha() {
        let (every, none): (Near, Near) = (|_| true, |_| false);
        // Grown only towards forward nodes near the goal (here: every node)…
        goal_tree_paths_are_verified(GoalTree::new(every));
        // …and on its own, with no forward node ever near: only the growth joins.
        goal_tree_paths_are_verified(GoalTree::new(none).with_growth(0.5));
    }

    /// Which forward states count as near the goal.
    type Near = fn(&[f64]) -> bool;

    /// Plans the toy with `goal_tree` from ten seeds: each solves, some by joining the
    /// trees, and every segment of every path holds under its first state's α.
    fn goal_tree_paths_are_verified(goal_tree: GoalTree<Near>) {
        let n = 2;
        let goal = Point::new(8.5, 8.5);
        let xg = vec![3.5, 5.3, 8.5, 8.5];
        let bounds = Bounds {
            min: Point::new(0.0, 0.0),
            max: Point::new(10.0, 10.0),
        };
        let mut connected = 0;
        for seed in 0..10 {
            let (mut geo, mut net) = toy(n);
            net.range = 7.0;
            let start = [1.0, 1.0, 2.0, 2.0];
            let mut alpha = DMatrix::zeros(net.n_nodes(), net.n_nodes());
            net.load(&start);
            assert!(net.solve(&mut alpha) >= 0.0);
            let mut tree = Tree::new(&start, alpha);
            let mut ext = Extender::new(2 * n, settings(RoutingUpdate::Lazy));
            // Little goal bias, so the goal tree has work to do.
            let inner =
                GoalBiasedSampler::new(UniformSampler::new(bounds, 0.2), 2, goal, 0.3, 0.02);
            let mut sampler = WithGoal(inner, xg.clone());
            let mut goal_tree = GoalTree {
                tree: None,
                failed: false,
                ..goal_tree
            };
            let mut rng = StdRng::seed_from_u64(seed);
            let term = Termination {
                deadline: None,
                max_iterations: Some(20_000),
            };
            let in_goal = |x: &[f64]| (Point::new(x[2], x[3]) - goal).norm() < 0.3;
            let status = Rrt::new(2 * n, net.n_nodes()).grow_connect(
                &mut tree,
                &mut goal_tree,
                &mut ext,
                &mut geo,
                &mut net,
                &mut sampler,
                in_goal,
                &mut rng,
                &term,
            );
            assert_ne!(status, RrtStatus::Exhausted, "seed {seed}");
            let back = goal_tree.tree.as_ref().expect("x_g is valid");
            if matches!(status, RrtStatus::Connected { .. }) {
                connected += 1;
            }
            let path = solution_path(&tree, Some(back), status);
            assert_eq!(path[0].0, start);
            assert!(in_goal(&path.last().expect("non-empty").0));
            for w in path.windows(2) {
                let ((a, alpha), (b, _)) = (&w[0], &w[1]);
                assert!(geo.motion_is_free(a, b));
                let steps = ((max_robot_distance(a, b) / 0.1).ceil() as usize).max(1);
                for s in 0..=steps {
                    let t = s as f64 / steps as f64;
                    let y: Vec<f64> = a.iter().zip(b).map(|(p, q)| p + t * (q - p)).collect();
                    net.load(&y);
                    assert!(net.margin_of(alpha) >= -1e-9, "seed {seed}, t = {t}");
                }
            }
        }
        assert!(connected > 0, "no seed connected the two trees");
    }

    #[test]
    fn rrt_is_deterministic_for_a_seed_and_differs_across_seeds() {
        let (a, sa, _) = solve_toy(5);
        let (b, sb, _) = solve_toy(5);
        let (c, _, _) = solve_toy(6);
        assert_eq!(sa, sb);
        assert_eq!(a.len(), b.len());
        for i in 0..a.len() {
            assert_eq!(a.x(i), b.x(i));
            assert_eq!(a.parent(i), b.parent(i));
        }
        let same = a.len() == c.len() && (0..a.len()).all(|i| a.x(i) == c.x(i));
        assert!(!same, "different seeds grew identical trees");
    }
}

#[cfg(test)]
mod real_network_tests {
    //! The RRT with the real radio model and SOCP, on an open field (every link in line of
    //! sight), before any map exists.

    use nalgebra::DMatrix;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    use super::*;
    use crate::Point;
    use crate::planner::RoutingUpdate;
    use crate::planner::extend::tests::settings;
    use crate::planner::sampling::predicted_goal;
    use crate::planner::sampling::{PredictedGoalSampler, UniformSampler};
    use crate::planner::validity::{GeometryChecker, RadioNetwork, motion_keeps_separation, robot};
    use crate::radio::{FreeSpace, RadioModel, RadioParams};
    use crate::routing::{RoutingMethod, RoutingSettings, Variance, reliability};
    use crate::world::Bounds;

    /// Robots of radius 0.2 in a box, nothing else.
    struct BoxGeometry {
        w: f64,
        h: f64,
    }

    impl GeometryChecker for BoxGeometry {
        fn state_is_free(&mut self, x: &[f64]) -> bool {
            self.motion_is_free(x, x)
        }
        fn motion_is_free(&mut self, a: &[f64], b: &[f64]) -> bool {
            let inside = |x: &[f64]| {
                (0..x.len() / 2).all(|i| {
                    let p = robot(x, i);
                    p.x >= 0.2 && p.y >= 0.2 && p.x <= self.w - 0.2 && p.y <= self.h - 0.2
                })
            };
            inside(a) && inside(b) && motion_keeps_separation(a, b, 0.4)
        }
    }

    fn run(n: usize, update: RoutingUpdate, seed: u64) -> (usize, u64, u64, f64, Vec<Vec<f64>>) {
        let base = Point::new(1.0, 6.0);
        let goal = Point::new(24.0, 6.0);
        let leader = n;
        let mut a_min = vec![0.0; n + 1];
        a_min[leader] = 0.25;
        let eps = 0.75;
        let mut net = RadioNetwork::from_parts(
            &FreeSpace,
            RadioModel::new(RadioParams::default()),
            base,
            n,
            a_min.clone(),
            eps,
            RoutingMethod::Robust,
            RoutingSettings::default(),
        );
        let mut geo = BoxGeometry { w: 30.0, h: 12.0 };
        let robots: Vec<Point> = (0..n)
            .map(|i| Point::new(2.0 + 0.5 * i as f64, 6.0))
            .collect();
        let x0: Vec<f64> = robots.iter().flat_map(|p| [p.x, p.y]).collect();
        let mut alpha = DMatrix::zeros(n + 1, n + 1);
        net.load(&x0);
        assert!(net.solve(&mut alpha) >= 0.0, "start infeasible");
        let mut tree = Tree::new(&x0, alpha);
        let mut ext = Extender::new(2 * n, settings(update));
        let bounds = Bounds {
            min: Point::new(0.0, 0.0),
            max: Point::new(30.0, 12.0),
        };
        let pg = predicted_goal(vec![base, goal], &robots, leader, goal, 1.0, 0.5);
        let mut sampler =
            PredictedGoalSampler::new(UniformSampler::new(bounds, 0.2), &pg, leader, 0.5);
        let mut rrt = Rrt::new(2 * n, n + 1);
        let mut rng = StdRng::seed_from_u64(seed);
        let term = Termination {
            deadline: None,
            max_iterations: Some(5_000),
        };
        let l = leader - 1;
        let t0 = std::time::Instant::now();
        let status = rrt.grow(
            &mut tree,
            &mut ext,
            &mut geo,
            &mut net,
            &mut sampler,
            |x| (Point::new(x[2 * l], x[2 * l + 1]) - goal).norm() < 0.5,
            &mut rng,
            &term,
        );
        let secs = t0.elapsed().as_secs_f64();
        let RrtStatus::Solved(last) = status else {
            panic!("not solved in 5000 iterations")
        };
        // Independent check at Δx/10 with the Φ form on fresh rates.
        let radio = RadioModel::new(RadioParams::default());
        let (mut rbar, mut rvar) = (DMatrix::zeros(n + 1, n + 1), DMatrix::zeros(n + 1, n + 1));
        let mut rel = vec![0.0; n + 1];
        let path = tree.path_to(last);
        for w in path.windows(2) {
            let (a, b) = (tree.x(w[0]), tree.x(w[1]));
            let d = crate::planner::extend::max_robot_distance(a, b);
            let steps = ((d / 0.01).ceil() as usize).max(1);
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                let mut nodes = vec![base];
                nodes.extend((0..n).map(|i| robot(a, i) + (robot(b, i) - robot(a, i)) * t));
                radio.fill_matrices(&FreeSpace, &nodes, &mut rbar, &mut rvar);
                reliability(
                    tree.alpha(w[0]),
                    &rbar,
                    &rvar,
                    Variance::Independent,
                    &a_min,
                    &mut rel,
                );
                let worst = rel[1..].iter().copied().fold(f64::INFINITY, f64::min);
                let tol = if s == 0 || s == steps { 1e-6 } else { 0.01 };
                assert!(
                    worst >= eps - tol,
                    "edge {w:?} t = {t}: reliability {worst}"
                );
            }
        }
        let states = path.iter().map(|&i| tree.x(i).to_vec()).collect();
        (
            tree.len(),
            net.counters.socp_solves,
            net.counters.rate_fills,
            secs,
            states,
        )
    }

    #[test]
    fn real_socp_open_field_lazy_vs_always() {
        for n in [3, 5] {
            let (nodes, solves, fills, secs, _) = run(n, RoutingUpdate::Lazy, 1);
            let (a_nodes, a_solves, _, a_secs, _) = run(n, RoutingUpdate::Always, 1);
            eprintln!(
                "N = {n}: lazy {nodes} nodes, {solves} SOCP, {fills} fills, {secs:.3} s; always {a_nodes} nodes, {a_solves} SOCP, {a_secs:.3} s"
            );
            assert!(3 * solves < a_solves, "lazy {solves} vs always {a_solves}");
        }
        // Deterministic for a seed.
        assert_eq!(
            run(3, RoutingUpdate::Lazy, 4).4,
            run(3, RoutingUpdate::Lazy, 4).4
        );
    }
}
