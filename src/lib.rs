//! # relaynet
//!
//! Motion planning for robust wireless networking, after Fink, Ribeiro and Kumar,
//! *Motion Planning for Robust Wireless Networking*.
//!
//! A fixed operating center, node 0 at `x_0`, and a team of `N` kinematic robots at
//! `x_1 .. x_N` (`ẋ_i = u_i`) form a multihop wireless network. The lead robot `ℓ`
//! visits the goals `X_g` while every robot `i` keeps an end-to-end rate to node 0
//!
//! ```text
//! a_i(α, x) = Σ_{j=0..N} α_ij R_ij(x) − Σ_{j=1..N} α_ji R_ji(x)          (eq. 1)
//! ```
//!
//! above its requirement with probability `ε`:
//!
//! ```text
//! P[ a_i(α, x) ≥ a_i,min ] ≥ ε   for all i = 1..N                      (eq. 2)
//! ```
//!
//! The point-to-point rates `R_ij` are random (path loss, shadowing and Gaussian fading in
//! dB, eq. 4). For a fixed configuration `x` the routing fractions `α` come from the
//! second-order cone program of eq. (5), which maximises a common slack `a_Δ`; the
//! configurations themselves come from an RRT over the joint space `R^{2N}` (Algorithms
//! 1–3) that recomputes `α` only when its reliability drops.
//!
//! The crate reads as the paper:
//!
//! | module | paper | what it holds |
//! |---|---|---|
//! | [`world`] | Sec. II-A | world files, vector and occupancy maps, geometry queries |
//! | [`radio`] | Sec. II-B, eq. 4 | received power, rate map, rate moments `R̄_ij`, `R̃_ij` |
//! | [`routing`] | Sec. II-C, eq. 5 | the robust-routing SOCP (Clarabel, and an interior-point method of our own) and its baselines |
//! | [`planner`] | Sec. III, Alg. 1–3 | RRT, EXTEND, biased sampling, goal prediction |
//! | [`sim`] | Sec. IV, eq. 9 | Rapier world, 5 Hz channel, reliability metrics; a learned channel model and robot failures |
//! | [`viz`] | Figs. 4, 6, 7 | Rerun recordings |
//! | [`bench`](mod@bench) | Sec. IV-B, Fig. 5 | the planning-time sweep and its plots |

#![warn(missing_docs)]

pub mod bench;
pub mod interrupt;
pub mod planner;
pub mod radio;
pub mod routing;
pub mod scenario;
pub mod seed;
pub mod sim;
pub mod stats;
pub mod viz;
pub mod world;

/// A point in the world frame, metres.
pub type Point = nalgebra::Point2<f64>;
