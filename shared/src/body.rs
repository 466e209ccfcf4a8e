//! The planar bodies of Hopper, Walker2d and HalfCheetah: their links, joints and capsules as
//! the Gymnasium v5 MuJoCo models define them, and the forward kinematics from a row of qpos
//! to the (x, z) points of every link, joint and capsule, so that a state can be drawn.
//!
//! The geometry is written here once, from the XML assets
//! (`gymnasium/envs/mujoco/assets/{hopper,walker2d,half_cheetah}.xml`, Gymnasium 1.4.0):
//! every body's position in its parent, every joint's anchor and axis, every capsule's centre,
//! orientation, half length and radius, in the numbers of the file. The kinematics is
//! MuJoCo's (`mj_kinematics`) reduced to the x-z plane, where these bodies move:
//!
//! - a body's frame is its parent's, moved by the body's `pos` (no body of the three has a
//!   `quat` of its own);
//! - then each of its joints in the order of the file: a slide moves the frame along its axis
//!   by qpos − ref; a hinge turns it about its anchor by axis·(qpos − ref), the anchor staying
//!   where it is;
//! - a rotation by φ about y maps (x, z) to (x cos φ + z sin φ, −x sin φ + z cos φ)
//!   (R_y(φ) = [[c, 0, s], [0, 1, 0], [−s, 0, c]]); a capsule lies along its own z axis,
//!   which an `axisangle="0 1 0 θ"` (or a `quat` about y) turns to (sin θ, cos θ).
//!
//! `tests/fixtures/body-mujoco.json` holds what MuJoCo itself computes for 8 states of each
//! system (the initial pose, rows of the D4RL-like test files, a fall and two synthetic
//! poses past the data's range; made by `lab/datagen/body_fixture.py`), and the tests below
//! reproduce every body frame, joint anchor and capsule end to 1e-5.
//!
//! A [`Pose`] is filled in place ([`BodyModel::pose_into`]), so a caller drawing a state per
//! frame allocates nothing after its first.

use crate::envs::EnvKind;

/// A point or vector in the x-z plane (metres): x forward, z up.
pub type Xz = [f64; 2];

/// How a joint moves its body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// A slide along the body frame's x axis (`axis="1 0 0"`).
    SlideX,
    /// A slide along the body frame's z axis (`axis="0 0 1"`).
    SlideZ,
    /// A hinge about y, `axis="0 ±1 0"`: the sign (+1 or −1) turns qpos into an angle about +y.
    Hinge { axis: f64 },
}

/// One joint: which qpos entry drives it, how, about which point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    pub name: &'static str,
    /// Its entry of qpos (the joints of these bodies take one each, in the file's order).
    pub qpos: usize,
    pub kind: JointKind,
    /// The joint's `pos` in its body's frame (a hinge turns about it).
    pub anchor: Xz,
    /// The joint's `ref`: the qpos at which the body is where the file puts it.
    pub reference: f64,
}

/// One capsule: a segment of the given radius, in its body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    pub name: &'static str,
    /// The geom's `pos` (its centre).
    pub center: Xz,
    /// The angle about y that turns the capsule's z axis from the body's z axis (0 for a
    /// capsule without `quat` or `axisangle`).
    pub angle: f64,
    /// The half length (`size`'s second number): the ends are `center ∓ half · axis`.
    pub half: f64,
    pub radius: f64,
    /// A foot: where the body meets the ground (drawn with its contact).
    pub foot: bool,
}

impl Capsule {
    /// The capsule's axis in its body's frame, (sin angle, cos angle).
    pub fn axis(&self) -> Xz {
        [self.angle.sin(), self.angle.cos()]
    }

    /// Its two ends in its body's frame: centre − half · axis, centre + half · axis.
    pub fn ends(&self) -> [Xz; 2] {
        let [ax, az] = self.axis();
        let [cx, cz] = self.center;
        [
            [cx - self.half * ax, cz - self.half * az],
            [cx + self.half * ax, cz + self.half * az],
        ]
    }
}

/// One link (a MuJoCo body): its parent, its place in the parent's frame, its joints, its
/// capsules.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    pub name: &'static str,
    /// Index of the parent in [`BodyModel::links`] (None: the world). Parents come first.
    pub parent: Option<usize>,
    /// The body's `pos` in its parent's frame.
    pub pos: Xz,
    pub joints: &'static [Joint],
    pub capsules: &'static [Capsule],
}

/// One system's body: its links, parents first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyModel {
    pub env: EnvKind,
    /// The asset it is written from.
    pub asset: &'static str,
    pub links: &'static [Link],
    /// Height of the standing body's top above the ground, about (the torso's top, the
    /// cheetah's head), for a view to fit it.
    pub height: f64,
}

/// A link's frame in the world: its origin and its angle about y.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Frame {
    pub origin: Xz,
    pub angle: f64,
}

impl Frame {
    /// `p` (in this frame) in the world.
    pub fn apply(&self, p: Xz) -> Xz {
        let [x, z] = rotate(self.angle, p);
        [self.origin[0] + x, self.origin[1] + z]
    }
}

/// A capsule in the world: its two ends and its radius.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Segment {
    pub a: Xz,
    pub b: Xz,
    pub radius: f64,
    /// A foot ([`Capsule::foot`]).
    pub foot: bool,
}

impl Segment {
    /// The capsule's lowest point above the ground: the lower end's z minus the radius
    /// (below 0 where it sinks into the floor, as MuJoCo's soft contacts let it).
    pub fn clearance(&self) -> f64 {
        self.a[1].min(self.b[1]) - self.radius
    }

    /// Where the capsule touches the ground, if its lowest point is within `within` of it:
    /// the lower end's x on the ground (z = 0).
    pub fn contact(&self, within: f64) -> Option<Xz> {
        (self.clearance() <= within).then(|| {
            let low = if self.a[1] <= self.b[1] { self.a } else { self.b };
            [low[0], 0.0]
        })
    }
}

/// A drawn state: every link's frame, every hinge's anchor, every capsule, in the order of
/// the model ([`BodyModel::links`], their joints and capsules).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pose {
    pub frames: Vec<Frame>,
    /// The hinges' anchors (slides have none worth drawing), in the model's joint order.
    pub hinges: Vec<Xz>,
    pub segments: Vec<Segment>,
}

impl Pose {
    /// The root's x (the torso's origin): what a camera follows.
    pub fn root_x(&self) -> f64 {
        self.frames.first().map_or(0.0, |f| f.origin[0])
    }

    /// The feet's points on the ground, for those within `within` of it.
    pub fn contacts(&self, within: f64) -> impl Iterator<Item = Xz> + '_ {
        self.segments
            .iter()
            .filter(|s| s.foot)
            .filter_map(move |s| s.contact(within))
    }

    /// The smallest and largest x and z over every capsule's ends, widened by its radius.
    pub fn bounds(&self) -> (Xz, Xz) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for s in &self.segments {
            for p in [s.a, s.b] {
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k] - s.radius);
                    hi[k] = hi[k].max(p[k] + s.radius);
                }
            }
        }
        (lo, hi)
    }
}

/// p turned by φ about y: (x cos φ + z sin φ, −x sin φ + z cos φ).
pub fn rotate(phi: f64, [x, z]: Xz) -> Xz {
    let (s, c) = phi.sin_cos();
    [x * c + z * s, -x * s + z * c]
}

impl BodyModel {
    /// The body of `env`.
    pub fn of(env: EnvKind) -> &'static BodyModel {
        match env {
            EnvKind::Hopper => &HOPPER,
            EnvKind::Walker2d => &WALKER2D,
            EnvKind::HalfCheetah => &HALF_CHEETAH,
        }
    }

    /// How many qpos entries the joints read (the system's nq).
    pub fn nq(&self) -> usize {
        self.links
            .iter()
            .flat_map(|l| l.joints)
            .map(|j| j.qpos + 1)
            .max()
            .unwrap_or(0)
    }

    /// The pose at `qpos` (one row of nq positions, f32 as episodes hold them or f64), in
    /// `out`, whose buffers are reused: no allocation once `out` has held a pose of this
    /// body. A row shorter than nq reads its missing entries as 0.
    pub fn pose_into<Q: Copy + Into<f64>>(&self, qpos: &[Q], out: &mut Pose) {
        out.frames.clear();
        out.hinges.clear();
        out.segments.clear();
        let q = |i: usize| qpos.get(i).map_or(0.0, |&v| v.into());
        for link in self.links {
            let parent = link.parent.map_or(Frame::default(), |p| out.frames[p]);
            let mut f = Frame {
                origin: parent.apply(link.pos),
                angle: parent.angle,
            };
            for j in link.joints {
                let d = q(j.qpos) - j.reference;
                match j.kind {
                    JointKind::SlideX | JointKind::SlideZ => {
                        let axis = if j.kind == JointKind::SlideX {
                            [d, 0.0]
                        } else {
                            [0.0, d]
                        };
                        let [dx, dz] = rotate(f.angle, axis);
                        f.origin = [f.origin[0] + dx, f.origin[1] + dz];
                    }
                    JointKind::Hinge { axis } => {
                        let anchor = f.apply(j.anchor);
                        f.angle += axis * d;
                        let [ax, az] = rotate(f.angle, j.anchor);
                        f.origin = [anchor[0] - ax, anchor[1] - az];
                        out.hinges.push(anchor);
                    }
                }
            }
            out.frames.push(f);
            for c in link.capsules {
                let [a, b] = c.ends();
                out.segments.push(Segment {
                    a: f.apply(a),
                    b: f.apply(b),
                    radius: c.radius,
                    foot: c.foot,
                });
            }
        }
    }

    /// The pose at `qpos` in a new [`Pose`].
    pub fn pose<Q: Copy + Into<f64>>(&self, qpos: &[Q]) -> Pose {
        let mut p = Pose::default();
        self.pose_into(qpos, &mut p);
        p
    }
}

/// rootx, rootz, rooty: the planar root of all three bodies (joint `pos` is where a hinge
/// turns; a slide's anchor does not move anything, so it is left at 0).
const fn root(rootz_ref: f64) -> [Joint; 3] {
    [
        Joint {
            name: "rootx",
            qpos: 0,
            kind: JointKind::SlideX,
            anchor: [0.0, 0.0],
            reference: 0.0,
        },
        Joint {
            name: "rootz",
            qpos: 1,
            kind: JointKind::SlideZ,
            anchor: [0.0, 0.0],
            reference: rootz_ref,
        },
        Joint {
            name: "rooty",
            qpos: 2,
            kind: JointKind::Hinge { axis: 1.0 },
            anchor: [0.0, 0.0],
            reference: 0.0,
        },
    ]
}

const fn hinge(name: &'static str, qpos: usize, axis: f64, anchor: Xz) -> Joint {
    Joint {
        name,
        qpos,
        kind: JointKind::Hinge { axis },
        anchor,
        reference: 0.0,
    }
}

const fn capsule(name: &'static str, center: Xz, angle: f64, half: f64, radius: f64) -> Capsule {
    Capsule {
        name,
        center,
        angle,
        half,
        radius,
        foot: false,
    }
}

const fn foot(name: &'static str, center: Xz, angle: f64, half: f64, radius: f64) -> Capsule {
    Capsule {
        foot: true,
        ..capsule(name, center, angle, half, radius)
    }
}

/// `quat="0.70710678118654757 0 -0.70710678118654746 0"`: −90° about y, the capsule along −x.
const QUAT_FOOT: f64 = -std::f64::consts::FRAC_PI_2;

// hopper.xml (the XML's 0.19999999999999996, 0.22500000000000009, 0.70000000000000007 are
// 0.2, 0.225 and 0.7 to 1e-16; `rootz` has ref="1.25" at a torso placed at z = 1.25, so
// the torso's z is qpos[1] itself)
const HOPPER_ROOT: [Joint; 3] = root(1.25);
const HOPPER_LINKS: [Link; 4] = [
    Link {
        name: "torso",
        parent: None,
        pos: [0.0, 1.25],
        joints: &HOPPER_ROOT,
        capsules: &[capsule("torso_geom", [0.0, 0.0], 0.0, 0.2, 0.05)],
    },
    Link {
        name: "thigh",
        parent: Some(0),
        pos: [0.0, -0.2],
        joints: &[hinge("thigh_joint", 3, -1.0, [0.0, 0.0])],
        capsules: &[capsule("thigh_geom", [0.0, -0.225], 0.0, 0.225, 0.05)],
    },
    Link {
        name: "leg",
        parent: Some(1),
        pos: [0.0, -0.7],
        joints: &[hinge("leg_joint", 4, -1.0, [0.0, 0.25])],
        capsules: &[capsule("leg_geom", [0.0, 0.0], 0.0, 0.25, 0.04)],
    },
    Link {
        name: "foot",
        parent: Some(2),
        pos: [0.13, -0.35],
        joints: &[hinge("foot_joint", 5, -1.0, [-0.13, 0.1])],
        capsules: &[foot("foot_geom", [-0.065, 0.1], QUAT_FOOT, 0.195, 0.06)],
    },
];
/// Hopper-v5 (`hopper.xml`).
pub const HOPPER: BodyModel = BodyModel {
    env: EnvKind::Hopper,
    asset: "gymnasium/envs/mujoco/assets/hopper.xml",
    links: &HOPPER_LINKS,
    height: 1.5,
};

// walker2d.xml: Hopper's torso and leg with a foot of 0.2 m, and a left leg that copies the
// right one (qpos 6–8)
const WALKER2D_ROOT: [Joint; 3] = root(1.25);
const WALKER2D_LINKS: [Link; 7] = [
    Link {
        name: "torso",
        parent: None,
        pos: [0.0, 1.25],
        joints: &WALKER2D_ROOT,
        capsules: &[capsule("torso_geom", [0.0, 0.0], 0.0, 0.2, 0.05)],
    },
    Link {
        name: "thigh",
        parent: Some(0),
        pos: [0.0, -0.2],
        joints: &[hinge("thigh_joint", 3, -1.0, [0.0, 0.0])],
        capsules: &[capsule("thigh_geom", [0.0, -0.225], 0.0, 0.225, 0.05)],
    },
    Link {
        name: "leg",
        parent: Some(1),
        pos: [0.0, -0.7],
        joints: &[hinge("leg_joint", 4, -1.0, [0.0, 0.25])],
        capsules: &[capsule("leg_geom", [0.0, 0.0], 0.0, 0.25, 0.04)],
    },
    Link {
        name: "foot",
        parent: Some(2),
        pos: [0.2, -0.35],
        joints: &[hinge("foot_joint", 5, -1.0, [-0.2, 0.1])],
        capsules: &[foot("foot_geom", [-0.1, 0.1], QUAT_FOOT, 0.1, 0.06)],
    },
    Link {
        name: "thigh_left",
        parent: Some(0),
        pos: [0.0, -0.2],
        joints: &[hinge("thigh_left_joint", 6, -1.0, [0.0, 0.0])],
        capsules: &[capsule("thigh_left_geom", [0.0, -0.225], 0.0, 0.225, 0.05)],
    },
    Link {
        name: "leg_left",
        parent: Some(4),
        pos: [0.0, -0.7],
        joints: &[hinge("leg_left_joint", 7, -1.0, [0.0, 0.25])],
        capsules: &[capsule("leg_left_geom", [0.0, 0.0], 0.0, 0.25, 0.04)],
    },
    Link {
        name: "foot_left",
        parent: Some(5),
        pos: [0.2, -0.35],
        joints: &[hinge("foot_left_joint", 8, -1.0, [-0.2, 0.1])],
        capsules: &[foot("foot_left_geom", [-0.1, 0.1], QUAT_FOOT, 0.1, 0.06)],
    },
];
/// Walker2d-v5 (`walker2d.xml`).
pub const WALKER2D: BodyModel = BodyModel {
    env: EnvKind::Walker2d,
    asset: "gymnasium/envs/mujoco/assets/walker2d.xml",
    links: &WALKER2D_LINKS,
    height: 1.5,
};

// half_cheetah.xml (angles in radians; every hinge's axis is +y and sits at its body's
// origin; `rootz` has no ref, so the torso's z is 0.7 + qpos[1]). The torso is
// fromto="-.5 0 0 .5 0 0": a capsule of half length 0.5 along x about the origin.
const HALF_CHEETAH_ROOT: [Joint; 3] = root(0.0);
const HALF_CHEETAH_LINKS: [Link; 7] = [
    Link {
        name: "torso",
        parent: None,
        pos: [0.0, 0.7],
        joints: &HALF_CHEETAH_ROOT,
        capsules: &[
            capsule("torso", [0.0, 0.0], std::f64::consts::FRAC_PI_2, 0.5, 0.046),
            capsule("head", [0.6, 0.1], 0.87, 0.15, 0.046),
        ],
    },
    Link {
        name: "bthigh",
        parent: Some(0),
        pos: [-0.5, 0.0],
        joints: &[hinge("bthigh", 3, 1.0, [0.0, 0.0])],
        capsules: &[capsule("bthigh", [0.1, -0.13], -3.8, 0.145, 0.046)],
    },
    Link {
        name: "bshin",
        parent: Some(1),
        pos: [0.16, -0.25],
        joints: &[hinge("bshin", 4, 1.0, [0.0, 0.0])],
        capsules: &[capsule("bshin", [-0.14, -0.07], -2.03, 0.15, 0.046)],
    },
    Link {
        name: "bfoot",
        parent: Some(2),
        pos: [-0.28, -0.14],
        joints: &[hinge("bfoot", 5, 1.0, [0.0, 0.0])],
        capsules: &[foot("bfoot", [0.03, -0.097], -0.27, 0.094, 0.046)],
    },
    Link {
        name: "fthigh",
        parent: Some(0),
        pos: [0.5, 0.0],
        joints: &[hinge("fthigh", 6, 1.0, [0.0, 0.0])],
        capsules: &[capsule("fthigh", [-0.07, -0.12], 0.52, 0.133, 0.046)],
    },
    Link {
        name: "fshin",
        parent: Some(4),
        pos: [-0.14, -0.24],
        joints: &[hinge("fshin", 7, 1.0, [0.0, 0.0])],
        capsules: &[capsule("fshin", [0.065, -0.09], -0.6, 0.106, 0.046)],
    },
    Link {
        name: "ffoot",
        parent: Some(5),
        pos: [0.13, -0.18],
        joints: &[hinge("ffoot", 8, 1.0, [0.0, 0.0])],
        capsules: &[foot("ffoot", [0.045, -0.07], -0.6, 0.07, 0.046)],
    },
];
/// HalfCheetah-v5 (`half_cheetah.xml`).
pub const HALF_CHEETAH: BodyModel = BodyModel {
    env: EnvKind::HalfCheetah,
    asset: "gymnasium/envs/mujoco/assets/half_cheetah.xml",
    links: &HALF_CHEETAH_LINKS,
    height: 1.0,
};

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    /// What MuJoCo computed (`lab/datagen/body_fixture.py`).
    const FIXTURE: &str = include_str!("../../tests/fixtures/body-mujoco.json");
    const TOL: f64 = 1e-5;

    fn xz(v: &serde_json::Value) -> Xz {
        [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
    }

    fn dist(a: Xz, b: Xz) -> f64 {
        (a[0] - b[0]).abs().max((a[1] - b[1]).abs())
    }

    fn angle_diff(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(std::f64::consts::TAU);
        d.min(std::f64::consts::TAU - d)
    }

    /// The largest difference from MuJoCo over every state of every system, and the number
    /// of numbers compared.
    fn compare() -> (f64, usize, Vec<String>) {
        let fx: serde_json::Value = serde_json::from_str(FIXTURE).unwrap();
        let mut worst = 0.0f64;
        let mut n = 0;
        let mut failures = Vec::new();
        let mut check = |what: String, err: f64, n: &mut usize| {
            *n += 1;
            worst = worst.max(err);
            if err.is_nan() || err > TOL {
                failures.push(format!("{what}: off by {err:.3e}"));
            }
        };
        for sys in fx["systems"].as_array().unwrap() {
            let env = EnvKind::parse(sys["env"].as_str().unwrap()).unwrap();
            let body = BodyModel::of(env);
            assert_eq!(body.nq(), env.nq(), "{env}");
            assert_eq!(sys["nq"].as_u64().unwrap() as usize, env.nq());
            let joints: Vec<&Joint> = body.links.iter().flat_map(|l| l.joints).collect();
            let capsules: Vec<&Capsule> = body.links.iter().flat_map(|l| l.capsules).collect();
            let mut pose = Pose::default();
            for st in sys["states"].as_array().unwrap() {
                let what = format!("{env}, {}", st["state"].as_str().unwrap());
                let qpos: Vec<f64> = st["qpos"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                body.pose_into(&qpos, &mut pose);
                let bodies = st["bodies"].as_array().unwrap();
                assert_eq!(bodies.len(), body.links.len(), "{what}: bodies");
                for (i, b) in bodies.iter().enumerate() {
                    assert_eq!(b["name"], body.links[i].name, "{what}");
                    check(
                        format!("{what}: {} origin", body.links[i].name),
                        dist(pose.frames[i].origin, xz(&b["pos"])),
                        &mut n,
                    );
                    let da = angle_diff(pose.frames[i].angle, b["angle"].as_f64().unwrap());
                    check(format!("{what}: {} angle", body.links[i].name), da, &mut n);
                }
                // hinge anchors: the fixture lists every joint, slides too
                let mut h = 0;
                for (j, fj) in joints.iter().zip(st["joints"].as_array().unwrap()) {
                    assert_eq!(fj["name"], j.name, "{what}");
                    if let JointKind::Hinge { .. } = j.kind {
                        check(
                            format!("{what}: joint {}", j.name),
                            dist(pose.hinges[h], xz(&fj["anchor"])),
                            &mut n,
                        );
                        h += 1;
                    }
                }
                assert_eq!(h, pose.hinges.len());
                let geoms = st["geoms"].as_array().unwrap();
                assert_eq!(geoms.len(), capsules.len(), "{what}: capsules");
                for ((c, s), g) in capsules.iter().zip(&pose.segments).zip(geoms) {
                    assert_eq!(g["name"], c.name, "{what}");
                    // the ends as a pair: MuJoCo turns a `fromto` capsule's z axis from `to`
                    // towards `from`, which says nothing about where the capsule is
                    let (a, b) = (xz(&g["a"]), xz(&g["b"]));
                    let err = dist(s.a, a).max(dist(s.b, b)).min(dist(s.a, b).max(dist(s.b, a)));
                    check(format!("{what}: capsule {}", c.name), err, &mut n);
                    check(
                        format!("{what}: capsule {} radius", c.name),
                        (s.radius - g["radius"].as_f64().unwrap()).abs(),
                        &mut n,
                    );
                }
            }
        }
        (worst, n, failures)
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn forward_kinematics_reproduces_mujoco_to_1e_5() {
        let (worst, n, failures) = compare();
        eprintln!("body: max difference from MuJoCo {worst:.2e} over {n} numbers");
        assert!(n > 500, "compared {n} numbers");
        assert!(
            failures.is_empty(),
            "{} of {n} off (worst {worst:.3e}):\n{}",
            failures.len(),
            failures.join("\n")
        );
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn the_initial_poses_stand_on_the_ground() {
        // Hopper and Walker2d stand with their feet' capsules touching z = 0 at qpos0 (the
        // foot's centre at 0.1 minus its radius 0.06 leaves 0.04 m: they are dropped from
        // there); HalfCheetah's feet hang above it
        for env in EnvKind::ALL {
            let body = BodyModel::of(env);
            let q0: Vec<f64> = match env {
                EnvKind::HalfCheetah => vec![0.0; 9],
                _ => {
                    let mut q = vec![0.0; env.nq()];
                    q[1] = 1.25;
                    q
                }
            };
            let p = body.pose(&q0);
            assert_eq!(p.frames.len(), body.links.len());
            assert_eq!(p.root_x(), 0.0);
            let (lo, hi) = p.bounds();
            assert!(lo[1] > -1e-9 && lo[1] < 0.3, "{env}: lowest point {}", lo[1]);
            assert!(
                (hi[1] - body.height).abs() < 0.2,
                "{env}: top {} vs height {}",
                hi[1],
                body.height
            );
            assert!(p.segments.iter().any(|s| s.foot));
            assert_eq!(p.contacts(0.05).count() > 0, env != EnvKind::HalfCheetah, "{env}");
        }
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn pose_into_reuses_its_buffers_and_reads_f32_rows() {
        let body = BodyModel::of(EnvKind::Walker2d);
        let q32 = [0.5f32, 1.2, 0.1, -0.3, -0.2, 0.1, -0.5, -0.4, 0.2];
        let q64: Vec<f64> = q32.iter().map(|&v| v as f64).collect();
        let mut p = Pose::default();
        body.pose_into(&q32, &mut p);
        let caps = (p.frames.capacity(), p.segments.capacity(), p.hinges.capacity());
        body.pose_into(&q32, &mut p);
        assert_eq!(caps, (p.frames.capacity(), p.segments.capacity(), p.hinges.capacity()));
        assert_eq!(p, body.pose(&q64));
        assert!((p.root_x() - 0.5).abs() < 1e-7);
        // a short row reads 0 for what is missing, it does not panic
        let short = body.pose(&q64[..3]);
        assert_eq!(short.segments.len(), p.segments.len());
    }
}
