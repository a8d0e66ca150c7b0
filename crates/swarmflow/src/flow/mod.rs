//! Navigation by stream functions (paper sections 2-4; MODEL.md sections 1-4).
//!
//! A [`Field`] is built once from a [`FieldSpec`] (free stream, obstacles,
//! [`Method`], optional [`Escape`]) and then evaluated at any point and time
//! without allocating: [`Field::velocity`], [`Field::dw`], [`Field::w`].
//! Everything that can be precomputed (the exact method's Laurent
//! coefficients, the escape amplitudes) is computed in [`Field::build`].
//!
//! The [`FlowField`] trait is the open side: the simulation is generic over
//! it, so a user can drive a swarm with a flow of their own.

pub mod circle_theorem;
pub mod elements;
mod escape;
mod exact;
mod fmm;
pub mod motion;
pub mod obstacle;
pub mod stagnation;
mod threshold;
mod validate;

pub use elements::{FreeStream, Sink, Uniform};
pub use escape::Escape;
pub use exact::{ExactReport, SolveProgress, SolveSnapshot, TOLERANCE as EXACT_TOLERANCE, feasible as exact_feasible};
pub use motion::{Motion, PathPoint};
pub use obstacle::Obstacle;
pub use threshold::threshold_weight;
use validate::{check_geometry, validate};

use crate::error::FlowError;
use crate::geometry::DiskIndex;
use circle_theorem::{image_d2w, image_dw, image_w};
use num_complex::Complex64;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

const I: Complex64 = Complex64 { re: 0.0, im: 1.0 };

/// How the flows past several obstacles are combined (MODEL.md section 3).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Method {
    /// `w = f + sum_k (I_k[f] + i C_k ln((z - b_k)/a_k))`: each obstacle's
    /// circle-theorem image added as if it were alone. Cheap; not tangent to
    /// the boundaries where obstacles interact.
    Superposed,
    /// The paper's "addition and thresholding" (after Waydo and Murray): each
    /// obstacle's image and vortex enter the velocity with a smooth weight
    /// that is 1 within `influence * a_k` of its centre and 0 beyond twice
    /// that. Our reading; the paper does not give the rule.
    Thresholded {
        /// `R_k = influence * a_k`; default 3.
        influence: f64,
    },
    /// The flow tangent to every circle to round-off: the superposed flow
    /// plus Laurent corrections `sum_n c_kn (a_k / (z - b_k))^n` chosen so
    /// that every circle is a streamline.
    Exact,
}

impl Method {
    /// The scenario-file name of the method.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Superposed => "superposed",
            Method::Thresholded { .. } => "thresholded",
            Method::Exact => "exact",
        }
    }
}

/// Everything needed to build a [`Field`].
#[derive(Debug, Clone, PartialEq)]
pub struct FieldSpec {
    /// The free stream `f`: uniform flow and sinks.
    pub free: FreeStream,
    /// The obstacles, disjoint, with every sink outside all of them.
    pub obstacles: Vec<Obstacle>,
    /// How several obstacles are combined.
    pub method: Method,
    /// The escape vortex, if any.
    pub escape: Option<Escape>,
}

/// Anything that gives a velocity at a point and a time.
///
/// The simulation is generic over this trait; [`Field`] is the implementation
/// that scenario files build.
pub trait FlowField: Send + Sync {
    /// Velocity `u + i v` at `z` and time `t`.
    fn velocity(&self, z: Complex64, t: f64) -> Complex64;

    /// `w''(z)` at time `t`, where the field has one (a robot's flow
    /// feedforward looks at it, MODEL.md section 11); `None` (the
    /// default) where it does not.
    fn d2w(&self, z: Complex64, t: f64) -> Option<Complex64> {
        let _ = (z, t);
        None
    }

    /// The flow frozen at time `t`, for many evaluations at that one time,
    /// where that is cheaper than evaluating `self` at `t` each time: a
    /// field whose obstacles move places them and re-solves once
    /// ([`Field::frozen_at`]). `Ok(None)` (the default): evaluate `self`.
    /// The simulation asks once per time it evaluates (each state, each
    /// RK4 stage).
    fn frozen_at(&self, t: f64) -> Result<Option<Arc<dyn FlowField>>, FlowError> {
        let _ = t;
        Ok(None)
    }

    /// [`FlowField::frozen_at`], given up once `stop` is set where that
    /// takes long ([`FlowError::Interrupted`]: the exact solve of many
    /// moving bodies looks at it before each product of its solver). The
    /// default ignores `stop`.
    fn frozen_at_until(&self, t: f64, stop: Option<&AtomicBool>) -> Result<Option<Arc<dyn FlowField>>, FlowError> {
        let _ = stop;
        self.frozen_at(t)
    }
}

/// A built flow field, ready to evaluate.
#[derive(Debug, Clone)]
pub struct Field {
    spec: FieldSpec,
    /// `a_k^2`.
    a2: Vec<f64>,
    /// `K_k` of the escape vortex (empty without escape).
    escape_amplitude: Vec<f64>,
    exact: Option<exact::Corrections>,
    speed_scale: Option<f64>,
    /// For `thresholded`: the obstacles whose band `2 R_k` may reach a point.
    threshold_index: Option<DiskIndex>,
    /// For `thresholded`: each obstacle's band and image coefficient, in
    /// the order of the obstacles (read together in the velocity's loop).
    bands: Vec<Band>,
    /// `U e^{-i alpha}` (0 without a uniform flow), computed once.
    uniform_coef: Complex64,
    /// Whether any obstacle has circulation or an escape vortex.
    circulating: bool,
    /// Whether any obstacle has a motion: then every evaluation goes
    /// through the field frozen at its time ([`Field::frozen_at`]).
    moving: bool,
    /// Whether any obstacle has a non-zero body velocity (a field frozen
    /// at an instant): the translating-cylinder terms are evaluated.
    translating: bool,
    /// The last field frozen at a time, for evaluations of a moving field.
    snapshot: Snapshot,
    /// For `superposed` and `exact` with [`FAST_MIN`] obstacles or more:
    /// the obstacles' terms through the multipole tree.
    fast: Option<Arc<Fast>>,
    /// The obstacles' disks (where they are at `t = 0`) for
    /// [`Field::in_domain`], built at its first use.
    domain: std::sync::OnceLock<DiskIndex>,
    /// Whether `fast` has the fine cells' expansions for evaluations at
    /// points ([`fmm::Tree::expand_for_points`]): fields made by
    /// [`Field::build`] do; the fields a moving one is frozen into, one
    /// or more per step, do without (their cost, about 0.1 ms of a core
    /// per obstacle, would outweigh what a step's points gain from them).
    fine: bool,
}

/// Obstacles from which `superposed` and `exact` fields sum the obstacles'
/// terms through a fast multipole tree: O(1) work per evaluation in
/// the number of obstacles, within about 1e-15 of the direct sum (which
/// smaller fields keep, bit for bit).
pub const FAST_MIN: usize = 128;

/// The obstacles' terms of `w'` as multipole and local expansions.
#[derive(Debug)]
struct Fast {
    tree: Arc<fmm::Tree>,
    /// Every obstacle's term at `sin(omega t) = 0`.
    steady: fmm::Expansions,
    /// The escape vortices' part at unit `sin(omega t)`, if any.
    escape: Option<fmm::Expansions>,
    /// Per target (a leaf or a fine cell, by its index): where its near
    /// obstacles are in `near`, `(first, count)`.
    near_span: Vec<(u32, u32)>,
    /// Every target's near obstacles, target by target, each with the
    /// terms of its exact corrections that hold anywhere in the target
    /// ([`ALL_TERMS`] without corrections).
    near: Vec<(u32, u32)>,
}

/// No cut of a near obstacle's corrections known in advance.
const ALL_TERMS: u32 = u32::MAX;

impl Fast {
    /// The far obstacles' terms (and their derivative) at `z` for the
    /// escape factor `e`; `direct(k)` is called for each near obstacle.
    #[inline]
    fn far(&self, z: Complex64, e: f64, derivative: bool, mut direct: impl FnMut(usize, Option<usize>)) -> (Complex64, Complex64) {
        let tree = &self.tree;
        let escape = self.escape.as_ref().filter(|_| e != 0.0);
        match tree.target_at(&self.steady, z) {
            Some(target) => {
                let (mut v, mut d) = tree.local(&self.steady, target, z, derivative);
                if let Some(x) = escape {
                    let (v1, d1) = tree.local(x, target, z, derivative);
                    v += e * v1;
                    d += e * d1;
                }
                let (first, count) = self.near_span[target as usize];
                for &(k, m) in &self.near[first as usize..][..count as usize] {
                    direct(k as usize, (m != ALL_TERMS).then_some(m as usize));
                }
                (v, d)
            }
            None => {
                let (mut v, mut d) = tree.outside(&self.steady, z, derivative, &mut |k| direct(k, None));
                if let Some(x) = escape {
                    let (v1, d1) = tree.outside(x, z, derivative, &mut |_| {});
                    v += e * v1;
                    d += e * d1;
                }
                (v, d)
            }
        }
    }
}

/// What the thresholded velocity reads of one obstacle, computed once:
/// the same numbers as from the obstacle itself, without its other fields
/// between them in memory.
#[derive(Debug, Clone, Copy)]
struct Band {
    /// `b_k`.
    center: Complex64,
    /// `R_k`: the weight is 1 within it.
    big_r: f64,
    /// `R_k^2 (1 - 1e-12)`: below it the weight is 1 without a square root.
    inner2: f64,
    /// `(2 R_k)^2`: at or past it the weight is 0.
    band2: f64,
    /// `-a_k^2 conj(U e^{-i alpha})`: the image term's numerator without sinks.
    image: Complex64,
}

impl Band {
    fn new(center: Complex64, big_r: f64, a2: f64, uniform_coef: Complex64) -> Self {
        let band = 2.0 * big_r;
        Band {
            center,
            big_r,
            inner2: big_r * big_r * (1.0 - 1e-12),
            band2: band * band,
            image: -a2 * uniform_coef.conj(),
        }
    }
}

/// The last frozen field of a moving one, keyed by the time's bits.
#[derive(Default)]
struct Snapshot(Mutex<Option<(u64, Arc<Field>)>>);

impl Clone for Snapshot {
    fn clone(&self) -> Self {
        Snapshot::default()
    }
}

impl std::fmt::Debug for Snapshot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Snapshot")
    }
}

impl Field {
    /// Validates the spec and precomputes what evaluation needs.
    ///
    /// Fails when an obstacle has a non-positive radius, obstacles overlap,
    /// a sink lies inside an obstacle, or the exact method cannot converge.
    pub fn build(spec: FieldSpec) -> Result<Field, FlowError> {
        Field::build_with(spec, None)
    }

    /// [`Field::build`], saying how far the exact solve has got in
    /// `progress` as it goes (for a front end that shows it; the field is
    /// the same either way).
    pub fn build_with(mut spec: FieldSpec, progress: Option<&exact::SolveProgress>) -> Result<Field, FlowError> {
        // A path says where its body is at t = 0.
        for o in &mut spec.obstacles {
            if let Some(m) = &o.motion {
                o.center = m.position(o.center, 0.0);
            }
        }
        validate(&spec)?;
        let speed_scale = free_stream_speed_scale(&spec.free, &spec.obstacles);
        let escape_amplitude = match spec.escape {
            None => Vec::new(),
            Some(e) => spec
                .obstacles
                .iter()
                .map(|o| {
                    let u = match spec.free.uniform {
                        Some(u) => u.speed,
                        None => spec.free.dw(o.center).norm(),
                    };
                    e.gain * o.radius * u
                })
                .collect(),
        };
        Field::assemble(spec, escape_amplitude, speed_scale, true, None, progress)
    }

    /// The field of a validated spec, with its escape amplitudes and speed
    /// scale given (a frozen field keeps those of the field it froze).
    fn assemble(
        spec: FieldSpec,
        escape_amplitude: Vec<f64>,
        speed_scale: Option<f64>,
        fine: bool,
        stop: Option<&AtomicBool>,
        progress: Option<&exact::SolveProgress>,
    ) -> Result<Field, FlowError> {
        let a2 = spec.obstacles.iter().map(|o| o.radius * o.radius).collect();
        let moving = spec.obstacles.iter().any(|o| o.motion.is_some());
        let translating = !moving && spec.obstacles.iter().any(|o| o.velocity != Complex64::new(0.0, 0.0));
        let spec_uniform_coef = spec.free.uniform.map_or(Complex64::new(0.0, 0.0), |u| u.coefficient());
        let threshold_index = match spec.method {
            Method::Thresholded { influence } if !moving => Some(DiskIndex::new(
                &spec
                    .obstacles
                    .iter()
                    .map(|o| (o.center, 2.0 * o.threshold_radius(influence)))
                    .collect::<Vec<_>>(),
            )),
            _ => None,
        };
        let bands = match spec.method {
            Method::Thresholded { influence } if !moving => spec
                .obstacles
                .iter()
                .zip(&a2)
                .map(|(o, &a2)| Band::new(o.center, o.threshold_radius(influence), a2, spec_uniform_coef))
                .collect(),
            _ => Vec::new(),
        };
        let circulating = spec.escape.is_some() || spec.obstacles.iter().any(|o| o.circulation != 0.0);
        let mut field = Field {
            spec,
            a2,
            escape_amplitude,
            exact: None,
            speed_scale,
            threshold_index,
            bands,
            uniform_coef: spec_uniform_coef,
            circulating,
            moving,
            translating,
            snapshot: Snapshot::default(),
            fast: None,
            domain: std::sync::OnceLock::new(),
            fine,
        };
        let analytic = matches!(field.spec.method, Method::Exact | Method::Superposed);
        let tree = (!moving && analytic && field.spec.obstacles.len() >= FAST_MIN)
            .then(|| Arc::new(fmm::Tree::new(&field.spec.obstacles, field.fine)));
        if !moving && matches!(field.spec.method, Method::Exact) && field.spec.obstacles.len() > 1 {
            let (corrections, fast) = exact::solve(&field, tree.as_ref(), stop, progress)?;
            field.exact = Some(corrections);
            field.fast = fast;
        }
        if let (Some(tree), None) = (tree, &field.fast) {
            field.attach_fast(tree);
        }
        Ok(field)
    }

    /// Expands every obstacle's terms through `tree` (built on this
    /// field's obstacles); from then on `dw` and `d2w` go through it.
    fn attach_fast(&mut self, tree: Arc<fmm::Tree>) {
        let expand = |g: &(dyn Fn(usize, Complex64) -> Complex64 + Sync)| {
            if self.fine { tree.expand_for_points(g) } else { tree.expand(g) }
        };
        let steady = expand(&|k, r| self.obstacle_dw_from(k, r, Some(0.0)));
        let escape = self.spec.escape.map(|_| {
            expand(&|k, r| {
                let o = &self.spec.obstacles[k];
                let mut d = I * self.escape_amplitude[k] / r;
                if let Some(c) = &self.exact {
                    d += c.dw_escape_from(k, o, r);
                }
                d
            })
        });
        // The near obstacles of every target, each with the terms of its
        // corrections that hold anywhere in the target, in one array:
        // an evaluation reads one span of it.
        let mut near_span = vec![(0u32, 0u32); tree.target_count()];
        let mut near = Vec::new();
        for (target, center, radius, list) in tree.near_lists() {
            near_span[target as usize] = (near.len() as u32, list.len() as u32);
            near.extend(list.iter().map(|&k| {
                let o = &self.spec.obstacles[k as usize];
                let m = self.exact.as_ref().map_or(ALL_TERMS, |c| {
                    let m = c.terms_beyond(k as usize, o, (o.center - center).norm() - radius);
                    u32::try_from(m).unwrap_or(ALL_TERMS)
                });
                (k, m)
            }));
        }
        self.fast = Some(Arc::new(Fast {
            tree,
            steady,
            escape,
            near_span,
            near,
        }));
    }

    /// Obstacle `k`'s whole term of `w'` at `z = b_k + r`, from the
    /// offset `r` (the tree samples each obstacle's term about its centre),
    /// for the escape factor `spin` (`None`: no vortex anywhere): its image
    /// of the free stream, its body motion, its vortex and its exact
    /// corrections.
    #[inline]
    fn obstacle_dw_from(&self, k: usize, r: Complex64, spin: Option<f64>) -> Complex64 {
        let o = &self.spec.obstacles[k];
        let mut d = self.image_dw_from(r, o.center, self.a2[k]);
        self.add_motion_and_vortex_dw(k, r, spin, &mut d);
        if let Some(c) = &self.exact {
            d += c.dw_from(k, o, r, spin.unwrap_or(0.0));
        }
        d
    }

    /// Adds obstacle `k`'s translating-cylinder and vortex terms of `w'`
    /// at `z = b_k + r` to `d`, one after the other (the direct sum's order).
    #[inline]
    fn add_motion_and_vortex_dw(&self, k: usize, r: Complex64, spin: Option<f64>, d: &mut Complex64) {
        let o = &self.spec.obstacles[k];
        if self.translating {
            *d += translating_dw(o, self.a2[k], r);
        }
        if let Some(e) = spin {
            let c = self.circulation_at(k, e);
            if c != 0.0 {
                *d += I * c / r;
            }
        }
    }

    /// [`Field::obstacle_dw_from`] for the tree's near obstacles, the
    /// corrections cut at `terms` (`None`: cut for the point), with one
    /// real division (`1 / |z - b|^2`) in place of the complex ones.
    #[inline]
    fn near_dw(&self, k: usize, z: Complex64, spin: Option<f64>, terms: Option<usize>) -> Complex64 {
        let o = &self.spec.obstacles[k];
        let r = z - o.center;
        let inv = r.conj() * (1.0 / r.norm_sqr());
        let a2 = self.a2[k];
        let mut d = if self.spec.free.sinks.is_empty() {
            -a2 * self.uniform_coef.conj() * inv * inv
        } else {
            image_dw(&self.spec.free, z, o.center, a2)
        };
        if self.translating {
            d += o.velocity * a2 * inv * inv;
        }
        if let Some(e) = spin {
            let c = self.circulation_at(k, e);
            if c != 0.0 {
                d += I * c * inv;
            }
        }
        if let Some(c) = &self.exact {
            let s = spin.unwrap_or(0.0);
            d += match terms {
                Some(m) => c.dw_scaled(k, inv * o.radius, inv, s, m),
                None => c.dw_one(k, o, z, s),
            };
        }
        d
    }

    /// Obstacle `k`'s whole term of `w''` at `z` for the escape factor
    /// `e`, the corrections cut at `terms` if given (the cut that holds
    /// `w'` to the tolerance: `w''` serves Newton steps and curvature
    /// estimates, which need less).
    #[inline]
    fn obstacle_d2w(&self, k: usize, z: Complex64, e: f64, terms: Option<usize>) -> Complex64 {
        let o = &self.spec.obstacles[k];
        let r = z - o.center;
        let mut d = image_d2w(&self.spec.free, z, o.center, self.a2[k]) - I * self.circulation_at(k, e) / (r * r);
        if self.translating {
            d -= 2.0 * o.velocity * self.a2[k] / (r * r * r);
        }
        if let Some(c) = &self.exact {
            d += c.d2w_terms(k, o, z, e, terms.unwrap_or(usize::MAX));
        }
        d
    }

    /// Whether any obstacle moves.
    pub fn is_moving(&self) -> bool {
        self.moving
    }

    /// The field at the instant `t`: every moving obstacle placed at its
    /// centre `b_k(t)` with its velocity `V_k(t)` as the body velocity the
    /// flow matches on its circle (the translating-cylinder term
    /// `-V_k a_k^2 / (z - b_k)`, MODEL.md section 10), the exact method's
    /// corrections solved for that geometry. Evaluated at `t` (the escape
    /// vortex still turns with `t`), it is this field at `t`. A field with
    /// no moving obstacle is returned as it is. Fails where the obstacles
    /// overlap at `t`, or a sink is inside one, or the exact solve fails.
    pub fn frozen_at(&self, t: f64) -> Result<Field, FlowError> {
        self.frozen_at_until(t, None)
    }

    /// [`Field::frozen_at`], given up ([`FlowError::Interrupted`]) once
    /// `stop` is set: the exact solve looks at it before each product of
    /// its solver (fields of [`FAST_MIN`] obstacles or more; smaller ones
    /// solve in milliseconds).
    pub fn frozen_at_until(&self, t: f64, stop: Option<&AtomicBool>) -> Result<Field, FlowError> {
        if !self.moving {
            return Ok(self.clone());
        }
        let spec = FieldSpec {
            obstacles: self.spec.obstacles.iter().map(|o| o.at(t)).collect(),
            ..self.spec.clone()
        };
        check_geometry(&spec)?;
        Field::assemble(spec, self.escape_amplitude.clone(), self.speed_scale, false, stop, None)
    }

    /// The frozen field at `t` through the one-entry cache (`None` where
    /// it cannot be built).
    fn now(&self, t: f64) -> Option<Arc<Field>> {
        let mut slot = self.snapshot.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((bits, f)) = &*slot
            && *bits == t.to_bits()
        {
            return Some(Arc::clone(f));
        }
        let f = Arc::new(self.frozen_at(t).ok()?);
        *slot = Some((t.to_bits(), Arc::clone(&f)));
        Some(f)
    }

    /// The spec the field was built from.
    pub fn spec(&self) -> &FieldSpec {
        &self.spec
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.spec.obstacles
    }

    /// The free stream.
    pub fn free_stream(&self) -> &FreeStream {
        &self.spec.free
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.spec.method
    }

    /// The speed scale `S` of MODEL.md section 9 when the field alone
    /// determines it: the uniform speed, or the largest free-stream speed at
    /// an obstacle centre. `None` without uniform flow and without obstacles
    /// (then the agents' starts decide, see [`speed_scale_at`]).
    pub fn speed_scale(&self) -> Option<f64> {
        self.speed_scale
    }

    /// The escape amplitudes `K_k` (empty without escape).
    pub fn escape_amplitudes(&self) -> &[f64] {
        &self.escape_amplitude
    }

    /// What the exact method's solve did (`None` for other methods or one
    /// obstacle).
    pub fn exact_report(&self) -> Option<ExactReport> {
        self.exact.as_ref().map(|c| c.report)
    }

    /// The complex velocity `w'(z) = u - i v` at time `t`.
    #[inline]
    ///
    /// For a moving field this goes through the field frozen at `t` (one
    /// kept: evaluate many points at one time, or use
    /// [`Field::frozen_at`]); NaN where it cannot be built at `t`.
    pub fn dw(&self, z: Complex64, t: f64) -> Complex64 {
        if self.moving {
            return self.now(t).map_or(Complex64::new(f64::NAN, f64::NAN), |f| f.dw(z, t));
        }
        let f = &self.spec.free;
        let mut d = self.uniform_coef;
        for s in &f.sinks {
            d -= s.strength / (z - s.at);
        }
        let spin = self.spin(t);
        match self.spec.method {
            Method::Thresholded { .. } => {
                let near = self.threshold_index.as_ref().map_or(&[][..], |i| i.near(z));
                let plain = self.spec.free.sinks.is_empty();
                if plain && !self.translating && spin.is_none() {
                    // Uniform flow and still bodies (the common field):
                    // every listed obstacle's term computed and kept by a
                    // select, not a branch (whether a point is in a band
                    // is a coin's toss), with the loop's arithmetic below.
                    for &k in near {
                        let b = &self.bands[k as usize];
                        let r = z - b.center;
                        let r2 = r.norm_sqr();
                        let s = if r2 < b.inner2 { 1.0 } else { threshold_weight(r2.sqrt(), b.big_r) };
                        let next = d + s * (b.image / (r * r));
                        d = if !(r2 >= b.band2) & (s > 0.0) { next } else { d };
                    }
                    return d;
                }
                for &k in near {
                    let k = k as usize;
                    let b = &self.bands[k];
                    let r = z - b.center;
                    let r2 = r.norm_sqr();
                    if r2 >= b.band2 {
                        continue;
                    }
                    // Well inside the inner disk the weight is 1: no square root.
                    let s = if r2 < b.inner2 { 1.0 } else { threshold_weight(r2.sqrt(), b.big_r) };
                    if s > 0.0 {
                        let mut term = if plain {
                            b.image / (r * r)
                        } else {
                            circle_theorem::image_dw_from(f, r, b.center, self.a2[k])
                        };
                        if self.translating {
                            term += translating_dw(&self.spec.obstacles[k], self.a2[k], r);
                        }
                        if let Some(e) = spin {
                            let c = self.circulation_at(k, e);
                            if c != 0.0 {
                                term += I * c / r;
                            }
                        }
                        d += s * term;
                    }
                }
            }
            Method::Superposed | Method::Exact if self.fast.is_some() => {
                let fast = self.fast.as_deref().expect("checked");
                let mut near = Complex64::new(0.0, 0.0);
                let (far, _) = fast.far(z, spin.unwrap_or(0.0), false, |k, m| near += self.near_dw(k, z, spin, m));
                d += far + near;
            }
            Method::Superposed | Method::Exact => {
                for (k, o) in self.spec.obstacles.iter().enumerate() {
                    let r = z - o.center;
                    d += self.image_dw_from(r, o.center, self.a2[k]);
                    self.add_motion_and_vortex_dw(k, r, spin, &mut d);
                }
                if let Some(c) = &self.exact {
                    d += c.dw(&self.spec.obstacles, z, self.escape_factor(t));
                }
            }
        }
        d
    }

    /// `I[f]'(z)` at `z = b + r`, from the offset `r`, with the uniform
    /// coefficient precomputed.
    #[inline]
    fn image_dw_from(&self, r: Complex64, b: Complex64, a2: f64) -> Complex64 {
        if self.spec.free.sinks.is_empty() {
            return -a2 * self.uniform_coef.conj() / (r * r);
        }
        circle_theorem::image_dw_from(&self.spec.free, r, b, a2)
    }

    /// The velocity `u + i v = conj(w'(z))` at time `t`.
    #[inline]
    pub fn velocity(&self, z: Complex64, t: f64) -> Complex64 {
        self.dw(z, t).conj()
    }

    /// `w''(z)` for the analytic methods (`superposed`, `exact`); `None` for
    /// `thresholded`, whose velocity is not analytic in the blending bands
    /// (the stagnation search then takes differences of `w'`).
    pub fn d2w(&self, z: Complex64, t: f64) -> Option<Complex64> {
        if let Method::Thresholded { .. } = self.spec.method {
            return None;
        }
        Some(self.weighted_d2w(z, t))
    }

    /// `w''(z)` at time `t` as a robot's flow feedforward reads it (MODEL.md
    /// section 11): [`Field::d2w`] for the analytic methods; for
    /// `thresholded`, the velocity's weights applied to each obstacle's
    /// `w''` (as [`Field::w`] weights each term). The weights' own
    /// variation is left out, so that inside each inner disk and outside
    /// every band it is the analytic `w''` of what is there.
    pub fn weighted_d2w(&self, z: Complex64, t: f64) -> Complex64 {
        if self.moving {
            return self.now(t).map_or(Complex64::new(f64::NAN, f64::NAN), |f| f.weighted_d2w(z, t));
        }
        let f = &self.spec.free;
        let mut d = f.d2w(z);
        if let Some(fast) = &self.fast {
            let e = self.escape_factor(t);
            let mut near = Complex64::new(0.0, 0.0);
            let (_, far) = fast.far(z, e, true, |k, m| near += self.obstacle_d2w(k, z, e, m));
            return d + far + near;
        }
        // Adds obstacle k's w'' with its weight (1 but for `thresholded`),
        // term by term, in the order of the analytic sum.
        let add = |d: &mut Complex64, k: usize| {
            let o = &self.spec.obstacles[k];
            let r = z - o.center;
            let weight = match self.spec.method {
                Method::Thresholded { influence } => threshold_weight(crate::geometry::abs(r), o.threshold_radius(influence)),
                _ => 1.0,
            };
            if weight == 0.0 {
                return;
            }
            *d += weight * (image_d2w(f, z, o.center, self.a2[k]) - I * self.circulation(k, t) / (r * r));
            if self.translating {
                *d -= weight * (2.0 * o.velocity * self.a2[k] / (r * r * r));
            }
        };
        match &self.threshold_index {
            Some(index) => index.near(z).iter().for_each(|&k| add(&mut d, k as usize)),
            None => (0..self.spec.obstacles.len()).for_each(|k| add(&mut d, k)),
        }
        if let Some(c) = &self.exact {
            d += c.d2w(&self.spec.obstacles, z, self.escape_factor(t));
        }
        d
    }

    /// The complex potential `w = phi + i psi` at time `t`, with principal
    /// branches of every logarithm (so `phi` jumps across a vortex's cut and
    /// `psi` across a sink's). For `thresholded`, the same weights as the
    /// velocity applied to each term (MODEL.md section 3).
    pub fn w(&self, z: Complex64, t: f64) -> Complex64 {
        if self.moving {
            return self.now(t).map_or(Complex64::new(f64::NAN, f64::NAN), |f| f.w(z, t));
        }
        let f = &self.spec.free;
        let mut w = f.w(z);
        for (k, o) in self.spec.obstacles.iter().enumerate() {
            let mut term = image_w(f, z, o.center, self.a2[k]) + I * self.circulation(k, t) * ((z - o.center) / o.radius).ln();
            if self.translating {
                term -= o.velocity * self.a2[k] / (z - o.center);
            }
            let s = match self.spec.method {
                Method::Thresholded { influence } => threshold_weight(crate::geometry::abs(z - o.center), o.threshold_radius(influence)),
                _ => 1.0,
            };
            if s > 0.0 {
                w += s * term;
            }
        }
        if let Some(c) = &self.exact {
            w += c.w(&self.spec.obstacles, z, self.escape_factor(t));
        }
        w
    }

    /// Whether `z` is in the flow domain: on or outside every flow cylinder
    /// (moving ones where they are at `t = 0`; see [`Field::in_domain_at`]).
    pub fn in_domain(&self, z: Complex64) -> bool {
        // Through a grid of the disks: the same answer as a pass over
        // every obstacle (the index lists a superset of the disks that
        // may hold `z`), at the cost of the few near it.
        let index = self
            .domain
            .get_or_init(|| DiskIndex::new(&self.spec.obstacles.iter().map(|o| (o.center, o.radius)).collect::<Vec<_>>()));
        !index.near(z).iter().any(|&k| self.spec.obstacles[k as usize].contains(z))
    }

    /// Whether `z` is in the flow domain at time `t`, every body where it
    /// is then.
    pub fn in_domain_at(&self, z: Complex64, t: f64) -> bool {
        !self
            .spec
            .obstacles
            .iter()
            .any(|o| (z - o.center_at(t)).norm_sqr() < o.radius * o.radius)
    }

    /// The first obstacle whose flow cylinder holds `z` at time `t`, every
    /// body where it is then, deeper than round-off (by more than `1e-12`
    /// of its radius: a point computed on the circle is on it): there the
    /// formulas give the image field's numbers, not a flow the robots
    /// could be in.
    pub fn inside_at(&self, z: Complex64, t: f64) -> Option<usize> {
        self.spec.obstacles.iter().position(|o| {
            let r = o.radius * (1.0 - 1e-12);
            (z - o.center_at(t)).norm_sqr() < r * r
        })
    }
}

impl FlowField for Field {
    #[inline]
    fn velocity(&self, z: Complex64, t: f64) -> Complex64 {
        Field::velocity(self, z, t)
    }

    fn d2w(&self, z: Complex64, t: f64) -> Option<Complex64> {
        Some(Field::weighted_d2w(self, z, t))
    }

    fn frozen_at(&self, t: f64) -> Result<Option<Arc<dyn FlowField>>, FlowError> {
        if !self.moving {
            return Ok(None);
        }
        Ok(Some(Arc::new(Field::frozen_at(self, t)?)))
    }

    fn frozen_at_until(&self, t: f64, stop: Option<&AtomicBool>) -> Result<Option<Arc<dyn FlowField>>, FlowError> {
        if !self.moving {
            return Ok(None);
        }
        Ok(Some(Arc::new(Field::frozen_at_until(self, t, stop)?)))
    }
}

/// The derivative of the translating-cylinder term `-V a^2 / (z - b)`:
/// `V a^2 / (z - b)^2`, from the offset `r = z - b`.
#[inline]
pub(crate) fn translating_dw(o: &Obstacle, a2: f64, r: Complex64) -> Complex64 {
    o.velocity * a2 / (r * r)
}

/// The speed scale `S` of MODEL.md section 9 for a field and the agents'
/// starts: the uniform speed; otherwise the largest free-stream speed at an
/// obstacle centre; otherwise at an agent start. Zero where the flow is
/// still there (then the default stuck speed is zero too, and no agent is
/// stuck).
pub fn speed_scale_at(field: &Field, starts: &[Complex64]) -> f64 {
    field.speed_scale().unwrap_or_else(|| {
        starts
            .iter()
            .map(|&z| field.free_stream().dw(z).norm())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
    })
}

fn free_stream_speed_scale(free: &FreeStream, obstacles: &[Obstacle]) -> Option<f64> {
    if let Some(u) = free.uniform {
        return Some(u.speed);
    }
    if obstacles.is_empty() {
        return None;
    }
    Some(obstacles.iter().map(|o| free.dw(o.center).norm()).fold(0.0, f64::max))
}
