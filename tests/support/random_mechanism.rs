//! Random mechanisms for property tests, as model files, with an
//! independent numeric evaluation of their amended potential and
//! constraints (plain rotation matrices, nothing from the generator).
//!
//! A hub turns about the world z axis (driven); bodies hang from earlier
//! bodies (serial or branched trees of up to `max_bodies`) by revolute,
//! prismatic or fixed joints with random offsets and axes; masses, inertias
//! (full tensors), torsion springs on revolute joints, linear springs on
//! prismatic ones, and distance constraints that close loops. Gravity is
//! along z, so every such mechanism has steady equilibria. Masses and
//! stiffnesses are parameters, plus one length `L` in an offset, so that the
//! parameter derivatives are exercised.
//!
//! Shared by codegen/tests/suite/random_mechanisms.rs (derivatives of the emitted
//! code, interpreted) and tests/suite/build_failure.rs (solves through the
//! runtime in a scratch crate).
#![allow(dead_code)]

/// A tiny deterministic generator (xorshift64*), so that a seed is a mechanism.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.range(0.0, 1.0) < p
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    Revolute,
    Prismatic,
    Fixed,
}

#[derive(Clone, Debug)]
pub struct Body {
    /// Index of the mass parameter.
    pub mass_param: usize,
    pub com: [f64; 3],
    /// Ixx, Iyy, Izz, Ixy, Ixz, Iyz about the COM, body frame.
    pub inertia: [f64; 6],
}

#[derive(Clone, Debug)]
pub struct Joint {
    pub kind: Kind,
    pub parent: Option<usize>,
    /// Offset in the parent frame; `at[0]` is scaled by the parameter L when `scaled`.
    pub at: [f64; 3],
    pub scaled: bool,
    pub axis: [f64; 3],
    pub initial: f64,
    /// Torsion or linear spring: (stiffness parameter, free angle or length).
    pub spring: Option<(usize, f64)>,
    /// A constant generalized force on the joint (its parameter).
    pub load: Option<usize>,
}

/// A rotor driven at its own rate (a parameter) about an axis of a body:
/// symmetric about that axis (axial inertia C, transverse A), its centre of
/// mass on it at `along`, so that its spin angle is cyclic.
#[derive(Clone, Debug)]
pub struct Rotor {
    pub parent: Option<usize>,
    pub at: [f64; 3],
    pub axis: [f64; 3],
    pub mass_param: usize,
    pub rate_param: usize,
    pub a: f64,
    pub c: f64,
    pub along: f64,
}

#[derive(Clone, Debug)]
pub struct Link {
    /// (body or None for ground, point in that frame) at both ends.
    pub a: (Option<usize>, [f64; 3]),
    pub b: (Option<usize>, [f64; 3]),
    pub length: f64,
}

#[derive(Clone, Debug)]
pub struct Mechanism {
    pub yaml: String,
    /// Parameter names and nominal values, in file order.
    pub params: Vec<(String, f64)>,
    pub hub_inertia: [f64; 6],
    /// The bodies besides the hub (`b0`, `b1`, ...); joints[i] carries body i,
    /// from body `parent` or from the hub (None).
    pub bodies: Vec<Body>,
    pub joints: Vec<Joint>,
    pub links: Vec<Link>,
    pub gravity: f64,
    /// Downward point forces: (body, point in its frame, magnitude parameter).
    pub thrusts: Vec<(usize, [f64; 3], usize)>,
    pub rotor: Option<Rotor>,
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

fn fmt(x: f64) -> String {
    format!("{x:?}")
}

impl Mechanism {
    /// A random mechanism with 1 to `max_bodies` bodies besides the hub.
    pub fn random(seed: u64, max_bodies: usize) -> Mechanism {
        let mut r = Rng::new(seed);
        let n = 1 + r.below(max_bodies.max(1));
        let mut params: Vec<(String, f64)> = vec![("L".into(), r.range(0.2, 1.0))];
        let mut bodies = Vec::new();
        let mut joints = Vec::new();
        let inertia = |r: &mut Rng| {
            let d = [r.range(0.01, 0.2), r.range(0.01, 0.2), r.range(0.01, 0.2)];
            // Diagonally dominant products keep the tensor positive definite
            // and the moments within the triangle inequality.
            let (a, b, c) = (d[0] + d[1], d[1] + d[2], d[0] + d[2]);
            let p = 0.2 * d.iter().fold(f64::INFINITY, |m, x| m.min(*x));
            [b, c, a, r.range(-p, p), r.range(-p, p), r.range(-p, p)]
        };
        let hub_inertia = [0.3, 0.3, 0.5, 0.0, 0.0, 0.0];
        for i in 0..n {
            params.push((format!("m{i}"), r.range(0.2, 3.0)));
            let com = [r.range(-0.3, 0.3), r.range(-0.3, 0.3), r.range(-0.6, 0.0)];
            bodies.push(Body { mass_param: params.len() - 1, com, inertia: inertia(&mut r) });
            let parent = if i == 0 || r.chance(0.3) { None } else { Some(r.below(i)) };
            let kind = match r.below(10) {
                0..=6 => Kind::Revolute,
                7 | 8 => Kind::Prismatic,
                _ => Kind::Fixed,
            };
            let kind = if i == 0 && kind == Kind::Fixed { Kind::Revolute } else { kind };
            let axis = if r.chance(0.4) {
                let mut a = [0.0; 3];
                a[r.below(3)] = if r.chance(0.5) { 1.0 } else { -1.0 };
                a
            } else {
                unit([r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0)])
            };
            let scaled = parent.is_none() && r.chance(0.5);
            let at = if parent.is_none() {
                [r.range(0.05, 0.4), r.range(-0.1, 0.1), r.range(-0.3, 0.0)]
            } else {
                [r.range(-0.2, 0.2), r.range(-0.2, 0.2), r.range(-0.5, -0.1)]
            };
            let spring = match kind {
                Kind::Fixed => None,
                Kind::Revolute if r.chance(0.3) => None,
                _ => {
                    params.push((format!("k{i}"), r.range(5.0, 80.0)));
                    Some((
                        params.len() - 1,
                        if kind == Kind::Prismatic { r.range(0.0, 0.2) } else { r.range(-0.3, 0.3) },
                    ))
                }
            };
            let initial = match kind {
                Kind::Revolute => r.range(-0.6, 0.6),
                Kind::Prismatic => r.range(0.0, 0.2),
                Kind::Fixed => 0.0,
            };
            joints.push(Joint { kind, parent, at, scaled, axis, initial, spring, load: None });
        }
        let mut m = Mechanism {
            yaml: String::new(),
            params,
            hub_inertia,
            bodies,
            joints,
            links: Vec::new(),
            gravity: 9.81,
            thrusts: Vec::new(),
            rotor: None,
        };
        // Closed loops: distance constraints at the initial configuration,
        // at most one fewer than the free coordinates.
        let free = m.joints.iter().filter(|j| j.kind != Kind::Fixed).count();
        let loops = if free >= 2 && r.chance(0.6) { 1 + r.below((free - 1).min(2)) } else { 0 };
        let q0: Vec<f64> = m.joints.iter().filter(|j| j.kind != Kind::Fixed).map(|j| j.initial).collect();
        for _ in 0..loops {
            let bi = r.below(n);
            let a = (Some(bi), [r.range(-0.3, 0.3), r.range(-0.3, 0.3), r.range(-0.4, 0.0)]);
            let b = if r.chance(0.3) {
                (None, [0.0, 0.0, r.range(-1.5, -0.5)])
            } else {
                (Some(r.below(n)), [r.range(-0.3, 0.3), r.range(-0.3, 0.3), r.range(-0.4, 0.0)])
            };
            if b.0 == a.0 {
                continue;
            }
            let b_nom: Vec<f64> = m.params.iter().map(|p| p.1).collect();
            let (pa, pb) = (m.point(&q0, &b_nom, a.0, a.1), m.point(&q0, &b_nom, b.0, b.1));
            let length = ((0..3).map(|k| (pa[k] - pb[k]).powi(2)).sum::<f64>()).sqrt();
            if length > 1e-3 {
                m.links.push(Link { a, b, length });
            }
        }
        // Loads and a second rate, drawn after everything else.
        for i in 0..m.joints.len() {
            if m.joints[i].kind != Kind::Fixed && r.chance(0.2) {
                m.params.push((format!("Q{i}"), r.range(-2.0, 2.0)));
                m.joints[i].load = Some(m.params.len() - 1);
            }
        }
        for bi in 0..n {
            if r.chance(0.2) {
                m.params.push((format!("T{bi}"), r.range(0.5, 5.0)));
                let p = [r.range(-0.2, 0.2), r.range(-0.2, 0.2), r.range(-0.3, 0.0)];
                m.thrusts.push((bi, p, m.params.len() - 1));
            }
        }
        if r.chance(0.3) {
            let parent = if r.chance(0.3) { None } else { Some(r.below(n)) };
            let at = [r.range(-0.2, 0.2), r.range(-0.2, 0.2), r.range(-0.3, 0.0)];
            let axis = unit([r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0)]);
            m.params.push(("mr".into(), r.range(0.2, 2.0)));
            let mass_param = m.params.len() - 1;
            m.params.push(("sr".into(), r.range(5.0, 40.0)));
            let rate_param = m.params.len() - 1;
            let (a, c, along) = (r.range(0.01, 0.1), r.range(0.01, 0.2), r.range(-0.2, 0.2));
            m.rotor = Some(Rotor { parent, at, axis, mass_param, rate_param, a, c, along });
        }
        m.yaml = m.to_yaml();
        m
    }

    fn to_yaml(&self) -> String {
        let mut y = String::from(
            "# A random mechanism (tests/support/random_mechanism.rs).\ngravity: [0, 0, \"-g\"]\nparameters:\n",
        );
        for (name, v) in &self.params {
            y.push_str(&format!("  {name}: {{ value: {}, tolerance: 1% }}\n", fmt(*v)));
        }
        y.push_str("  g: 9.81\nbodies:\n");
        let h = self.hub_inertia;
        y.push_str(&format!("  hub: {{ mass: 1.0, inertia: [{}, {}, {}] }}\n", h[0], h[1], h[2]));
        for (i, b) in self.bodies.iter().enumerate() {
            let c = b.com;
            let t = b.inertia;
            y.push_str(&format!(
                "  b{i}: {{ mass: {}, com: [{}, {}, {}], inertia: [{}, {}, {}, {}, {}, {}] }}\n",
                self.params[b.mass_param].0,
                fmt(c[0]),
                fmt(c[1]),
                fmt(c[2]),
                fmt(t[0]),
                fmt(t[1]),
                fmt(t[2]),
                fmt(t[3]),
                fmt(t[4]),
                fmt(t[5])
            ));
        }
        if let Some(ro) = &self.rotor {
            let (ax, d) = (ro.axis, ro.c - ro.a);
            y.push_str(&format!(
                "  rotor: {{ mass: {}, com: [{}, {}, {}], inertia: [{}, {}, {}, {}, {}, {}] }}\n",
                self.params[ro.mass_param].0,
                fmt(ro.along * ax[0]),
                fmt(ro.along * ax[1]),
                fmt(ro.along * ax[2]),
                fmt(ro.a + d * ax[0] * ax[0]),
                fmt(ro.a + d * ax[1] * ax[1]),
                fmt(ro.a + d * ax[2] * ax[2]),
                fmt(d * ax[0] * ax[1]),
                fmt(d * ax[0] * ax[2]),
                fmt(d * ax[1] * ax[2])
            ));
        }
        y.push_str(
            "joints:\n  - { name: spin, type: revolute, parent: ground, child: hub, axis: [0, 0, 1], driven: true }\n",
        );
        if let Some(ro) = &self.rotor {
            let parent = ro.parent.map_or("hub".to_string(), |p| format!("b{p}"));
            y.push_str(&format!(
                "  - {{ name: rotor_spin, type: revolute, parent: {parent}, child: rotor, at: [{}, {}, {}], axis: [{}, {}, {}], rate: {} }}\n",
                fmt(ro.at[0]),
                fmt(ro.at[1]),
                fmt(ro.at[2]),
                fmt(ro.axis[0]),
                fmt(ro.axis[1]),
                fmt(ro.axis[2]),
                self.params[ro.rate_param].0
            ));
        }
        for (i, j) in self.joints.iter().enumerate() {
            let parent = j.parent.map_or("hub".to_string(), |p| format!("b{p}"));
            let kind = match j.kind {
                Kind::Revolute => "revolute",
                Kind::Prismatic => "prismatic",
                Kind::Fixed => "fixed",
            };
            let x = if j.scaled { format!("\"{}*L\"", fmt(j.at[0])) } else { fmt(j.at[0]) };
            let at = format!("[{x}, {}, {}]", fmt(j.at[1]), fmt(j.at[2]));
            if j.kind == Kind::Fixed {
                y.push_str(&format!("  - {{ name: j{i}, type: fixed, parent: {parent}, child: b{i}, at: {at} }}\n"));
            } else {
                let a = j.axis;
                y.push_str(&format!(
                    "  - {{ name: j{i}, type: {kind}, parent: {parent}, child: b{i}, at: {at}, axis: [{}, {}, {}], initial: {} }}\n",
                    fmt(a[0]),
                    fmt(a[1]),
                    fmt(a[2]),
                    fmt(j.initial)
                ));
            }
        }
        let mut points = Vec::new();
        for (i, j) in self.joints.iter().enumerate() {
            if j.kind == Kind::Prismatic && j.spring.is_some() {
                // The spring runs from the joint's origin on the parent to the child's origin.
                let parent = j.parent.map_or("hub".to_string(), |p| format!("b{p}"));
                let x = if j.scaled { format!("\"{}*L\"", fmt(j.at[0])) } else { fmt(j.at[0]) };
                points.push(format!("  s{i}a: {{ body: {parent}, at: [{x}, {}, {}] }}", fmt(j.at[1]), fmt(j.at[2])));
                points.push(format!("  s{i}b: {{ body: b{i}, at: [0, 0, 0] }}"));
            }
        }
        for (k, l) in self.links.iter().enumerate() {
            for (end, (body, p)) in [("a", l.a), ("b", l.b)] {
                let on = body.map_or("ground".to_string(), |b| format!("b{b}"));
                points.push(format!(
                    "  c{k}{end}: {{ body: {on}, at: [{}, {}, {}] }}",
                    fmt(p[0]),
                    fmt(p[1]),
                    fmt(p[2])
                ));
            }
        }
        for (n, (bi, p, _)) in self.thrusts.iter().enumerate() {
            points.push(format!("  t{n}: {{ body: b{bi}, at: [{}, {}, {}] }}", fmt(p[0]), fmt(p[1]), fmt(p[2])));
        }
        if !points.is_empty() {
            y.push_str("points:\n");
            y.push_str(&points.join("\n"));
            y.push('\n');
        }
        if !self.links.is_empty() {
            y.push_str("constraints:\n");
            for (k, l) in self.links.iter().enumerate() {
                y.push_str(&format!(
                    "  - {{ name: c{k}, type: distance, between: [c{k}a, c{k}b], length: {} }}\n",
                    fmt(l.length)
                ));
            }
        }
        let springs: Vec<String> = self
            .joints
            .iter()
            .enumerate()
            .filter_map(|(i, j)| {
                let (k, free) = j.spring?;
                let kname = &self.params[k].0;
                Some(match j.kind {
                    Kind::Revolute => {
                        format!(
                            "  - {{ type: torsion_spring, joint: j{i}, stiffness: {kname}, free_angle: {} }}",
                            fmt(free)
                        )
                    }
                    _ => format!(
                        "  - {{ name: sp{i}, type: spring, between: [s{i}a, s{i}b], stiffness: {kname}, free_length: {} }}",
                        fmt(free)
                    ),
                })
            })
            .collect();
        let mut springs = springs;
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(qp) = j.load {
                springs.push(format!("  - {{ type: joint_load, joint: j{i}, value: {} }}", self.params[qp].0));
            }
        }
        for (n, (_, _, tp)) in self.thrusts.iter().enumerate() {
            springs
                .push(format!("  - {{ type: point_force, point: t{n}, force: [0, 0, \"-{}\"] }}", self.params[*tp].0));
        }
        if !springs.is_empty() {
            y.push_str("forces:\n");
            y.push_str(&springs.join("\n"));
            y.push('\n');
        }
        y
    }

    /// Number of free coordinates (revolute and prismatic joints).
    pub fn nq(&self) -> usize {
        self.joints.iter().filter(|j| j.kind != Kind::Fixed).count()
    }

    /// World poses (R, o) of the bodies at free coordinates `q` (in joint
    /// order) and parameters `b` (in file order), with the hub at rest.
    fn poses(&self, q: &[f64], b: &[f64]) -> Vec<([[f64; 3]; 3], [f64; 3])> {
        let ident = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut out: Vec<([[f64; 3]; 3], [f64; 3])> = Vec::new();
        let mut k = 0;
        for j in &self.joints {
            let (rp, op) = match j.parent {
                None => (ident, [0.0; 3]),
                Some(p) => out[p],
            };
            let mut at = j.at;
            if j.scaled {
                at[0] *= b[0];
            }
            let o = add(op, mat_vec(&rp, at));
            let a = unit(j.axis);
            let pose = match j.kind {
                Kind::Fixed => (rp, o),
                Kind::Prismatic => {
                    let d = q[k];
                    k += 1;
                    (rp, add(o, mat_vec(&rp, [a[0] * d, a[1] * d, a[2] * d])))
                }
                Kind::Revolute => {
                    let t = q[k];
                    k += 1;
                    (mat_mul(&rp, &rotation(a, t)), o)
                }
            };
            out.push(pose);
        }
        out
    }

    /// World position of a point on a body (None: ground).
    pub fn point(&self, q: &[f64], b: &[f64], body: Option<usize>, p: [f64; 3]) -> [f64; 3] {
        match body {
            None => p,
            Some(i) => {
                let (r, o) = self.poses(q, b)[i];
                add(o, mat_vec(&r, p))
            }
        }
    }

    /// V − T₀ at free coordinates `q`, parameters `b` (file order, g last
    /// or absent for 9.81), spin rate `w`: with only the spin turning, the mechanism rotates
    /// rigidly about z, so v = Ω ẑ × r and ω = Ω ẑ.
    pub fn v_eff(&self, q: &[f64], b: &[f64], w: f64) -> f64 {
        // g is the file's last parameter, after those in `params`.
        let gravity = b.get(self.params.len()).copied().unwrap_or(self.gravity);
        let poses = self.poses(q, b);
        let mut v = 0.0;
        // The hub: at the origin, T₀ = ½ Ω² Izz.
        let mut t0 = 0.5 * w * w * self.hub_inertia[2];
        for (i, body) in self.bodies.iter().enumerate() {
            let (r, o) = poses[i];
            let m = b[body.mass_param];
            let g = add(o, mat_vec(&r, body.com));
            v += m * gravity * g[2];
            t0 += 0.5 * m * w * w * (g[0] * g[0] + g[1] * g[1]);
            // ½ ẑᵀ (R I Rᵀ) ẑ Ω² = ½ Ω² (Rᵀẑ)ᵀ I (Rᵀẑ).
            let e = [r[2][0], r[2][1], r[2][2]];
            let t = body.inertia;
            let it = [[t[0], t[3], t[4]], [t[3], t[1], t[5]], [t[4], t[5], t[2]]];
            let ie = mat_vec(&it, e);
            t0 += 0.5 * w * w * (e[0] * ie[0] + e[1] * ie[1] + e[2] * ie[2]);
        }
        let mut k = 0;
        for (i, j) in self.joints.iter().enumerate() {
            if j.kind == Kind::Fixed {
                continue;
            }
            if let Some(qp) = j.load {
                v -= b[qp] * q[k];
            }
            if let Some((kp, free)) = j.spring {
                let stiff = b[kp];
                match j.kind {
                    Kind::Revolute => v += 0.5 * stiff * (q[k] - free).powi(2),
                    _ => {
                        let mut at = j.at;
                        if j.scaled {
                            at[0] *= b[0];
                        }
                        // On the parent at the joint's offset (the hub's frame is
                        // the world's while it is at rest), to the child's origin.
                        let pa = self.point(q, b, j.parent, at);
                        let pb = poses[i].1;
                        let len = ((0..3).map(|c| (pa[c] - pb[c]).powi(2)).sum::<f64>()).sqrt();
                        v += 0.5 * stiff * if free == 0.0 { len * len } else { (len - free).powi(2) };
                    }
                }
            }
            k += 1;
        }
        // Downward point forces: V = −F·r = T r_z.
        for &(bi, p, tp) in &self.thrusts {
            let r = self.point(q, b, Some(bi), p);
            v += b[tp] * r[2];
        }
        // The rotor: its centre on its axis, ω = Ω ẑ + s â, its inertia
        // A 1 + (C − A) â âᵀ in the world.
        if let Some(ro) = &self.rotor {
            let (rp, op) = match ro.parent {
                None => ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]),
                Some(pi) => poses[pi],
            };
            let o = add(op, mat_vec(&rp, ro.at));
            let ah = mat_vec(&rp, unit(ro.axis));
            let com = add(o, [ro.along * ah[0], ro.along * ah[1], ro.along * ah[2]]);
            let (m, s) = (b[ro.mass_param], b[ro.rate_param]);
            v += m * gravity * com[2];
            t0 += 0.5 * m * w * w * (com[0] * com[0] + com[1] * com[1]);
            let om = [s * ah[0], s * ah[1], w + s * ah[2]];
            let om2 = om[0] * om[0] + om[1] * om[1] + om[2] * om[2];
            let along = om[0] * ah[0] + om[1] * ah[1] + om[2] * ah[2];
            t0 += 0.5 * (ro.a * om2 + (ro.c - ro.a) * along * along);
        }
        v - t0
    }

    /// The kinetic energy with the free coordinates moving at `qd` and the
    /// hub turning at `w` about z (the rotor at its rate relative to its
    /// parent): from the mechanism's own poses, their rates by
    /// Richardson-extrapolated central differences along `qd`. In the hub's
    /// frame at t = 0 a point's world velocity is ṗ + w ẑ × p and a body's
    /// angular velocity w ẑ + vee(Ṙ Rᵀ).
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64], b: &[f64], w: f64) -> f64 {
        type Pose = ([[f64; 3]; 3], [f64; 3]);
        let at = |t: f64| -> Vec<Pose> {
            let qs: Vec<f64> = q.iter().zip(qd).map(|(a, d)| a + t * d).collect();
            self.poses(&qs, b)
        };
        let diff = |h: f64| -> Vec<Pose> {
            let (p, m) = (at(h), at(-h));
            p.iter()
                .zip(&m)
                .map(|(a, c)| {
                    (
                        std::array::from_fn(|i| std::array::from_fn(|j| (a.0[i][j] - c.0[i][j]) / (2.0 * h))),
                        std::array::from_fn(|i| (a.1[i] - c.1[i]) / (2.0 * h)),
                    )
                })
                .collect()
        };
        let (d1, d2) = (diff(1e-3), diff(5e-4));
        let rates: Vec<Pose> = d1
            .iter()
            .zip(&d2)
            .map(|(a, c)| {
                (
                    std::array::from_fn(|i| std::array::from_fn(|j| (4.0 * c.0[i][j] - a.0[i][j]) / 3.0)),
                    std::array::from_fn(|i| (4.0 * c.1[i] - a.1[i]) / 3.0),
                )
            })
            .collect();
        let poses = self.poses(q, b);
        let spin = |p: [f64; 3]| [-w * p[1], w * p[0], 0.0];
        // ω = w ẑ + vee(Ṙ Rᵀ).
        let omega_of = |r: &[[f64; 3]; 3], rd: &[[f64; 3]; 3]| {
            let s: [[f64; 3]; 3] =
                std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| rd[i][k] * r[j][k]).sum()));
            [0.5 * (s[2][1] - s[1][2]), 0.5 * (s[0][2] - s[2][0]), w + 0.5 * (s[1][0] - s[0][1])]
        };
        let dot = |a: [f64; 3], c: [f64; 3]| a[0] * c[0] + a[1] * c[1] + a[2] * c[2];
        let mut t = 0.5 * w * w * self.hub_inertia[2];
        for (i, body) in self.bodies.iter().enumerate() {
            let ((r, o), (rd, od)) = (poses[i], rates[i]);
            let m = b[body.mass_param];
            let g = add(o, mat_vec(&r, body.com));
            let v = add(add(od, mat_vec(&rd, body.com)), spin(g));
            let om = omega_of(&r, &rd);
            // ½ ωᵀ R I Rᵀ ω = ½ (Rᵀω)ᵀ I (Rᵀω).
            let wb: [f64; 3] = std::array::from_fn(|k| (0..3).map(|l| r[l][k] * om[l]).sum());
            let tt = body.inertia;
            let it = [[tt[0], tt[3], tt[4]], [tt[3], tt[1], tt[5]], [tt[4], tt[5], tt[2]]];
            t += 0.5 * m * dot(v, v) + 0.5 * dot(wb, mat_vec(&it, wb));
        }
        if let Some(ro) = &self.rotor {
            let ident = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            let ((rp, op), (rpd, opd)) = match ro.parent {
                None => ((ident, [0.0; 3]), ([[0.0; 3]; 3], [0.0; 3])),
                Some(pi) => (poses[pi], rates[pi]),
            };
            let ah = mat_vec(&rp, unit(ro.axis));
            let ahd = mat_vec(&rpd, unit(ro.axis));
            let com = add(add(op, mat_vec(&rp, ro.at)), [ro.along * ah[0], ro.along * ah[1], ro.along * ah[2]]);
            let comd = add(add(opd, mat_vec(&rpd, ro.at)), [ro.along * ahd[0], ro.along * ahd[1], ro.along * ahd[2]]);
            let v = add(comd, spin(com));
            let (m, s) = (b[ro.mass_param], b[ro.rate_param]);
            let base = omega_of(&rp, &rpd);
            let om = [base[0] + s * ah[0], base[1] + s * ah[1], base[2] + s * ah[2]];
            let along = dot(om, ah);
            t += 0.5 * m * dot(v, v) + 0.5 * (ro.a * dot(om, om) + (ro.c - ro.a) * along * along);
        }
        t
    }

    /// The mass matrix M and the gyroscopic matrix G (NQ × NQ, row-major)
    /// from [`Mechanism::kinetic_energy`], which is quadratic in q̇:
    /// M_ij and g_i by polarization, G_ij = ∂g_i/∂q_j − ∂g_j/∂q_i by
    /// Richardson differences in q.
    pub fn kinetic_reference(&self, q: &[f64], b: &[f64], w: f64) -> (Vec<f64>, Vec<f64>) {
        let n = q.len();
        let e = |i: usize, s: f64| -> Vec<f64> { (0..n).map(|k| if k == i { s } else { 0.0 }).collect() };
        let t = |qq: &[f64], qd: &[f64]| self.kinetic_energy(qq, qd, b, w);
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let pp: Vec<f64> = e(i, 1.0).iter().zip(e(j, 1.0)).map(|(a, c)| a + c).collect();
                let pm: Vec<f64> = e(i, 1.0).iter().zip(e(j, -1.0)).map(|(a, c)| a + c).collect();
                let neg = |v: &[f64]| v.iter().map(|x| -x).collect::<Vec<f64>>();
                m[i * n + j] = (t(q, &pp) - t(q, &pm) - t(q, &neg(&pm)) + t(q, &neg(&pp))) / 4.0;
            }
        }
        let g_at =
            |qq: &[f64]| -> Vec<f64> { (0..n).map(|i| (t(qq, &e(i, 1.0)) - t(qq, &e(i, -1.0))) / 2.0).collect() };
        // dg[i][j] = ∂g_i/∂q_j.
        let mut dg = vec![vec![0.0; n]; n];
        for j in 0..n {
            let shifted = |h: f64| -> Vec<f64> {
                let (mut a, mut c) = (q.to_vec(), q.to_vec());
                a[j] += h;
                c[j] -= h;
                g_at(&a).iter().zip(g_at(&c)).map(|(x, y)| (x - y) / (2.0 * h)).collect()
            };
            let (d1, d2) = (shifted(1e-3), shifted(5e-4));
            for i in 0..n {
                dg[i][j] = (4.0 * d2[i] - d1[i]) / 3.0;
            }
        }
        let gyro = (0..n * n).map(|k| dg[k / n][k % n] - dg[k % n][k / n]).collect();
        (m, gyro)
    }

    /// The constraint values (|r_A − r_B|² − ℓ²)/(2ℓ).
    pub fn phi(&self, q: &[f64], b: &[f64]) -> Vec<f64> {
        self.links
            .iter()
            .map(|l| {
                let pa = self.point(q, b, l.a.0, l.a.1);
                let pb = self.point(q, b, l.b.0, l.b.1);
                let d2: f64 = (0..3).map(|c| (pa[c] - pb[c]).powi(2)).sum();
                (d2 - l.length * l.length) / (2.0 * l.length)
            })
            .collect()
    }

    /// Distance of `q` from the nearest configuration where V_eff is not
    /// differentiable: a prismatic joint's spring of non-zero free length
    /// runs along the joint, so its length |d| has a kink at d = 0
    /// (infinity if there is no such spring). Finite differences must not
    /// straddle it.
    pub fn kink_distance(&self, q: &[f64]) -> f64 {
        let mut nearest = f64::INFINITY;
        for (k, j) in self.joints.iter().filter(|j| j.kind != Kind::Fixed).enumerate() {
            if let (Kind::Prismatic, Some((_, free))) = (j.kind, j.spring) {
                if free != 0.0 {
                    nearest = nearest.min(q[k].abs());
                }
            }
        }
        nearest
    }

    /// The initial guess of the free coordinates.
    pub fn q0(&self) -> Vec<f64> {
        self.joints.iter().filter(|j| j.kind != Kind::Fixed).map(|j| j.initial).collect()
    }

    /// Nominal parameters in file order (g excluded: it comes last in the file).
    pub fn nominal(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.1).collect()
    }
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// Rotation by `t` about the unit axis `a` (Rodrigues).
fn rotation(a: [f64; 3], t: f64) -> [[f64; 3]; 3] {
    let (s, c) = t.sin_cos();
    let k = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
    std::array::from_fn(|i| {
        std::array::from_fn(|j| (if i == j { c } else { 0.0 }) + s * k[i][j] + (1.0 - c) * a[i] * a[j])
    })
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(s: f64, a: [f64; 3]) -> [f64; 3] {
    [s * a[0], s * a[1], s * a[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn mat_t_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2])
}

impl Mechanism {
    /// The model file with outputs of every kind: each body's centre of
    /// mass (world x, y, z, running radius, speed, acceleration) and the
    /// six reaction components at each joint, in the order of
    /// [`Mechanism::reference_outputs`].
    pub fn yaml_with_outputs(&self) -> String {
        let mut y = self.yaml.clone();
        y.push_str("outputs:\n");
        for i in 0..self.bodies.len() {
            for (name, f) in [("x", "x"), ("y", "y"), ("z", "z"), ("r", "radius"), ("v", "speed"), ("a", "accel")] {
                let arg = if f == "radius" { format!("b{i}, spin") } else { format!("b{i}") };
                y.push_str(&format!("  {name}_b{i}: {{ value: \"{f}({arg})\" }}\n"));
            }
        }
        for i in 0..self.joints.len() {
            for f in ["fx", "fy", "fz", "mx", "my", "mz"] {
                y.push_str(&format!("  {f}_j{i}: {{ value: \"{f}(j{i})\" }}\n"));
            }
        }
        // Components of the steady velocity and acceleration, the distance
        // between neighbouring bodies, the springs between points, the
        // links' multipliers by name, and a formula of several of them.
        for i in 0..self.bodies.len() {
            for f in ["vx", "vy", "vz", "ax", "ay", "az"] {
                y.push_str(&format!("  {f}_b{i}: \"{f}(b{i})\"\n"));
            }
            if i + 1 < self.bodies.len() {
                y.push_str(&format!("  d_b{i}: \"distance(b{i}, b{})\"\n", i + 1));
            }
        }
        for (i, j) in self.joints.iter().enumerate() {
            if j.kind == Kind::Prismatic && j.spring.is_some() {
                y.push_str(&format!("  len_sp{i}: \"length(sp{i})\"\n  f_sp{i}: \"force(sp{i})\"\n"));
            }
        }
        for k in 0..self.links.len() {
            y.push_str(&format!("  lam_c{k}: \"c{k}\"\n"));
        }
        y.push_str("  mix: \"2*x_b0 - L*fz_j0 + omega*v_b0\"\n");
        y
    }

    /// The outputs of [`Mechanism::yaml_with_outputs`] computed
    /// independently at z = [q; λ], parameters `b` (file order, g last) and
    /// spin rate `w`: positions from the mechanism's own poses, the steady
    /// velocity Ω ẑ × r and acceleration −Ω² (x, y, 0), and each joint's
    /// reaction by Newton–Euler on the subtree below it: the force the
    /// parent exerts through the joint is Σ m a_G − Σ F_ext (gravity, point
    /// forces, springs between points and the link forces −λ d/ℓ that reach
    /// the subtree from outside), the moment about the
    /// joint origin Σ (r_G − o) × m a_G + Σ dH_G/dt − Σ (r_P − o) × F_P, with
    /// dH/dt = ω × I ω for a body turning with the hub and, for the rotor,
    /// A s â' + (C − A)(ω·â) â' with â' = Ω ẑ × â; both along the child's axes.
    pub fn reference_outputs(&self, z: &[f64], b: &[f64], w: f64) -> Vec<f64> {
        let nq = self.nq();
        let (q, lambda) = (&z[..nq], &z[nq..]);
        let gravity = b.get(self.params.len()).copied().unwrap_or(self.gravity);
        let poses = self.poses(q, b);
        let ez = [0.0, 0.0, 1.0];
        let com: Vec<[f64; 3]> =
            (0..self.bodies.len()).map(|i| self.point(q, b, Some(i), self.bodies[i].com)).collect();
        let accel = |r: [f64; 3]| [-w * w * r[0], -w * w * r[1], 0.0];
        let mut out = Vec::new();
        for g in &com {
            let radius = g[0].hypot(g[1]);
            out.extend([g[0], g[1], g[2], radius, w.abs() * radius, w * w * radius]);
        }
        // The rotor's centre, axis and angular-momentum rate, if it has one.
        let rotor = self.rotor.as_ref().map(|ro| {
            let (rp, op) = match ro.parent {
                None => ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]),
                Some(p) => poses[p],
            };
            let o = add(op, mat_vec(&rp, ro.at));
            let ah = mat_vec(&rp, unit(ro.axis));
            let c = add(o, scale(ro.along, ah));
            let s = b[ro.rate_param];
            let om = add(scale(w, ez), scale(s, ah));
            let ad = scale(w, cross(ez, ah));
            let hdot = add(scale(ro.a * s, ad), scale((ro.c - ro.a) * dot(om, ah), ad));
            (ro.parent, b[ro.mass_param], c, hdot)
        });
        for (ji, _) in self.joints.iter().enumerate() {
            // The subtree below joint ji (joint i carries body i; parents
            // come first).
            let mut inside = vec![false; self.bodies.len()];
            inside[ji] = true;
            for (k, jk) in self.joints.iter().enumerate() {
                if let Some(p) = jk.parent {
                    if inside[p] {
                        inside[k] = true;
                    }
                }
            }
            let (rot, o) = poses[ji];
            let (mut f, mut m) = ([0.0; 3], [0.0; 3]);
            // Inertia minus gravity, body by body.
            let add_mass = |mass: f64, g: [f64; 3], hdot: [f64; 3], f: &mut [f64; 3], m: &mut [f64; 3]| {
                let need = sub(scale(mass, accel(g)), [0.0, 0.0, -mass * gravity]);
                *f = add(*f, need);
                *m = add(add(*m, cross(sub(g, o), need)), hdot);
            };
            for (bi, body) in self.bodies.iter().enumerate().filter(|(bi, _)| inside[*bi]) {
                let (r, _) = poses[bi];
                let t = body.inertia;
                let it = [[t[0], t[3], t[4]], [t[3], t[1], t[5]], [t[4], t[5], t[2]]];
                let om = scale(w, ez);
                let iw = mat_vec(&r, mat_vec(&it, mat_t_vec(&r, om)));
                add_mass(b[body.mass_param], com[bi], cross(om, iw), &mut f, &mut m);
            }
            if let Some((Some(p), mass, c, hdot)) = rotor {
                if inside[p] {
                    add_mass(mass, c, hdot, &mut f, &mut m);
                }
            }
            // External point forces: subtract them.
            let external = |at: [f64; 3], force: [f64; 3], f: &mut [f64; 3], m: &mut [f64; 3]| {
                *f = sub(*f, force);
                *m = sub(*m, cross(sub(at, o), force));
            };
            for &(bi, p, tp) in self.thrusts.iter().filter(|t| inside[t.0]) {
                external(self.point(q, b, Some(bi), p), [0.0, 0.0, -b[tp]], &mut f, &mut m);
            }
            // Springs between points (a prismatic joint's, from its origin
            // on the parent to the child's origin) are elements of their
            // own, not part of the joint: one that leaves the subtree acts
            // on it from outside. (A torsion spring or a load declared on
            // a joint is part of what that joint transmits.)
            for (k, jk) in self.joints.iter().enumerate() {
                let Some((kp, free)) = jk.spring.filter(|_| jk.kind == Kind::Prismatic) else { continue };
                if jk.parent.is_some_and(|p| inside[p]) || !inside[k] {
                    continue;
                }
                let mut at = jk.at;
                if jk.scaled {
                    at[0] *= b[0];
                }
                let pa = self.point(q, b, jk.parent, at);
                let pb = poses[k].1;
                let d = sub(pb, pa);
                let len = dot(d, d).sqrt();
                let pull = if free == 0.0 { b[kp] } else { b[kp] * (len - free) / len };
                external(pb, scale(-pull, d), &mut f, &mut m);
            }
            for (k, l) in self.links.iter().enumerate() {
                let (ia, ib) = (l.a.0.is_some_and(|x| inside[x]), l.b.0.is_some_and(|x| inside[x]));
                if ia == ib {
                    continue;
                }
                let (pa, pb) = (self.point(q, b, l.a.0, l.a.1), self.point(q, b, l.b.0, l.b.1));
                let d = scale(lambda[k] / l.length, sub(pa, pb));
                if ia {
                    external(pa, scale(-1.0, d), &mut f, &mut m);
                } else {
                    external(pb, d, &mut f, &mut m);
                }
            }
            let (fc, mc) = (mat_t_vec(&rot, f), mat_t_vec(&rot, m));
            out.extend(fc);
            out.extend(mc);
        }
        let n = self.bodies.len();
        for (i, g) in com.iter().enumerate() {
            out.extend([-w * g[1], w * g[0], 0.0]);
            out.extend(accel(*g));
            if i + 1 < n {
                out.push(dot(sub(*g, com[i + 1]), sub(*g, com[i + 1])).sqrt());
            }
        }
        for (i, j) in self.joints.iter().enumerate() {
            let Some((kp, free)) = j.spring.filter(|_| j.kind == Kind::Prismatic) else { continue };
            let mut at = j.at;
            if j.scaled {
                at[0] *= b[0];
            }
            let d = sub(poses[i].1, self.point(q, b, j.parent, at));
            let len = dot(d, d).sqrt();
            out.extend([len, b[kp] * (len - free)]);
        }
        out.extend(lambda.iter().copied());
        // mix = 2 x_b0 − L fz_j0 + Ω v_b0 (fz_j0 is the third reaction entry).
        let fz0 = out[6 * n + 2];
        out.push(2.0 * com[0][0] - b[0] * fz0 + w * w.abs() * com[0][0].hypot(com[0][1]));
        out
    }
}
